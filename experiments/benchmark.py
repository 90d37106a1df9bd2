"""Speed benchmarks; writes BENCHMARKS.md (run: `make bench` or `python experiments/benchmark.py`).

Every ratio is measured side by side in one run on one machine; each number
is the median of several repetitions after compilation.  Sections:

1. numpy copy bandwidth (the memory ceiling of this machine);
2. ``all_costs`` output throughput for n = 16, 20, 22, 24 (target ≥ 25 % of copy);
2b. ``all_costs`` into a donated buffer, and the fused cost-and-count pass against costs then a count;
3. one statevector Grover iteration (JAX) against the same iteration
   gate-level on Aer's statevector simulator, n = 12, 16, 20 (target ≥ 100×);
4. a whole GroverMin search (analytic and counting engines) at n = 20, 24 against ``all_costs`` alone
   (target ≤ 3×);
5. GroverMin success and queries/√N per n (default config, 2000 keys);
6. the paper's closed loops, 10 seeds, with and without compilation;
6b. ``solve_batch`` over 64 initial states against a loop of 64 single ``solve`` calls, per engine,
    on one JAX device and on one per core (target ≥ 3×);
6c. batched GroverMin over 256 windows per engine: against the batched cost evaluation and a loop;
6d'. streamed windows (30 and 32 bits) against an independent numpy scan, with peak RSS; 20 bits
    against the analytic engine over 2000 keys;
6d. a cart-pole rollout window with the masked scan against the exact-length loop;
6e. the soft closed loop's forward + backward pass against its forward pass (target ≤ 5×);
7. the Aer time per instance of the gate-level verification suite;
7b. the gate-level GroverMin (``LazyTabulated(circuits.lazy_source())``: Aer for the visited
    ``(τ, r)`` only, memoized) per run on 8-bit windows, beside the eager table's estimated cost
    and qiskit-optimization's ``GroverOptimizer`` (when installed);
7c. qiskit-optimization's ``GroverOptimizer`` against GroverMin (analytic and gate level) on integer QUBOs
    of 6–8 variables, 10 runs each: success, wall time, oracle calls;
8. each full study (``quantgraph study NAME``) from an empty folder (target < 30 min each
   for ``precision`` and ``queries``); ``--skip-studies`` carries it over from the last report;
8b. the ``graphs`` study from an empty folder (target < 30 min), its outputs copied to docs/results.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import quantgraph as qg
from quantgraph._io import write_text_atomic
from quantgraph.search.gas import GasConfig, grover_min_traced

ROOT = Path(__file__).resolve().parents[1]

NOTES = """
* `all_costs` is one matrix product whose output is the only `O(2^n)` buffer;
  it runs at the speed of the simplest XLA:CPU elementwise op that makes a
  new array (measured separately: `x * 2` on 2^24 doubles takes about as
  long). A fresh output pays first-touch page faults (glibc maps allocations
  over 32 MiB anew each time), which is why it is compared both with a copy
  into a preallocated array and with `a.copy()`. At n = 20 the output fits in
  the cache and the kernel outruns the DRAM copy.
* GroverMin at n = 24 spends its time in the table (a sample sort, two
  counting passes, a blocked compaction, a sort of at most 2^14 costs) and in
  about ln(N / 2^15) counting passes for thresholds above the pivot. XLA:CPU's
  compare-and-count runs well below the memory bandwidth here (slower than
  numpy's `count_nonzero`), and its sort is so slow that sorting all 2^24
  costs would take longer than the whole search.
  At n = 20 `all_costs` (cache resident, about a millisecond) is an unfair
  yardstick: the search is a few hundred while-loop rounds of tens of µs.
* XLA:CPU reduces `sum(costs < τ)` over one flat axis 3–6× slower than over
  rows of 16 and then the row counts, and its cumulative sums cost about
  10 ns per element (more than the counting pass itself), as do its
  element-wise gathers and scatters (tens of ns); row gathers are cheap. So the
  counting passes reduce rows, blocks and groups, prefix-sum only the short
  group sums, and a draw descends that tree (compare the table above with the
  previous report's: 9.0× and 4.1× for the counting engine at n = 20 and 24).
  Compacting the marked set (a restricted pass per improvement, `2N` strings
  touched in all) is ruled out on this CPU: stream compaction by scatter or
  gather measured about 80× a counting pass (timed by hand once, not by this
  script).
* A batched search (`vmap`) runs every member's loop step until the busiest
  member stops (23–24 steps for 256 12-bit windows, about 12 for one alone).
  A counting pass and a descent of the marked set run only at steps where
  some member needs one (`search.retiring`), a step computes its own random
  words (counter-based Threefry, unrolled: `search.threefry`), and finished
  members are carried as they are instead of being selected anew, leaf by
  leaf, every step. Profiled (`python experiments/profile_batched_search.py`,
  256 windows of 12 bits, idle machine): a step takes about 0.75 ms, about 3 µs
  per member, against 5 µs per member for the whole batched evaluation. The
  counting pass is a third of it (about 1 µs per member, 4096 costs) and runs
  at 20 of 24 steps, since among 256 members some one improves at nearly
  every step; the gather of each member's 32 candidate costs is about a
  quarter (XLA:CPU's element gathers cost tens of ns). So even a batch that
  stopped every member at its own last step would cost about 7× the
  evaluation; ≤ 5× needs that and steps a third cheaper. Retiring finished
  members into batches of half the size (a variant timed by hand and not
  kept, so no command here reruns it: 1.2× faster) compiles the step once per
  level, 3.5 s each, and is not used.
* At 16 bits a single search takes about 1.6 ms, so a loop of them is not
  call-bound: per member the batch does the same work as a single search,
  and matches the loop. Being 5× faster would take a search 5× cheaper,
  which the single search would then have too.
"""


def median_time(fn, reps: int = 7) -> float:
    """Median wall time of ``fn()`` over ``reps`` runs, after one warm-up run."""
    fn()
    times = []
    for _ in range(reps):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def random_qubo(n: int, seed: int) -> qg.Qubo:
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(n, n))
    return qg.make_qubo((Q + Q.T) / 2, rng.normal(size=n), 0.0)


def copy_bandwidth() -> tuple[float, float]:
    """(into a preallocated array, into a fresh array) in bytes moved (read + write) per s."""
    src = np.random.default_rng(0).random(2**24)
    dst = np.empty_like(src)
    pre = median_time(lambda: np.copyto(dst, src))
    fresh = median_time(lambda: src.copy())
    return 2 * src.nbytes / pre, 2 * src.nbytes / fresh


def bench_all_costs(bandwidth: float, fresh_bandwidth: float) -> list[str]:
    rows = ["| n | strings | time (ms) | output GB/s | % of copy (prealloc) | % of copy (fresh) |",
            "|---|---|---|---|---|---|"]
    met = []
    for n in (16, 20, 22, 24):
        qubo = random_qubo(n, n)
        t = median_time(lambda: qg.all_costs(qubo).block_until_ready())
        rate = 8 * 2**n / t
        met.append((n, rate >= 0.25 * bandwidth, rate >= 0.25 * fresh_bandwidth))
        rows.append(f"| {n} | {2**n} | {t * 1e3:.2f} | {rate / 1e9:.2f} | {100 * rate / bandwidth:.0f} % "
                    f"| {100 * rate / fresh_bandwidth:.0f} % |")
    rows += ["", "Target ≥ 25 % met against the preallocated copy for n = "
             f"{_list(n for n, a, _ in met if a)}; against the fresh-array copy for n = "
             f"{_list(n for n, _, b in met if b)}."]
    return rows


def _list(items) -> str:
    items = [str(i) for i in items]
    return ", ".join(items) if items else "none"


def aer_grover_iteration_time(costs: np.ndarray, threshold: float) -> float:
    """Seconds per Grover iteration on AerSimulator (statevector), gate level.

    Oracle: the diagonal ``±1`` phase of the marked set (Aer's native
    ``diagonal``); diffusion: ``H X (multi-controlled Z) X H``.  The time per
    iteration is the slope between circuits of 1 and 5 iterations.
    """
    from qiskit import QuantumCircuit, transpile
    from qiskit.circuit.library import DiagonalGate
    from qiskit_aer import AerSimulator

    n = int(math.log2(costs.size))
    oracle = DiagonalGate(list(np.where(costs < threshold, -1.0, 1.0)))
    sim = AerSimulator(method="statevector")

    def circuit(iterations):
        qc = QuantumCircuit(n)
        qc.h(range(n))
        for _ in range(iterations):
            qc.append(oracle, range(n))
            qc.h(range(n))
            qc.x(range(n))
            qc.h(n - 1)
            qc.mcx(list(range(n - 1)), n - 1)
            qc.h(n - 1)
            qc.x(range(n))
            qc.h(range(n))
        qc.save_statevector()
        return transpile(qc, sim, optimization_level=0)

    short, long = circuit(1), circuit(5)
    t1 = median_time(lambda: sim.run(short).result(), reps=3)
    t5 = median_time(lambda: sim.run(long).result(), reps=3)
    return max((t5 - t1) / 4, 1e-9)


def bench_grover_iteration() -> list[str]:
    rows = ["| n | JAX statevector (ms / iteration) | Aer gate level (ms / iteration) | speed-up |",
            "|---|---|---|---|"]
    step = jax.jit(lambda c, th, r: qg.statevector(c, th, r))
    for n in (12, 16, 20):
        costs = np.asarray(qg.all_costs(random_qubo(n, n)))
        threshold = float(np.sort(costs)[max(1, costs.size // 1000)])
        c = jnp.asarray(costs)
        extra = max(10, 2 ** (24 - n))  # enough iterations to dwarf the dispatch time
        t1 = median_time(lambda: step(c, threshold, 1).block_until_ready())
        t_long = median_time(lambda: step(c, threshold, 1 + extra).block_until_ready())
        jax_iter = max((t_long - t1) / extra, 1e-9)
        aer_iter = aer_grover_iteration_time(costs, threshold)
        rows.append(f"| {n} | {jax_iter * 1e3:.4f} | {aer_iter * 1e3:.3f} | {aer_iter / jax_iter:.0f}× |")
    return rows


def bench_gas_vs_all_costs(keys: int = 5) -> list[str]:
    """One GroverMin (cost vector in memory, cold start) against one ``all_costs`` of the same
    random QUBO: per engine, the median over ``keys`` keys of each key's median time."""
    rows = ["| n | engine | all_costs (ms) | GroverMin incl. its table, median over keys (ms) | ratio | "
            "fastest – slowest key (ms) | rounds, median | queries/√N, median | found min |",
            "|---|---|---|---|---|---|---|---|---|"]
    met = []
    for n in (20, 24):
        qubo = random_qubo(n, n)
        costs = qg.all_costs(qubo)
        t_costs = median_time(lambda: qg.all_costs(qubo).block_until_ready())
        for engine in ("analytic", "counting"):
            config = GasConfig(engine=engine)
            times, results = [], []
            for k in range(keys):
                key = jax.random.key(k)
                times.append(median_time(lambda: qg.grover_min(costs, key, config=config).cost.block_until_ready(),
                                         reps=5))
                results.append(qg.grover_min(costs, key, config=config))
            t_gas = float(np.median(times))
            found = sum(float(r.cost) == float(jnp.min(costs)) for r in results)
            met.append((f"{n} ({engine})", t_gas <= 3 * t_costs))
            rows.append(f"| {n} | {engine} | {t_costs * 1e3:.1f} | {t_gas * 1e3:.1f} | {t_gas / t_costs:.1f}× | "
                        f"{min(times) * 1e3:.1f} – {max(times) * 1e3:.1f} | "
                        f"{np.median([int(r.rounds) for r in results]):.0f} | "
                        f"{np.median([int(r.queries) for r in results]) / math.sqrt(2**n):.2f} | {found}/{keys} |")
    rows += ["", f"Keys 0–{keys - 1}, the same for both engines (their draws differ, so their rounds do). "
             f"Target ≤ 3× met for n = {_list(n for n, ok in met if ok)}; missed for n = "
             f"{_list(n for n, ok in met if not ok)}."]
    return rows


def bench_write_path() -> list[str]:
    """``all_costs`` into a fresh array against a donated one (``out=``), and an engine that needs
    only the marked count: all the costs then a count, against the fused pass that counts as it
    computes (``window.stream.count_rows``, the streaming engine's)."""
    from quantgraph.search.engines import counting
    from quantgraph.window import stream

    rows = ["| n | all_costs, fresh (ms) | into a donated buffer (ms) | gain | all_costs + count (ms) | "
            "fused cost-and-count pass (ms) | gain |", "|---|---|---|---|---|---|---|"]
    count_after = jax.jit(lambda costs, tau: counting.marked_set(costs, tau).count)
    fused = jax.jit(lambda tables, tau: jnp.sum(stream.count_rows(tables, tau)))
    for n in (20, 22, 24, 26):
        qubo = random_qubo(n, n)
        tables = jax.jit(stream.stream_tables)(qubo)
        tau = float(np.median(np.asarray(qg.all_costs(qubo))))
        buffer = [qg.all_costs(qubo)]

        def donated():
            buffer[0] = qg.all_costs(qubo, out=buffer[0])
            buffer[0].block_until_ready()

        t_fresh = median_time(lambda: qg.all_costs(qubo).block_until_ready())
        t_donated = median_time(donated)
        t_both = median_time(lambda: count_after(qg.all_costs(qubo), tau).block_until_ready())
        t_fused = median_time(lambda: fused(tables, tau).block_until_ready())
        rows.append(f"| {n} | {t_fresh * 1e3:.1f} | {t_donated * 1e3:.1f} | {t_fresh / t_donated:.1f}× | "
                    f"{t_both * 1e3:.1f} | {t_fused * 1e3:.1f} | {t_both / t_fused:.1f}× |")
    rows += ["", "A fresh output pays first-touch page faults (its pages are mapped anew each call); a donated "
             "buffer's are mapped already. The fused pass never writes the costs: it holds one block of "
             "2^20 at a time and adds each string's terms in a fixed order (bit for bit the same per string "
             "however it is blocked)."]
    return rows


def numpy_scan_min(qubo: qg.Qubo) -> tuple[int, float]:
    """The least cost and its index by an independent blocked numpy scan (explicit bits, BLAS),
    string ``hi·2^{n_lo} + lo``: ``L = a_hi[hi] + a_lo[lo] + b_hiᵀ (Q_hl + Q_lhᵀ) b_lo``."""
    Q, q, c = (np.asarray(part, np.float64) for part in qubo)
    n = q.size
    n_lo = n // 2
    bits_lo = ((np.arange(2**n_lo)[:, None] >> np.arange(n_lo)) & 1).astype(np.float64)
    bits_hi = ((np.arange(2 ** (n - n_lo))[:, None] >> np.arange(n - n_lo)) & 1).astype(np.float64)
    a_lo = np.einsum("si,ij,sj->s", bits_lo, Q[:n_lo, :n_lo], bits_lo) + bits_lo @ q[:n_lo]
    a_hi = np.einsum("si,ij,sj->s", bits_hi, Q[n_lo:, n_lo:], bits_hi) + bits_hi @ q[n_lo:] + c
    cross = bits_hi @ (Q[n_lo:, :n_lo] + Q[:n_lo, n_lo:].T)  # (2^{n_hi}, n_lo)
    best, where = np.inf, -1
    for start in range(0, bits_hi.shape[0], 1024):
        block = a_hi[start:start + 1024, None] + a_lo[None, :] + cross[start:start + 1024] @ bits_lo.T
        at = int(np.argmin(block))
        if block.flat[at] < best:
            best, where = float(block.flat[at]), start * 2**n_lo + at
    return where, best


def stream_run(n: int) -> dict:
    """One cold-started streamed GroverMin on ``random_qubo(n, n)`` in this process: wall time
    (compilation included, as a user sees it), the result, peak RSS."""
    import resource

    qubo = random_qubo(n, n)
    start = time.perf_counter()
    res = qg.grover_min(qubo, jax.random.key(0), config=GasConfig(engine="streaming"))
    res.cost.block_until_ready()
    wall = time.perf_counter() - start
    return dict(n=n, wall=wall, index=int(res.index), cost=float(res.cost), queries=int(res.queries),
                rounds=int(res.rounds), status=int(res.status), streamed=bool(res.streamed),
                peak_rss=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)


def bench_streaming() -> list[str]:
    """Streamed windows of 30 and 32 bits, each in a fresh process (its peak RSS), against an
    independent numpy scan; and at 16 and 20 bits, 2000 keys against the analytic engine."""
    import json

    from scipy import stats

    from quantgraph.search.engines.streaming import estimate_seconds
    from quantgraph.window.stream import stream_bytes

    rows = ["| n | streamed search, wall (s) | target | estimate (s) | found | numpy scan min | numpy scan (s) | "
            "queries/√N | rounds | peak RSS | stated bound |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, target in ((30, 60), (32, 300)):
        out = subprocess.run([sys.executable, __file__, "--stream-run", str(n)], capture_output=True, text=True,
                             check=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        run = json.loads(out.stdout.strip().splitlines()[-1])
        start = time.perf_counter()
        index, least = numpy_scan_min(random_qubo(n, n))
        scan = time.perf_counter() - start
        found = "the minimum" if abs(run["cost"] - least) <= 1e-9 * abs(least) else f"{run['cost']:.6g} (missed)"
        if found == "the minimum" and run["index"] != index:
            found += f" (index {run['index']} vs {index}: a tie to rounding)"
        rows.append(f"| {n} | {run['wall']:.1f} | < {target} | {estimate_seconds(n):.0f} | {found} | {least:.6f} | "
                    f"{scan:.0f} | {run['queries'] / 2 ** (n / 2):.2f} | {run['rounds']} | "
                    f"{run['peak_rss'] / 2**30:.2f} GiB | {stream_bytes(n) / 2**30:.2f} GiB + JAX |")
    from quantgraph.window import stream

    rows += ["", "| n | keys | warm search, mean (s) | min – max (s) | estimate (s) | mean / estimate |",
             "|---|---|---|---|---|---|"]
    for n in (24, 26, 28):  # the estimate's calibration: warm searches, compilation excluded
        qubo, keys = random_qubo(n, n), range(4)
        search = jax.jit(lambda k: qg.search.gas.grover_min_stream_traced(qubo, k, jnp.inf,
                                                                          GasConfig(engine="streaming")))
        jax.block_until_ready(search(jax.random.key(100)))
        walls = []
        for k in keys:
            start = time.perf_counter()
            jax.block_until_ready(search(jax.random.key(k)))
            walls.append(time.perf_counter() - start)
        estimate = estimate_seconds(n)
        rows.append(f"| {n} | {len(walls)} | {np.mean(walls):.2f} | {min(walls):.2f} – {max(walls):.2f} | "
                    f"{estimate:.2f} | {np.mean(walls) / estimate:.2f} |")
    rows.append("")
    for n in (16, 20):  # 12 bits are in the tests (tests/search/test_streaming.py)
        keys = jax.random.split(jax.random.key(n), 2000)
        qubo = random_qubo(n, 2000 + n)
        costs = jax.jit(lambda q: stream.stream_costs(stream.stream_tables(q)))(qubo)
        run = lambda search: jax.tree.map(np.asarray, jax.jit(search)(keys))
        start = time.perf_counter()
        streamed = run(lambda ks: jax.lax.map(lambda k: qg.search.gas.grover_min_stream_traced(
            qubo, k, jnp.inf, GasConfig(engine="streaming")), ks))
        t_stream = time.perf_counter() - start
        start = time.perf_counter()
        # one key after another too: vmapped, the analytic engine's counting passes above its pivot
        # table run for every key at once, (keys, 2^n) in memory
        analytic = run(lambda ks: jax.lax.map(lambda k: grover_min_traced(costs, k, jnp.inf, GasConfig()), ks))
        t_analytic = time.perf_counter() - start
        lowest = float(jnp.min(costs))
        hits = [float(np.mean(r.cost == lowest)) for r in (analytic, streamed)]
        p_q = stats.ks_2samp(analytic.queries, streamed.queries).pvalue
        p_r = stats.ks_2samp(analytic.rounds, streamed.rounds).pvalue
        rows.append(f"At n = {n} (2000 keys, the same costs): success {hits[1]:.4f} streamed against {hits[0]:.4f} "
                    f"analytic; two-sample KS p-values, queries {p_q:.2f}, rounds {p_r:.2f} (equal at the 1 % level: "
                    f"{min(p_q, p_r) > 0.01}). Wall for all 2000 keys, compilation included: streamed "
                    f"{t_stream:.0f} s and analytic {t_analytic:.0f} s, each one key after another.")
    rows += ["", "Each large run is a fresh process (`benchmark.py --stream-run N`): its wall includes "
             "compilation and its peak RSS the JAX runtime. The estimate is the one `Streaming(time_budget=...)` "
             "checks against (`engines.streaming.estimate_seconds`, compilation excluded: 10–25 s here); the "
             "second table is its calibration, warm searches of keys 0–3 on `random_qubo(n, n)`."]
    return rows


def gas_statistics(keys: int = 2000) -> list[str]:
    rows = ["| n | success (true minimum) | mean queries / √N | Dürr–Høyer budget / √N |",
            "|---|---|---|---|"]
    search = jax.jit(jax.vmap(lambda c, k: grover_min_traced(c, k, jnp.inf, GasConfig()),
                              in_axes=(None, 0)))
    for n in range(8, 17):
        costs = qg.all_costs(random_qubo(n, 1000 + n))
        res = search(costs, jax.random.split(jax.random.key(n), keys))
        success = float(np.mean(np.asarray(res.cost) == float(jnp.min(costs))))
        q = float(np.mean(res.queries)) / math.sqrt(2**n)
        rows.append(f"| {n} | {success:.4f} | {q:.2f} | {qg.durr_hoyer_bound(2**n) / math.sqrt(2**n):.1f} |")
    return rows


def bench_closed_loops(seeds: int = 10) -> list[str]:
    """Paper closed loops over ``seeds`` keys: first call (with compilation) and warm median."""
    rows = ["| problem | seeds | first call incl. compilation (s) | warm (s) | warm per seed (s) | target |",
            "|---|---|---|---|---|---|"]
    cases = [("double integrator (LS M=10 + GS M=6, N_c=2)", qg.double_integrator_problem(),
              qg.QuantGraphConfig(local_bits=10, global_bits=6, control_horizon=2), 3,
              "< 1 s per seed warm"),
             ("cart pole, eq. cart_pole (M=5 then 7, N_c=2, T=60)", qg.cart_pole_problem(),
              qg.QuantGraphConfig(global_bits=qg.cart_pole_bits(), control_horizon=2), 1,
              "< 60 s for 10 seeds"),
             ("cart pole, eq. cart_pole (M=7 throughout, N_c=2, T=60)", qg.cart_pole_problem(),
              qg.QuantGraphConfig(global_bits=7, control_horizon=2), 1, "< 60 s for 10 seeds")]
    for name, problem, config, reps, target in cases:
        keys = jax.random.split(jax.random.key(0), seeds)
        run = lambda: jax.block_until_ready(qg.solve_batch(problem, keys, config))
        start = time.perf_counter()
        run()
        first = time.perf_counter() - start
        warm = median_time(run, reps=reps)
        rows.append(f"| {name} | {seeds} | {first:.2f} | {warm:.2f} | {warm / seeds:.3f} | {target} |")
    rows += ["", "For scale: the issue quotes the authors' `double_int.py` at about 15 minutes per "
             "window on this class of machine (about 3 h per closed loop); not measured here."]
    return rows


def batch_x0_problem(n_states: int):
    """The paper's double integrator, ``n_states`` initial states (seed 0) and a key for each."""
    x0 = np.random.default_rng(0).uniform([-1.0, -2.0], [1.0, 2.0], (n_states, 2))
    return qg.double_integrator_problem(), x0, jax.random.split(jax.random.key(0), n_states)


def batch_x0_rows(n_states: int = 64) -> list[str]:
    """Table rows: the paper's double integrator (default config) from ``n_states`` initial
    states, one ``solve_batch(..., x0=...)`` against a Python loop of jitted single ``solve``
    calls, both compiled first, medians; and whether every field agrees bit for bit.  Under
    GroverMin (``"gas"``) and the exhaustive search, on every JAX device this process has."""
    problem, x0, keys = batch_x0_problem(n_states)
    singles = [qg.double_integrator_problem(x0=x) for x in x0]
    rows = []
    for search, engine in (("gas", "analytic"), ("gas", "counting"), ("exhaustive", "analytic")):
        config = qg.QuantGraphConfig(gas=GasConfig(engine=engine))
        batch = lambda: jax.block_until_ready(qg.solve_batch(problem, keys, config, search, x0=x0))
        loop = lambda: jax.block_until_ready([qg.solve(p, k, config, search) for p, k in zip(singles, keys)])
        t_batch, t_loop = median_time(batch, reps=7), median_time(loop, reps=7)
        batched = jax.tree.leaves(batch())
        same = all(np.array_equal(np.asarray(a)[i], np.asarray(b), equal_nan=True)
                   for i, (p, k) in enumerate(zip(singles, keys))
                   for a, b in zip(batched, jax.tree.leaves(qg.solve(p, k, config, search))))
        label = f"gas, engine={engine}" if search == "gas" else search
        rows.append(f"| {label} | {jax.device_count()} | {n_states} | {t_batch:.3f} | {t_loop:.3f} | "
                    f"{t_loop / t_batch:.1f}× | {same} |")
    return rows


def bench_batch_x0(n_states: int = 64) -> list[str]:
    """``batch_x0_rows`` on one JAX device (this process) and with one JAX CPU device per core
    (a fresh process with ``JAX_NUM_CPU_DEVICES``: ``solve_batch`` shards over them)."""
    cores = os.cpu_count() or 1
    env = dict(os.environ, JAX_NUM_CPU_DEVICES=str(cores))
    sharded = subprocess.run([sys.executable, __file__, "--batch-x0-rows", str(n_states)], env=env,
                             check=True, capture_output=True, text=True).stdout.splitlines()
    rows = ["| search | JAX devices | initial states | solve_batch(x0=…) (s) | loop of jitted solve (s) | "
            "speed-up | bit for bit |", "|---|---|---|---|---|---|---|", *batch_x0_rows(n_states),
            *(line for line in sharded if line.startswith("|"))]
    problem, x0, keys = batch_x0_problem(n_states)
    rounds = np.asarray(qg.solve_batch(problem, keys, qg.QuantGraphConfig(), x0=x0).rounds)
    return rows + [
        "", f"Target ≥ 3× under GroverMin on this {cores}-core machine, the same engine in the batch and the "
        "loop: see the rows above (the loop runs on one device in both). A batched window's search pays for a "
        "counting pass or a descent of the marked set only at steps where some element needs one, and carries finished elements as they are (`search.retiring`); it still runs until its slowest "
        f"element stops (rounds per window: {rounds.mean():.0f} on average, {rounds.max(axis=0).mean():.0f} for the "
        "batch), and with the analytic engine it sorts every element's 4096 costs, no cheaper per element in a "
        f"batch. With one JAX device per core (`JAX_NUM_CPU_DEVICES={cores}`) `solve_batch` splits the batch over "
        "the cores."]


def bench_batched_search(n_windows: int = 256) -> list[str]:
    """``n_windows`` double-integrator windows (random states, ``t = 0``; 12 bits: the paper's
    ``M = 6, N_c = 2``; 16 bits: ``M = 8``) searched by GroverMin from a cold start: one ``vmap``
    of the search against the batched cost evaluation and against a loop of single jitted
    searches, per engine, medians in one run."""
    from quantgraph.solver.receding import global_window_costs

    rows = ["| bits | engine | batched cost evaluation (ms) | batched search (ms) | search / evaluation | "
            "loop of single searches (ms) | loop / batched | mean rounds (batch max) |",
            "|---|---|---|---|---|---|---|---|"]
    keys = jax.random.split(jax.random.key(0), n_windows)
    for bits in (6, 8):
        config = qg.QuantGraphConfig(global_bits=bits)
        problem = qg.double_integrator_problem().with_bits(bits)
        states = jnp.asarray(np.random.default_rng(0).uniform([-1.0, -2.0], [1.0, 2.0], (n_windows, 2)))
        evaluate = jax.jit(jax.vmap(lambda x: global_window_costs(problem, x, 0, config.window)))
        costs = jax.block_until_ready(evaluate(states))
        t_eval = median_time(lambda: jax.block_until_ready(evaluate(states)), reps=9)
        for engine in ("analytic", "counting"):
            gas = GasConfig(engine=engine)
            search = lambda c, k: grover_min_traced(c, k, jnp.inf, gas)
            batched, single = jax.jit(jax.vmap(search)), jax.jit(search)
            result = jax.block_until_ready(batched(costs, keys))
            t_batch = median_time(lambda: jax.block_until_ready(batched(costs, keys)), reps=5)
            jax.block_until_ready(single(costs[0], keys[0]))
            t_loop = median_time(lambda: jax.block_until_ready([single(costs[i], keys[i]) for i in range(n_windows)]),
                                 reps=3)
            rounds = np.asarray(result.rounds)
            rows.append(f"| {2 * bits} | {engine} | {1e3 * t_eval:.2f} | {1e3 * t_batch:.1f} | {t_batch / t_eval:.0f}× | "
                        f"{1e3 * t_loop:.0f} | {t_loop / t_batch:.1f}× | {rounds.mean():.0f} ({rounds.max()}) |")
    return rows + ["", f"{n_windows} windows per row. Targets (issue 13): batched search ≤ 5× the batched evaluation, "
                   "and ≥ 5× faster than the loop."]


def bench_rollout_loop() -> list[str]:
    """Cart-pole rollout windows (eq. cart_pole, 14 bits): the masked ``lax.scan`` over the
    segment's static length against the exact-length loop (``forward_only``), side by side."""
    from functools import partial

    from quantgraph.window.rollout import window_costs_traced
    from quantgraph.window.spec import Window

    problem = qg.cart_pole_problem(bits=7)
    rows = ["| window start t | steps predicted | masked scan over 60 steps (ms) | exact-length loop (ms) | "
            "speed-up | same costs |", "|---|---|---|---|---|---|"]
    for t in (0, 30, 58):
        fns = {mode: jax.jit(partial(window_costs_traced, window=Window(2), steps=problem.horizon, forward_only=mode))
               for mode in (False, True)}
        x = problem.x0
        out = {mode: np.asarray(fn(problem, x, t)) for mode, fn in fns.items()}
        times = {mode: median_time(lambda fn=fn: jax.block_until_ready(fn(problem, x, t)), reps=3)
                 for mode, fn in fns.items()}
        same = bool(np.array_equal(out[False], out[True]))
        rows.append(f"| {t} | {problem.horizon - t} | {1e3 * times[False]:.0f} | {1e3 * times[True]:.0f} | "
                    f"{times[False] / times[True]:.2f}× | {same} |")
    return rows


def bench_soft_gradient() -> list[str]:
    """The soft closed loop of the paper's double integrator (T = 12, M = 6, N_c = 2: 12-bit
    windows): ``jax.value_and_grad`` with respect to the state weights against the forward pass."""
    base = qg.double_integrator_problem()
    config = qg.QuantGraphConfig()

    def cost(weights):
        quadratic = qg.QuadraticCost(Q=jnp.diag(weights), R=jnp.array([[0.1]]), P=1e8 * jnp.eye(2),
                                     x_ref=jnp.array([1.0, 0.0]))
        problem = qg.TrajectoryProblem(base.system, quadratic, base.grid, base.horizon, base.x0)
        return qg.solve(problem, jax.random.key(0), config, search="soft", temperature=1e4).cost

    weights = jnp.array([2000.0, 50.0])
    forward, both = jax.jit(cost), jax.jit(jax.value_and_grad(cost))
    t_forward = median_time(lambda: jax.block_until_ready(forward(weights)), reps=15)
    t_both = median_time(lambda: jax.block_until_ready(both(weights)), reps=15)
    ratio = t_both / t_forward
    return ["| pass | time (ms) |", "|---|---|", f"| forward (soft closed loop) | {1e3 * t_forward:.2f} |",
            f"| forward + backward (`value_and_grad`) | {1e3 * t_both:.2f} |", "",
            f"Forward + backward is **{ratio:.1f}×** the forward pass (target ≤ 5×: "
            f"{'met' if ratio <= 5 else 'missed'})."]


def bench_verify() -> list[str]:
    """Aer time per instance of the `quantgraph verify` suite."""
    from quantgraph.circuits import verify_instances

    rows = ["| instance | qubits | Aer + comparison (s) | max abs Δp |", "|---|---|---|---|"]
    start = time.perf_counter()
    for r in verify_instances(max_qubits=16):
        rows.append(f"| {r['instance']} | {r['qubits']} | {r['seconds']:.2f} | {r['max_abs_dp']:.1e} |")
    rows += ["", f"Whole suite: {time.perf_counter() - start:.1f} s."]
    return rows


GATE_LEVEL_SCALES = (2**6, 2**8)   # integer coefficients up to 64 and 256: 65 and 148 thresholds


def gate_level_windows() -> list[tuple[str, object]]:
    """The 8-bit windows of the gate-level comparison: the double integrator at ``t = 0`` with
    ``M = 4``, ``N_c = 2``, scaled to integers (``circuits.to_integer``) so that qiskit-optimization's
    ``GroverOptimizer`` (a ``QuadraticProgram``) takes the same costs."""
    from quantgraph import circuits
    from quantgraph.window.qubo import window_qubo

    problem = qg.double_integrator_problem(bits=4)
    qubo = window_qubo(problem, problem.x0, 0, 2)
    return [(f"double integrator t=0, M=4, N_c=2, integers ≤ {scale}",
             circuits.to_integer(qubo, max_coefficient=scale)) for scale in GATE_LEVEL_SCALES]


def grover_optimizer_run(window, seed: int, counts: dict | None = None) -> tuple[float, float]:
    """(seconds, best value) of one qiskit-optimization ``GroverOptimizer`` run on the integer
    ``window`` (default ``num_iterations=3``, ``StatevectorSampler``, value register wide enough
    for ``L − τ`` at every threshold it can reach); ``counts`` (a dict) receives its oracle calls
    (Grover operators applied, summed over its circuits) and measurements (circuits run)."""
    from qiskit.primitives import StatevectorSampler
    from qiskit_optimization import QuadraticProgram
    from qiskit_optimization.algorithms import GroverOptimizer
    from qiskit_optimization.algorithms.amplitude_amplifiers import grover as peer_grover
    from qiskit_optimization.utils import algorithm_globals

    from quantgraph import circuits

    n = window.n_bits
    program = QuadraticProgram()
    for j in range(n):
        program.binary_var(f"x{j}")
    program.minimize(constant=int(window.w), linear=[int(v) for v in window.v],
                     quadratic={(f"x{i}", f"x{j}"): int(window.U[i, j])
                                for i in range(n) for j in range(i + 1, n) if window.U[i, j]})
    low, _ = window.bounds()
    value_qubits = max(circuits.value_register_width(window, tau) for tau in (0, low))
    algorithm_globals.random_seed = seed
    optimizer = GroverOptimizer(value_qubits, sampler=StatevectorSampler(seed=seed))
    powers, construct = [], peer_grover.Grover.construct_circuit

    def counted(self, problem, power=None, measurement=False):   # every circuit GroverOptimizer runs
        powers.append(power)
        return construct(self, problem, power, measurement)

    peer_grover.Grover.construct_circuit = counted
    try:
        start = time.perf_counter()
        result = optimizer.solve(program)
        seconds = time.perf_counter() - start
    finally:
        peer_grover.Grover.construct_circuit = construct
    if counts is not None:
        counts.update(oracle_calls=int(sum(powers)), measurements=len(powers))
    return seconds, float(result.fval)


PEER_RUNS = 10


def peer_problems() -> list[tuple[str, object]]:
    """Integer QUBOs of the peer comparison: dense random ones of 6, 7 and 8 variables (coefficients
    −5 … 5, seed 0) and the 8-bit double-integrator window of the gate-level section."""
    from quantgraph import circuits

    rng = np.random.default_rng(0)
    out = []
    for n in (6, 7, 8):
        Q = np.triu(rng.integers(-5, 6, (n, n)), 1).astype(float)
        qubo = qg.make_qubo(Q, rng.integers(-5, 6, n).astype(float), 0.0)
        out.append((f"random, {n} variables", circuits.to_integer(qubo, scale=1.0)))
    return out + gate_level_windows()[:1]


def bench_peer(runs: int = PEER_RUNS) -> list[str]:
    """qiskit-optimization's ``GroverOptimizer`` (its defaults) against quantgraph's GroverMin on the
    same integer QUBOs, ``runs`` seeds each: success (the exact minimum found), wall time per run,
    oracle calls (Grover iterations) and measurements; GroverMin with the analytic engine (JAX) and
    at gate level (``LazyTabulated(circuits.lazy_source())``: Aer, one cache for the runs)."""
    from quantgraph import circuits
    from quantgraph.search.engines import LazyTabulated

    if importlib.util.find_spec("qiskit_optimization") is None:
        return ["qiskit-optimization is not installed here (`pip install 'quantgraph[optimization]'`)."]
    rows = ["| problem | engine | found min | wall per run, median (s) | oracle calls, median | measurements, "
            "median | peer's calls / these |", "|---|---|---|---|---|---|---|"]
    for name, window in peer_problems():
        costs = window.costs().astype(np.float64)
        best = float(costs.min())
        peer = []
        for seed in range(runs):
            counts: dict = {}
            seconds, value = grover_optimizer_run(window, seed, counts)
            peer.append((seconds, value == best, counts["oracle_calls"], counts["measurements"]))
        peer_calls = float(np.median([p[2] for p in peer]))
        engines = {"analytic (JAX)": GasConfig(),
                   "gate level (Aer, lazy)": GasConfig(engine=LazyTabulated(circuits.lazy_source(None), max_bits=8))}
        lines = [("GroverOptimizer (qiskit-optimization)", peer)]
        for label, config in engines.items():
            search = lambda seed: jax.block_until_ready(qg.grover_min(costs, jax.random.key(seed), config=config))
            search(runs)   # compiled (and, at gate level, its first distributions), not timed
            ours = []
            for seed in range(runs):
                start = time.perf_counter()
                result = search(seed)
                ours.append((time.perf_counter() - start, float(result.cost) == best, int(result.queries),
                             int(result.rounds)))
            lines.append((label, ours))
        for label, rs in lines:
            calls = float(np.median([r[2] for r in rs]))
            ratio = "–" if label.startswith("GroverOptimizer") else (f"{peer_calls / calls:.2g}" if calls else "∞")
            rows.append(f"| {name} | {label} | {sum(r[1] for r in rs)}/{runs} | {np.median([r[0] for r in rs]):.3g} | "
                        f"{calls:.0f} | {np.median([r[3] for r in rs]):.0f} | {ratio} |")
    rows += ["", f"{runs} seeds per row. GroverOptimizer: `num_iterations=3` (its default stop: three circuits in a "
             "row without improvement), `StatevectorSampler`, a value register wide enough for every threshold it "
             "can reach; its oracle calls are the Grover operators of the circuits it runs (counted by wrapping "
             "its `Grover.construct_circuit`). GroverMin: the default `GasConfig` (Dürr–Høyer threshold "
             "descent with the BBHT growth λ = 6/5, its stop rule); queries are Grover iterations, measurements its rounds. Gate level: after one untimed "
             "run (compilation and its first Aer distributions), the cache kept across seeds."]
    return rows


def bench_gate_level(runs: int = 3, peer_runs: int = 3, noise=(None, (1e-4, 1e-3))) -> list[str]:
    """The gate-level GroverMin (``LazyTabulated(circuits.lazy_source(noise))``: Aer density-matrix
    distributions of the visited ``(τ, r)`` only, memoized) on ``gate_level_windows``: wall per run,
    the first on an empty cache (compiled: a warm-up run, then ``clear``), the next ``runs − 1`` on
    other seeds with the cache kept, and the first seed again; Aer runs and iterations of the first
    run; beside the eager table (every threshold × 16 rotations, estimated from one threshold's
    Aer run) and qiskit-optimization's ``GroverOptimizer`` when it is installed."""
    from quantgraph import circuits
    from quantgraph.search.engines import LazyTabulated

    rows = ["| window (8 bits) | noise (p₁, p₂) | eager table: thresholds, est. (s) | lazy: first run, empty "
            "cache (s) | lazy: later runs, other seeds, median (s) | lazy: first seed again (s) | Aer runs / "
            "iterations, first run | found min (lazy) | GroverOptimizer per run, median (s) | found min (peer) |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    peer = importlib.util.find_spec("qiskit_optimization") is not None
    for name, window in gate_level_windows():
        costs = window.costs().astype(np.float64)
        best = float(costs.min())
        thresholds = np.unique(costs).size + 1   # every cost and +inf (a cold start)
        peer_cell = ("not installed", "–") if not peer else ("not run", "–")
        if peer and peer_runs:
            results = [grover_optimizer_run(window, seed) for seed in range(peer_runs)]
            peer_cell = (f"{np.median([t for t, _ in results]):.1f}",
                         f"{sum(v == best for _, v in results)}/{peer_runs}")
        for rates in noise:
            model = None if rates is None else circuits.depolarizing_noise(*rates)
            start = time.perf_counter()   # two thresholds' full tables (the median's and +inf's)
            circuits.tabulate(costs, np.full(costs.size, np.median(costs)), noise_model=model)
            eager = (time.perf_counter() - start) / 2 * thresholds
            cache = circuits.DistributionCache()
            config = GasConfig(engine=LazyTabulated(circuits.lazy_source(model, cache=cache), max_bits=8))
            search = lambda seed: jax.block_until_ready(qg.grover_min(costs, jax.random.key(seed), config=config))
            search(0)
            cache.clear()
            times, found = [], []
            for seed in range(runs):
                start = time.perf_counter()
                result = search(seed)
                times.append(time.perf_counter() - start)
                found.append(float(result.cost) == best)
                if seed == 0:
                    first_aer = f"{cache.simulations} / {cache.iterations}"
            start = time.perf_counter()
            search(0)
            again = time.perf_counter() - start
            later = f"{np.median(times[1:]):.2f}" if runs > 1 else "–"
            label = "none" if rates is None else f"{rates[0]:g}, {rates[1]:g}"
            rows.append(f"| {name} | {label} | {thresholds}, {eager:.0f} | {times[0]:.2f} | {later} | {again:.3f} | "
                        f"{first_aer} | {sum(found)}/{runs} | {peer_cell[0] if rates is None else '–'} | "
                        f"{peer_cell[1] if rates is None else '–'} |")
    rows += ["", f"Lazy: {runs} seeds per row on one cache; the eager table is what `engine=\"tabulated\"` "
             "simulates before its search starts (`circuits.tabulate`: every threshold × 16 rotations), "
             "estimated from two thresholds' Aer runs. GroverOptimizer: qiskit-optimization's defaults "
             "(`num_iterations=3`), `StatevectorSampler`, "
             + (f"{peer_runs} seeds" if peer and peer_runs else
                "not run here (`--gate-level-peer-runs 0`; the next section runs it on the integers ≤ 64 window)"
                if peer else "not installed here (`pip install qiskit-optimization`)") + "."]
    return rows


def bench_second_run(warm_runs: int = 3) -> list[str]:
    """``quantgraph run double-integrator --seeds 10`` in fresh processes: with the compilation cache
    off, into an empty cache folder (the first run), and again (``warm_runs`` times, median): the
    processes' wall time (Python's start and imports included) and the runs' own wall and compile
    time (their JSON).  Target: a second run takes at most half the first's wall time."""
    import json
    import tempfile

    command = [sys.executable, "-m", "quantgraph.cli", "run", "double-integrator", "--seeds", "10", "--json"]

    def run(cache) -> tuple[float, dict]:
        start = time.perf_counter()
        done = subprocess.run(command, check=True, capture_output=True, text=True,
                              env={**os.environ, "QUANTGRAPH_CACHE_DIR": str(cache)})
        return time.perf_counter() - start, json.loads(done.stdout)

    with tempfile.TemporaryDirectory() as folder:
        cases = [("cache off (`QUANTGRAPH_CACHE_DIR=off`)", [run("off")]),
                 ("first run, empty cache folder", [run(Path(folder) / "jax")]),
                 (f"second run, same folder (median of {warm_runs})", [run(Path(folder) / "jax")
                                                                       for _ in range(warm_runs)])]
    rows = ["| process | wall, whole process (s) | the run's wall (s) | of which compiling (s) |", "|---|---|---|---|"]
    medians = {}
    for name, runs in cases:
        wall = float(np.median([r[0] for r in runs]))
        inner = float(np.median([r[1]["wall_seconds"] for r in runs]))
        compiling = float(np.median([r[1]["compile_seconds"] for r in runs]))
        medians[name] = wall
        rows.append(f"| {name} | {wall:.1f} | {inner:.1f} | {compiling:.1f} |")
    first, second = list(medians.values())[1:]
    rows += ["", f"Second run / first run, whole process: **{second / first:.2f}** (target ≤ 0.5). "
             "`quantgraph` keeps compiled programs in the user's cache folder (`quantgraph.cache`); what is left "
             "of a second run is Python's start, the imports, JAX tracing and lowering the programs (which no "
             "cache skips) and the searches themselves."]
    return rows


def bench_studies() -> list[str]:
    """Wall time of every full study, run from an empty folder in a fresh process."""
    import tempfile

    from quantgraph.studies import STUDIES

    rows = ["| study | cells | wall time | command |", "|---|---|---|---|"]
    for name in (name for name in STUDIES if name != "graphs"):   # its own section, bench_graph_study
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "quantgraph.cli", "study", name, "--out", out], check=True,
                           capture_output=True)
            seconds = time.perf_counter() - start
            cells = len((Path(out) / f"{name}.jsonl").read_text().splitlines())
        rows.append(f"| {name} | {cells} | {seconds / 60:.1f} min ({seconds:.0f} s) | `quantgraph study {name}` |")
    return rows


def bench_graph_study() -> list[str]:
    """The full ``graphs`` study from an empty folder in a fresh process: its wall time (target
    < 30 min) and the time of each series; its outputs are copied to docs/results."""
    import json
    import shutil
    import tempfile

    with tempfile.TemporaryDirectory() as out:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "quantgraph.cli", "study", "graphs", "--out", out], check=True,
                       capture_output=True)
        seconds = time.perf_counter() - start
        records = [json.loads(line) for line in (Path(out) / "graphs.jsonl").read_text().splitlines()]
        for suffix in (".jsonl", ".json", ".md", ".png"):   # the cells too: a new summary needs no rerun
            shutil.copy(Path(out) / f"graphs{suffix}", ROOT / "docs" / "results" / f"graphs{suffix}")
    spent: dict[str, float] = {}
    for r in records:
        spent[r["cell"]["series"]] = spent.get(r["cell"]["series"], 0.0) + r["result"].get("seconds", 0.0)
    rows = [f"`quantgraph study graphs` from an empty folder, fresh process: **{seconds / 60:.1f} min** "
            f"({seconds:.0f} s, {len(records)} cells; target < 30 min). Seconds inside the cells' timed parts: "
            + ", ".join(f"{k} {v:.0f} s" for k, v in sorted(spent.items()))
            + " (the rest: building the graphs, the landmarks, compilation). Outputs copied to "
              "`docs/results/graphs.{jsonl,json,md,png}`."]
    return rows


SECTION_KEYS = ("all_costs", "write_path", "iteration", "gas", "statistics", "closed_loops", "batch_x0", "batched_search",
                "streaming", "rollout", "soft", "verify", "gate_level",
                "peer", "second_run", "studies", "graph_study")


def sections_to_run(bandwidth: float, fresh: float):
    """``(key, title, function)`` of every section, in report order."""
    return (("all_costs", "all_costs throughput (target ≥ 25 % of copy bandwidth)",
             lambda: bench_all_costs(bandwidth, fresh)),
            ("write_path", "all_costs write path: donated output, fused cost-and-count", bench_write_path),
            ("iteration", "One Grover iteration: JAX statevector vs Aer gate level (target ≥ 100×)",
             bench_grover_iteration),
            ("gas", "Whole GroverMin vs all_costs alone (target ≤ 3×)", bench_gas_vs_all_costs),
            ("statistics", "GroverMin default config: 2000 keys per n, random QUBOs", gas_statistics),
            ("closed_loops", "Closed loops of the paper's experiments (solve_batch)", bench_closed_loops),
            ("batch_x0", "64 initial states: solve_batch(x0=…) vs a loop of solve (target ≥ 3×)", bench_batch_x0),
            ("batched_search", "Batched GroverMin: 256 windows, search vs evaluation vs a loop", bench_batched_search),
            ("streaming", "Streamed windows past memory (targets: 30 bits < 60 s, 32 bits < 5 min)", bench_streaming),
            ("rollout", "Rollout windows: masked scan vs exact-length loop", bench_rollout_loop),
            ("soft", "Soft closed loop: forward + backward vs forward (target ≤ 5×)", bench_soft_gradient),
            ("verify", "Gate-level verification on Aer (`quantgraph verify`)", bench_verify),
            ("gate_level", "Gate-level GroverMin (Aer, lazy) vs qiskit-optimization's GroverOptimizer, 8-bit windows",
             bench_gate_level),
            ("peer", "GroverMin vs qiskit-optimization's GroverOptimizer on integer QUBOs (10 runs each)", bench_peer),
            ("second_run", "A second `quantgraph run` with the compilation cache (target ≤ ½ the first's wall time)",
             bench_second_run),
            ("studies", "Full studies from an empty folder (target < 30 min each)", bench_studies),
            ("graph_study", "Graph study: random graphs to 10⁶ nodes (target < 30 min)", bench_graph_study))


def previous_sections(report: Path) -> dict[str, list[str]]:
    """Every section of an earlier ``report`` by title, its lines under a note naming the commit
    that measured them (``--only`` and ``--skip-studies`` carry them over)."""
    if not report.exists():
        return {}
    lines = report.read_text().splitlines()
    commit = next((line.split("(commit ", 1)[1].split(")")[0].split(" ")[0].rstrip(";,") for line in lines
                   if line.startswith("Command:") and "(commit " in line), "unknown")
    out, title = {}, None
    for line in lines:
        if line.startswith("## "):
            title = line[3:]
            out[title] = []
        elif title is not None and not line.startswith(("*Carried over", "*Not rerun by")):
            out[title].append(line)
    for title, rows in out.items():
        while rows and not rows[0].strip():
            rows.pop(0)
        while rows and not rows[-1].strip():
            rows.pop()
        if not any(line.startswith("*Measured at commit") for line in rows):
            rows.insert(0, f"*Measured at commit {commit}.*")
            rows.insert(1, "")
    return out


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"jax {jax.__version__} ({jax.default_backend()})")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "BENCHMARKS.md", help="report file")
    parser.add_argument("--skip-studies", action="store_true", help="do not rerun the full studies (about 40 min): carry them over from --out")
    parser.add_argument("--batch-x0-rows", type=int, metavar="B", help=argparse.SUPPRESS)
    parser.add_argument("--stream-run", type=int, metavar="N", help=argparse.SUPPRESS)
    parser.add_argument("--only", metavar="NAMES", help="rerun only these sections (comma-separated keys: "
                        + ", ".join(SECTION_KEYS) + "); every other section is carried over from --out")
    parser.add_argument("--gate-level-peer-runs", type=int, metavar="K",
                        help="GroverOptimizer runs per window in the gate_level section (default 3; several "
                             "minutes each, 0 leaves them out)")
    args = parser.parse_args(argv)
    if args.gate_level_peer_runs is not None and args.gate_level_peer_runs < 0:
        parser.error(f"--gate-level-peer-runs takes a count ≥ 0, got {args.gate_level_peer_runs}")
    if args.stream_run:  # one streamed search in this process (bench_streaming)
        import json

        print(json.dumps(stream_run(args.stream_run)))
        return 0
    if args.batch_x0_rows:  # one table's rows in this process's devices (bench_batch_x0)
        print("\n".join(batch_x0_rows(args.batch_x0_rows)))
        return 0
    sections = []
    bandwidth, fresh = copy_bandwidth()
    sections.append(("Memory ceiling", [
        f"numpy copy of 128 MiB, bytes read + written per second: into a preallocated array "
        f"**{bandwidth / 1e9:.1f} GB/s**; into a fresh array (`a.copy()`, pays first-touch page "
        f"faults like any new JAX output) **{fresh / 1e9:.1f} GB/s**."]))
    print(sections[-1][1][0], flush=True)
    only = None if args.only is None else set(args.only.split(","))
    if only is not None and not only <= set(SECTION_KEYS):
        parser.error(f"--only takes section keys from {', '.join(SECTION_KEYS)}, got {args.only!r}")
    previous = previous_sections(args.out)
    ran = set()
    for key, title, fn in sections_to_run(bandwidth, fresh):
        if key == "gate_level" and args.gate_level_peer_runs is not None:
            fn = functools.partial(fn, peer_runs=args.gate_level_peer_runs)
        if key not in only if only is not None else (key in ("studies", "graph_study") and args.skip_studies):
            same = [old for old in previous if old.split(" (")[0] == title.split(" (")[0]]
            if same:
                sections.append((same[0], previous[same[0]]))
            continue
        rows = fn()
        ran.add(key)
        print(f"\n{title}\n" + "\n".join(rows), flush=True)
        sections.append((title, rows))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                            text=True).stdout.strip()
    rerun = "" if only is None else ("; only the sections named rerun, every other one is carried over from the "
                                     "previous report under the commit that measured it")
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "quantgraph", "experiments",
                            "pyproject.toml"], cwd=ROOT, capture_output=True, text=True).stdout.strip()  # what is measured
    text = ["# Benchmarks", "",
            f"Command: `python experiments/benchmark.py{'' if only is None else ' --only ' + args.only}"
            f"{' --skip-studies' if args.skip_studies else ''}"
            f"{'' if args.gate_level_peer_runs is None or 'gate_level' not in ran else f' --gate-level-peer-runs {args.gate_level_peer_runs}'}` "
            f"(commit {commit or 'unknown'}{' with uncommitted changes' if dirty else ''}{rerun}). "
            f"Machine: {machine()}. Medians after compilation; ratios measured side by side in one run per section.",
            ""]
    for title, rows in sections:
        text += [f"## {title}", "", *rows, ""]
    text += ["## Why the misses", "", NOTES.strip(), ""]
    write_text_atomic(args.out, "\n".join(text))
    print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
