"""Shared pieces of the studies: the ``Study`` record and the helpers every study uses.

A study is a grid of cells (a configuration × a seed) run by
``sweeps.run_sweep`` (closed loops batched with ``solve_batch``) and a summary
of plain numbers (``studies.run_study`` writes them).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.search.engines import ENGINES


@dataclasses.dataclass(frozen=True)
class Study:
    """A sweep and its summary: ``grid(quick) -> cells``, ``evaluate(config, seeds) -> results``,
    ``summarize(rows) -> dict`` (``rows`` ``[(cell, result)]``), ``memory(config, n) -> bytes``,
    ``table(summary) -> markdown``, ``figure(summary, path)``, ``fields(cell) -> {name: kind}``
    (what every result holds, ``sweeps.check_result``: a results file is checked line by line).
    ``seeds``: for a grid that takes a number of seeds per configuration, ``grid(quick, seeds)``
    (``quantgraph study NAME --seeds N``), the full grid's; ``None``: the grid is fixed."""

    name: str
    grid: Callable[[bool], list[dict]]
    evaluate: Callable[[dict, list], list[dict]]
    summarize: Callable[[list], dict]
    memory: Callable[[dict, int], int]
    table: Callable[[dict], str]
    figure: Callable[[dict, Path], Path]
    fields: Callable[[dict], dict]
    batch: int = 10
    seeds: int | None = None


def seed_keys(seeds) -> jax.Array:
    """The keys ``jax.random.key(s)`` of a non-empty list of ``seeds``, as one batch."""
    seeds = list(seeds)
    if not seeds:
        raise ValueError("seed_keys: the list of seeds is empty, so the batch of keys would be; pass at least one")
    return jnp.stack([jax.random.key(int(s)) for s in seeds])


def window_bytes(n_bits: int, batch: int) -> int:
    """Peak bytes of a batch of searches over ``2**n_bits`` costs: the costs, the
    sorted table and the pivot compaction (~6 arrays of float64); batches over
    the analytic engine's ``vmap_bits`` run one seed at a time (``solve_batch``); a QUBO
    window that does not fit is streamed (``window.stream.stream_bytes``)."""
    from quantgraph.search.gas import GasConfig, streams
    from quantgraph.window.stream import stream_bytes

    if streams(n_bits, GasConfig()):  # one seed at a time: the stream and the search's history
        return stream_bytes(n_bits) + GasConfig().history_bytes(2**n_bits)
    engine = ENGINES["analytic"]
    return engine.bytes_per_string * 2**n_bits * (batch if n_bits <= engine.vmap_bits else 1)


STREAMED_SEEDS = range(3)   # seeds of a study's cells past 24 bits (a streamed search: seconds to minutes)


def mean_std(values) -> tuple[float, float]:
    """Mean and standard deviation of the values that are not ``None`` (NaN, NaN if none are)."""
    values = np.asarray([v for v in values if v is not None], dtype=float)
    return (float(values.mean()), float(values.std())) if values.size else (math.nan, math.nan)


CLOSED_LOOP_FIELDS = {"cost": "number", "queries": "int", "rounds": "int", "queries_per_window": "number",
                      "window_optimal": "number", "fallback": "number", "final_state": "numbers",
                      "local_queries": "int"}


def closed_loop_records(sol, seeds, check: bool) -> list[dict]:
    """One result record per seed of a batch ``Solution`` ``sol`` (cost, queries, rounds, windows optimal, final state)."""
    out = []
    for i in range(len(seeds)):
        out.append({"cost": float(sol.cost[i]), "queries": int(np.sum(sol.queries[i])),
                    "rounds": int(np.sum(sol.rounds[i])),
                    "queries_per_window": float(np.mean(sol.queries[i])),
                    "window_optimal": float(np.mean(sol.window_optimal[i])) if check else None,
                    "fallback": float(np.mean(sol.fallback[i])),
                    "final_state": np.asarray(sol.xs[i, -1]).tolist(),
                    "local_queries": int(np.sum(sol.local.queries[i])) if sol.local is not None else 0})
    return out


# what ``solution_records`` keeps of each seed of a batched ``Solution`` (and ``LOCAL_FIELDS`` of its local stage)
SOLUTION_FIELDS = {"xs": "numbers", "us": "numbers", "cost": "number", "feasible": "bool",
                   "window_queries": "numbers", "window_optimal": "numbers", "window_fallback": "numbers",
                   "window_status": "numbers"}
LOCAL_FIELDS = {"local_xs": "numbers", "local_us": "numbers", "local_cost": "number", "local_queries": "numbers"}


def solution_records(sol, n: int) -> list[dict]:
    """The first ``n`` seeds of a batched ``Solution`` (numpy arrays) as JSON records, whole
    trajectories and per-window arrays (``SOLUTION_FIELDS``, with its local stage ``LOCAL_FIELDS``):
    what ``stacked`` turns back into arrays."""
    out = []
    for i in range(n):
        rec = {"xs": sol.xs[i].tolist(), "us": sol.us[i].tolist(), "cost": float(sol.cost[i]),
               "feasible": bool(sol.feasible[i]), "window_queries": sol.queries[i].tolist(),
               "window_optimal": sol.window_optimal[i].astype(int).tolist(),
               "window_fallback": sol.fallback[i].astype(int).tolist(), "window_status": sol.status[i].tolist()}
        if sol.local is not None:
            rec.update(local_xs=sol.local.xs[i].tolist(), local_us=sol.local.us[i].tolist(),
                       local_cost=float(sol.local.cost[i]), local_queries=sol.local.queries[i].tolist())
        out.append(rec)
    return out


def stacked(results: list) -> SimpleNamespace:
    """``solution_records`` of some seeds as a batched ``Solution``'s arrays (what the summaries of
    ``paper`` read); ``local`` is ``None`` unless the records hold a local stage."""
    def arr(name, dtype):
        return np.asarray([r[name] for r in results], dtype=dtype)

    local = None
    if results and "local_xs" in results[0]:
        local = SimpleNamespace(xs=arr("local_xs", float), us=arr("local_us", float), cost=arr("local_cost", float),
                                queries=arr("local_queries", np.int64))
    return SimpleNamespace(xs=arr("xs", float), us=arr("us", float), cost=arr("cost", float),
                           feasible=arr("feasible", bool), queries=arr("window_queries", np.int64),
                           window_optimal=arr("window_optimal", bool), fallback=arr("window_fallback", bool),
                           status=arr("window_status", np.int32), local=local)


def fit_line(x, y) -> dict:
    """Least squares ``y = a + b·x`` with ``R²``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 2:
        return {"slope": math.nan, "intercept": math.nan, "r2": math.nan, "points": int(x.size)}
    b, a = np.polyfit(x, y, 1)
    resid = y - (a + b * x)
    total = np.sum((y - y.mean()) ** 2)
    return {"slope": float(b), "intercept": float(a),
            "r2": float(1 - np.sum(resid**2) / total) if total > 0 else 1.0, "points": int(x.size)}


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A Markdown table of ``rows`` under ``header`` (floats to 4 significant digits, missing values as –)."""
    def fmt(v):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return "–"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)
