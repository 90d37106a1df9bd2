"""Study ``warm-start``: the threshold policies and the local stage's warm start.

Policies ``paper``/``shifted``/``cold`` with and without the local stage
(queries, rounds, success); the static graph with and without its local stage
(pruned share).
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from quantgraph.model.examples import double_integrator_problem
from quantgraph.solver.batch import solve_batch
from quantgraph.solver.config import POLICIES, QuantGraphConfig
from quantgraph.studies.common import (CLOSED_LOOP_FIELDS, Study, closed_loop_records, markdown_table,
                                       mean_std, seed_keys, window_bytes)

WARM_POLICIES = POLICIES
# quick: a warm and the cold policy (each policy and stage a program to compile); shifted with the
# local stage is the paper configuration, without it the queries study's T = 12
QUICK_POLICIES = ("shifted", "cold")


def _warm_grid(quick: bool) -> list[dict]:
    seeds = range(2) if quick else range(10)
    cells = [{"problem": "double-integrator", "policy": p, "local": loc, "seed": s}
             for p in (QUICK_POLICIES if quick else WARM_POLICIES) for loc in (True, False) for s in seeds]
    cells += [{"problem": "static-graph", "policy": "paper", "local": loc, "seed": s}
              for loc in (True, False) for s in seeds]
    return cells


def _warm_evaluate(config: dict, seeds: list) -> list[dict]:
    if config["problem"] == "static-graph":
        from quantgraph.graphs.dag import paper_static_graph, solve_graph

        graph = paper_static_graph()
        out = []
        for s in seeds:
            sol = solve_graph(graph, "a", "h", jax.random.key(int(s)), local=config["local"],
                              encoding="per-step")
            out.append({"cost": sol.cost, "queries": sol.queries, "rounds": sol.rounds,
                        "local_queries": sol.local_queries, "optimal": bool(sol.optimal),
                        "pruned_fraction": sol.pruned_fraction})
        return out
    config_ = QuantGraphConfig(local_bits=10 if config["local"] else None, global_bits=6, control_horizon=2,
                               policy=config["policy"])
    sol = jax.device_get(solve_batch(double_integrator_problem(), seed_keys(seeds), config_, "gas", check=True))
    records = closed_loop_records(sol, seeds, check=True)
    for i, record in enumerate(records):
        record["us"] = np.asarray(sol.us[i]).tolist()   # the closed loop's decisions, compared in the summary
    return records


def _warm_fields(cell: dict) -> dict:
    if cell["problem"] == "static-graph":
        return {"cost": "number", "queries": "int", "rounds": "int", "local_queries": "int", "optimal": "bool",
                "pruned_fraction": "number"}
    return {**CLOSED_LOOP_FIELDS, "us?": "numbers"}


def _same_loop(record: dict, us_exhaustive: np.ndarray, J_rh: float, u_range: float) -> bool:
    """The closed loop took the exhaustive loop's controls: equal up to ``1e-9`` of the control range,
    far below the ``4.7e-4`` by which any two different levels of the 6- and 10-bit grids (global and
    local stage) differ, and far above rounding.  A record from before controls were kept compares
    its cost exactly."""
    if "us" not in record:
        return record["cost"] == J_rh
    us = np.asarray(record["us"], float)
    return us.shape == us_exhaustive.shape and bool(np.all(np.abs(us - us_exhaustive) <= 1e-9 * u_range))


def _warm_memory(config: dict, batch: int) -> int:
    return window_bytes(12, batch) + (window_bytes(10, batch) if config["local"] else 0)


def _warm_summarize(rows: list) -> dict:
    exhaustive = jax.device_get(solve_batch(double_integrator_problem(), seed_keys([0]),
                                            QuantGraphConfig(global_bits=6, control_horizon=2, policy="cold"),
                                            "exhaustive", check=True))
    J_rh = float(exhaustive.cost[0])
    us_exhaustive = np.asarray(exhaustive.us[0], float)
    grid = double_integrator_problem().grid
    u_range = float(np.max(np.asarray(grid.u_max) - np.asarray(grid.u_min)))
    table = []
    for policy in WARM_POLICIES:
        for local in (True, False):
            rs = [r for c, r in rows if c["problem"] == "double-integrator" and c["policy"] == policy
                  and c["local"] == local]
            if not rs:
                continue
            q, q_std = mean_std([r["queries"] for r in rs])
            rd, rd_std = mean_std([r["rounds"] for r in rs])
            table.append({"policy": policy, "local": local, "seeds": len(rs), "queries_mean": q, "queries_std": q_std,
                          "rounds_mean": rd, "rounds_std": rd_std,
                          "local_queries_mean": mean_std([r["local_queries"] for r in rs])[0],
                          "window_optimal": mean_std([r["window_optimal"] for r in rs])[0],
                          "fallback": mean_std([r["fallback"] for r in rs])[0],
                          "cost_mean": mean_std([r["cost"] for r in rs])[0],
                          "equals_exhaustive_loop": float(np.mean([_same_loop(r, us_exhaustive, J_rh, u_range)
                                                                   for r in rs]))})
    graph = []
    for local in (True, False):
        rs = [r for c, r in rows if c["problem"] == "static-graph" and c["local"] == local]
        if rs:
            graph.append({"local": local, "seeds": len(rs), "queries_mean": mean_std([r["queries"] for r in rs])[0],
                          "local_queries_mean": mean_std([r["local_queries"] for r in rs])[0],
                          "optimal": float(np.mean([r["optimal"] for r in rs])),
                          "pruned_fraction": rs[0]["pruned_fraction"]})
    best = min(table, key=lambda r: r["queries_mean"])
    cold = next(r for r in table if r["policy"] == "cold" and not r["local"])
    found = ", ".join(f"{r['policy']}{'+local' if r['local'] else ''} {r['window_optimal']:.1%}" for r in table)
    conclusion = (f"Warm starts (double integrator, paper config): the fewest global-stage queries come from "
                  f"policy '{best['policy']}' {'with' if best['local'] else 'without'} the local stage "
                  f"({best['queries_mean']:.0f} against {cold['queries_mean']:.0f} cold, "
                  f"{best['queries_mean'] / cold['queries_mean'] - 1:+.0%}); window optimum found: {found}.")
    if len(graph) == 2:
        conclusion += (f" Static graph: the local threshold prunes {graph[0]['pruned_fraction']:.0%} of paths; "
                       f"global queries {graph[0]['queries_mean']:.1f} with it (plus "
                       f"{graph[0]['local_queries_mean']:.1f} local), {graph[1]['queries_mean']:.1f} without.")
    return {"exhaustive_loop_cost": J_rh, "rows": table, "static_graph": graph, "conclusion": conclusion}


def _warm_table(summary: dict) -> str:
    di = markdown_table(["policy", "local stage", "global queries (mean ± σ)", "rounds (mean ± σ)", "local queries",
                    "window optimum found", "fallback windows", "closed loop = exhaustive loop"],
                   [[r["policy"], "yes" if r["local"] else "no", f"{r['queries_mean']:.0f} ± {r['queries_std']:.0f}",
                     f"{r['rounds_mean']:.0f} ± {r['rounds_std']:.0f}", r["local_queries_mean"], r["window_optimal"],
                     r["fallback"], r["equals_exhaustive_loop"]] for r in summary["rows"]])
    graph = markdown_table(["local stage", "global queries", "local queries", "optimal", "pruned share"],
                      [["yes" if r["local"] else "no", r["queries_mean"], r["local_queries_mean"], r["optimal"],
                        r["pruned_fraction"]] for r in summary["static_graph"]])
    return f"{di}\n\nStatic graph (Table I):\n\n{graph}"


def _warm_figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_warm_start

    return plot_warm_start(summary, path)


STUDY = Study("warm-start", _warm_grid, _warm_evaluate, _warm_summarize, _warm_memory,
              _warm_table, _warm_figure, _warm_fields)
