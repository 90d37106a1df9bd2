"""Study ``double-integrator``: paper Fig. 3, the paper configuration over seeds, local (LS) and
global (GS) stages, beside the exact receding-horizon loop and the CasADi references.

1. The paper configuration (docs/paper.md, ``paper.double_integrator_setup``: local stage
   ``M = 10``, global stage ``M = 6``, ``N_c = 2``, policy ``shifted``); a cell is one seed
   (key ``i`` of ``paper.paper_keys``, as ``quantgraph run double-integrator``), ``--seeds N``
   sets their number (default 10).  The summary is ``paper.run_double_integrator``'s.
2. The receding-horizon loop searched *exhaustively* in every window (``M = 6``, ``N_c = 2``):
   ``exhaustive_receding_cost``, the cost every seed reaches when GroverMin finds each
   window's optimum.
3. The continuous-control references (CasADi, the ``reference`` extra): the receding-horizon
   loop with ``N_c = 2``, the open-loop optimum, the continuous-time optimum (8 collocation
   intervals per step), under ``casadi``.

``NAME.png`` is the mean ± σ of ``q``, ``q̇`` and ``u`` for LS and GS, ``NAME.md`` one line and
a table of the costs.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from quantgraph._extras import require
from quantgraph.model.examples import double_integrator_problem
from quantgraph.solver.config import QuantGraphConfig
from quantgraph.solver.receding import solve
from quantgraph.studies.common import (LOCAL_FIELDS, SOLUTION_FIELDS, Study, solution_records, stacked,
                                       window_bytes)
from quantgraph.studies.paper import double_integrator_setup, double_integrator_summary, paper_keys, solve_seeds

SEEDS = 10
REFERENCES = ("receding_horizon", "open_loop", "continuous_time")
STATE_NAMES = ("q [m]", "q̇ [m/s]")


def _grid(quick: bool, seeds: int | None = None) -> list[dict]:
    # the references first: without CasADi the sweep stops before any closed loop runs
    cells = [{"part": "casadi", "reference": name, "seed": 0} for name in REFERENCES]
    cells.append({"part": "exhaustive", "seed": 0})
    return cells + [{"part": "paper", "seed": s} for s in range(seeds or (2 if quick else SEEDS))]


def _reference(name: str, problem):
    require("casadi", "reference", "the double-integrator study (its CasADi references)")
    from quantgraph.references import continuous as reference

    if name == "receding_horizon":
        return reference.receding_horizon_optimum(problem, 2)
    if name == "open_loop":
        return reference.open_loop_optimum(problem)
    return reference.continuous_time_optimum(problem, dt=0.1, intervals_per_step=8)


def _evaluate(config: dict, seeds: list) -> list[dict]:
    if config["part"] == "paper":
        problem, solver_config = double_integrator_setup()
        return solution_records(solve_seeds(problem, solver_config, len(seeds), keys=paper_keys(seeds)), len(seeds))
    problem = double_integrator_problem()
    if config["part"] == "exhaustive":
        sol = solve(problem, jax.random.key(0), QuantGraphConfig(global_bits=6, control_horizon=2), "exhaustive")
        return [{"cost": float(sol.cost), "final_state": np.asarray(sol.xs[-1]).tolist()} for _ in seeds]
    ref = _reference(config["reference"], problem)
    return [{"cost": float(ref.cost), "status": str(ref.status)} for _ in seeds]


FIELDS = {"paper": {**SOLUTION_FIELDS, **LOCAL_FIELDS}, "exhaustive": {"cost": "number", "final_state": "numbers"},
          "casadi": {"cost": "number", "status": "text"}}


def _memory(config: dict, batch: int) -> int:
    """The global stage's windows (``M·N_c = 12`` bits) and, for the paper's, the local stage's (10)."""
    return window_bytes(12, batch) + window_bytes(10, batch) if config["part"] == "paper" else window_bytes(12, 1)


def _summarize(rows: list) -> dict:
    results = [r for c, r in rows if c["part"] == "paper"]
    sol = stacked(results)
    summary = double_integrator_summary(sol, double_integrator_setup()[1])
    summary["exhaustive_receding_cost"] = next(r["cost"] for c, r in rows if c["part"] == "exhaustive")
    summary["casadi"] = {c["reference"]: r["cost"] for c, r in rows if c["part"] == "casadi"}
    optimal = [r["cost"] for r in summary["per_seed"] if r["window_optimal_fraction"] == 1.0]
    summary["conclusion"] = (
        f"QuantGraph, paper config on the double integrator, {summary['seeds']} seeds: GS cost "
        f"{summary['cost_mean']:.6g} ± {summary['cost_std']:.2g} (LS {summary['local_cost_mean']:.6g}), "
        f"|q_T − 1| = {summary['final_position_error_mean']:.3g}, window optimum found in "
        f"{summary['window_optimal_fraction']:.1%} of windows ({len(optimal)} seeds in every window); "
        f"the exhaustive receding-horizon loop costs {summary['exhaustive_receding_cost']:.6g}.")
    summary["trajectories"] = {"LS": [sol.local.xs.tolist(), sol.local.us.tolist()],
                               "GS": [sol.xs.tolist(), sol.us.tolist()]}
    return summary


def _table(summary: dict) -> str:
    rows = [("QuantGraph, global stage (GS), mean over seeds", summary["cost_mean"], summary["queries_mean"]),
            ("QuantGraph, local stage (LS), mean over seeds", summary["local_cost_mean"],
             summary["local_queries_mean"]),
            ("receding horizon, exhaustive window search (M = 6)", summary["exhaustive_receding_cost"], None)]
    labels = {"receding_horizon": "receding horizon, continuous controls (CasADi)",
              "open_loop": "open-loop optimum, continuous controls (CasADi)",
              "continuous_time": "continuous-time optimum (CasADi, 8 collocation intervals per step)"}
    rows += [(labels[name], cost, None) for name, cost in summary["casadi"].items()]
    lines = ["| closed loop | cost | queries |", "|---|---|---|"]
    lines += [f"| {label} | {cost:.6g} | {'–' if queries is None else f'{queries:.1f}'} |"
              for label, cost, queries in rows]
    return "\n".join(lines)


def _figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_closed_loops

    return plot_closed_loops(summary["trajectories"], STATE_NAMES, summary["dt"], path,
                             title=f"double integrator, paper config, {summary['seeds']} seeds")


STUDY = Study("double-integrator", _grid, _evaluate, _summarize, _memory, _table, _figure,
              lambda cell: FIELDS[cell["part"]], seeds=SEEDS)
