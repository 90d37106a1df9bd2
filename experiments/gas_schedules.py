"""GroverMin schedules side by side: growth λ (paper 2, BBHT 6/5, Dürr–Høyer 8/7).

Run: `python experiments/gas_schedules.py [--keys 500]`.  Stagnation stop with
patience 4·√N for every schedule; random Gaussian QUBOs n = 8, 10, 12, 14, 16;
success = the true minimum returned.  Writes ``experiments/results/gas-schedules.md``.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import quantgraph as qg
from quantgraph._io import write_text_atomic
from quantgraph.cli import positive_int
from quantgraph.search.gas import GasConfig, grover_min_traced

ROOT = Path(__file__).resolve().parents[1]
SCHEDULES = (("paper", "λ = 2 (paper)"), ("bbht", "λ = 6/5 (BBHT, default)"), ("durr_hoyer", "λ = 8/7 (Dürr–Høyer)"))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--keys", type=positive_int, default=500, help="searches per window (default 500)")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results")
    args = parser.parse_args(argv)
    sizes = (8, 10, 12, 14, 16)
    lines = ["| schedule | " + " | ".join(f"n={n}: success, queries/√N" for n in sizes) + " |",
             "|---|" + "---|" * len(sizes)]
    for growth, label in SCHEDULES:
        config = GasConfig(growth=growth)
        search = jax.jit(jax.vmap(lambda c, k: grover_min_traced(c, k, jnp.inf, config), in_axes=(None, 0)))
        cells = []
        for n in sizes:
            rng = np.random.default_rng(n)
            Q = rng.normal(size=(n, n))
            costs = qg.all_costs(qg.make_qubo((Q + Q.T) / 2, rng.normal(size=n), 0.0))
            res = search(costs, jax.random.split(jax.random.key(n), args.keys))
            success = float(np.mean(np.asarray(res.cost) == float(jnp.min(costs))))
            cells.append(f"{success:.3f}, {float(np.mean(res.queries)) / math.sqrt(2**n):.2f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    text = (f"Stagnation stop, patience 4·√N; {args.keys} keys per window.\n\n" + "\n".join(lines) + "\n")
    write_text_atomic(args.out / "gas-schedules.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
