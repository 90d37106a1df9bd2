"""Study ``gas-schedules``: GroverMin's growth schedules side by side.

The rotation bound grows by ``λ`` per round: ``paper`` (λ = 2), ``bbht``
(λ = 6/5, the default) and ``durr_hoyer`` (λ = 8/7), each with the
stagnation stop at patience ``4·√N``.  One random Gaussian QUBO per size
``n = 8, 10, 12, 14, 16`` (``numpy.random.default_rng(n)``); a cell is one
search (key ``i`` of ``jax.random.split(jax.random.key(n), keys)``), and
success is the true minimum returned.  ``--seeds N`` sets the keys per window
(default 500).
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.search.engines import ENGINES
from quantgraph.search.gas import GasConfig, grover_min_traced
from quantgraph.studies.common import Study
from quantgraph.window.qubo import all_costs, make_qubo

SCHEDULES = (("paper", "λ = 2 (paper)"), ("bbht", "λ = 6/5 (BBHT, default)"), ("durr_hoyer", "λ = 8/7 (Dürr–Høyer)"))
SIZES = (8, 10, 12, 14, 16)
KEYS = 500


def _grid(quick: bool, seeds: int | None = None) -> list[dict]:
    sizes = (8,) if quick else SIZES
    keys = seeds or (50 if quick else KEYS)
    return [{"growth": growth, "n": n, "seed": k} for growth, _ in SCHEDULES for n in sizes for k in range(keys)]


@functools.lru_cache(maxsize=None)
def instance(n: int) -> jax.Array:
    """Every string's cost of the random Gaussian QUBO of size ``n`` (seeded by ``n``)."""
    rng = np.random.default_rng(n)
    Q = rng.normal(size=(n, n))
    return all_costs(make_qubo((Q + Q.T) / 2, rng.normal(size=n), 0.0))


@functools.lru_cache(maxsize=None)
def _search(growth: str):
    config = GasConfig(growth=growth)
    return jax.jit(jax.vmap(lambda c, k: grover_min_traced(c, k, jnp.inf, config), in_axes=(None, 0)))


def _evaluate(config: dict, seeds: list) -> list[dict]:
    n = config["n"]
    costs = instance(n)
    keys = jax.random.split(jax.random.key(n), max(seeds) + 1)[np.asarray(seeds)]  # key i of any split
    res = jax.device_get(_search(config["growth"])(costs, keys))
    best = float(jnp.min(costs))
    return [{"cost": float(res.cost[i]), "queries": int(res.queries[i]), "optimal": bool(res.cost[i] == best)}
            for i in range(len(seeds))]


def _summarize(rows: list) -> dict:
    sizes = list(dict.fromkeys(c["n"] for c, _ in rows))
    table = []
    for growth, label in SCHEDULES:
        for n in sizes:
            rs = [r for c, r in rows if c["growth"] == growth and c["n"] == n]
            if rs:
                queries = float(np.mean([r["queries"] for r in rs]))
                table.append({"growth": growth, "label": label, "n": n, "keys": len(rs),
                              "success": float(np.mean([r["optimal"] for r in rs])), "queries_mean": queries,
                              "queries_per_sqrt_N": queries / math.sqrt(2**n)})
    counts = sorted({r["keys"] for r in table})
    keys = str(counts[0]) if len(counts) == 1 else f"{counts[0]}–{counts[-1]}"
    return {"sizes": sizes, "rows": table, "conclusion": f"Stagnation stop, patience 4·√N; {keys} keys per window."}


def _table(summary: dict) -> str:
    sizes = summary["sizes"]
    lines = ["| schedule | " + " | ".join(f"n={n}: success, queries/√N" for n in sizes) + " |",
             "|---|" + "---|" * len(sizes)]
    for growth, label in SCHEDULES:
        cells = {r["n"]: f"{r['success']:.3f}, {r['queries_per_sqrt_N']:.2f}" for r in summary["rows"]
                 if r["growth"] == growth}
        if cells:
            lines.append(f"| {label} | " + " | ".join(cells.get(n, "–") for n in sizes) + " |")
    return "\n".join(lines)


def _figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_schedules

    return plot_schedules(summary, path)


def _memory(config: dict, batch: int) -> int:
    # one table of the costs (shared by the batch) and each search's state and histories
    return ENGINES["analytic"].bytes_per_string * 2 ** config["n"] + 2**16 * batch


STUDY = Study("gas-schedules", _grid, _evaluate, _summarize, _memory, _table, _figure,
              lambda cell: {"cost": "number", "queries": "int", "optimal": "bool"}, batch=KEYS, seeds=KEYS)
