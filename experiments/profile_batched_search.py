"""Where a batched GroverMin's time goes: 256 double-integrator windows of 12 bits (the
benchmark's "Batched GroverMin" row), searched by one ``vmap`` of the counting engine, traced
with ``jax.profiler``.  Prints the search's wall, the batched evaluation's, and each XLA
operation's own time per search (its children's subtracted) with how often it ran and the
JAX operation it came from.  BENCHMARKS.md's "Why the misses" quotes it.

    python experiments/profile_batched_search.py [--bits-per-input 6] [--top 25]
"""

from __future__ import annotations

import argparse
import collections
import gzip
import json
import re
import tempfile
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import quantgraph as qg
from quantgraph.search.gas import GasConfig, grover_min_traced
from quantgraph.solver.receding import global_window_costs

from benchmark import median_time  # experiments/, beside this script


def own_times(events) -> tuple[collections.Counter, collections.Counter]:
    """Each event name's duration minus its children's (events nest per thread), and its count."""
    own, count = collections.Counter(), collections.Counter()
    threads = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X" and "dur" in e:
            threads[e["pid"], e["tid"]].append(e)
    for thread in threads.values():
        thread.sort(key=lambda e: (e["ts"], -e["dur"]))
        stack = []
        for e in thread:
            while stack and stack[-1]["ts"] + stack[-1]["dur"] <= e["ts"]:
                stack.pop()
            if stack:
                own[stack[-1]["name"]] -= e["dur"]
            own[e["name"]] += e["dur"]
            count[e["name"]] += 1
            stack.append(e)
    return own, count


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bits-per-input", type=int, default=6, help="M (windows of 2·M bits; default 6)")
    parser.add_argument("--top", type=int, default=25, help="operations to list (default 25)")
    args = parser.parse_args(argv)
    if args.bits_per_input < 1 or args.top < 1:
        parser.error("--bits-per-input and --top take positive integers")
    windows, runs = 256, 3
    config = qg.QuantGraphConfig(global_bits=args.bits_per_input)
    problem = qg.double_integrator_problem().with_bits(args.bits_per_input)
    states = jnp.asarray(np.random.default_rng(0).uniform([-1.0, -2.0], [1.0, 2.0], (windows, 2)))
    evaluate = jax.jit(jax.vmap(lambda x: global_window_costs(problem, x, 0, config.window)))
    costs = jax.block_until_ready(evaluate(states))
    keys = jax.random.split(jax.random.key(0), windows)
    gas = GasConfig(engine="counting")
    search = jax.jit(jax.vmap(lambda c, k: grover_min_traced(c, k, jnp.inf, gas)))
    run = lambda: jax.block_until_ready(search(costs, keys))
    t_eval = median_time(lambda: jax.block_until_ready(evaluate(states)), 15)
    t_search = median_time(run, 7)
    print(f"{windows} windows of {2 * args.bits_per_input} bits: evaluation {1e3 * t_eval:.2f} ms, search "
          f"{1e3 * t_search:.1f} ms ({t_search / t_eval:.0f}×), medians of 15 and 7")
    with tempfile.TemporaryDirectory() as folder:
        with jax.profiler.trace(folder, create_perfetto_trace=True):
            for _ in range(runs):
                run()
        trace = next(Path(folder).rglob("*.trace.json.gz"))
        events = json.load(gzip.open(trace))["traceEvents"]
    hlo = search.lower(costs, keys).compile().as_text()
    own, count = own_times(events)
    skip = ("$", "Pjit", "Thunk", "CommonPjRt")
    print(f"own time per search (ms), runs per search, operation (of {runs} traced searches):")
    for name, micros in [(n, d) for n, d in own.most_common() if not n.startswith(skip)][:args.top]:
        origin = re.search(r"%" + re.escape(name) + r" = [^\n]*?op_name=\"([^\"]*)\"", hlo)
        where = origin.group(1).split("/while/body/")[-1][-60:] if origin else ""
        print(f"{micros / runs / 1e3:8.2f} {count[name] / runs:6.1f}  {name[:32]:32s} {where}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
