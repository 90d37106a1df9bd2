"""The paper's three experiments, run end to end into JSON-ready summaries.

* ``static_graph``: Table I (paths and costs, local path, pruned share, optimum).
* ``double_integrator``: paper config, local stage ``M = 10`` then global stage
  ``M = 6``, ``N_c = 2``, over seeds (paper Fig. 3).
* ``cart_pole``: paper config (no local stage, ``M = 5`` then 7, ``N_c = 2``), over
  seeds (paper Fig. 4).

Each ``run_*`` returns ``(summary, arrays)``: ``summary`` a dict of plain
numbers (what ``quantgraph run --json`` prints), ``arrays`` the trajectories
for figures.
"""

from __future__ import annotations

from typing import Callable

import jax
import numpy as np

from .examples import cart_pole_bits, cart_pole_problem, double_integrator_problem
from .gas import GasConfig
from .graphs import paper_static_graph, solve_graph
from .solver import QuantGraphConfig, solve_batch

PROBLEMS = ("static-graph", "double-integrator", "cart-pole")


def wrap_angle(theta):
    """Angle in ``[−π, π)``."""
    return (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi


def _solve_seeds(problem, config, seeds: int, progress: Callable | None, search: str = "gas"):
    """``solve_batch`` over ``seeds`` keys (one compiled program), as numpy arrays."""
    keys = jax.random.split(jax.random.key(2025), seeds)
    sol = jax.device_get(solve_batch(problem, keys, config, search))
    if progress:
        for _ in range(seeds):
            progress()
    return sol


def _closed_loop_summary(name, sol, seeds, config, extra=None) -> dict:
    final = np.asarray(sol.xs[:, -1])
    summary = {
        "problem": name, "seeds": seeds, "policy": config.policy,
        "cost_mean": float(np.mean(sol.cost)), "cost_std": float(np.std(sol.cost)),
        "final_state_mean": final.mean(axis=0).tolist(), "final_state_std": final.std(axis=0).tolist(),
        "queries_mean": float(np.mean(np.sum(sol.queries, axis=1))),
        "queries_per_window_mean": float(np.mean(sol.queries)),
        "window_optimal_fraction": float(np.mean(sol.window_optimal)),
        "fallback_fraction": float(np.mean(sol.fallback)),
        "feasible_fraction": float(np.mean(sol.feasible)),
    }
    summary.update(extra or {})
    return summary


def run_double_integrator(seeds: int = 10, policy: str = "shifted", progress=None, gas=GasConfig(),
                          prediction_horizon=None):
    """Paper config (DESIGN.md §3) over ``seeds`` keys: summary and LS/GS trajectories."""
    problem = double_integrator_problem()
    config = QuantGraphConfig(local_bits=10, global_bits=6, control_horizon=2, policy=policy, gas=gas,
                              prediction_horizon=prediction_horizon)
    sol = _solve_seeds(problem, config, seeds, progress)
    final = np.asarray(sol.xs[:, -1, 0])
    summary = _closed_loop_summary("double-integrator", sol, seeds, config, {
        "local_cost_mean": float(np.mean(sol.local.cost)), "local_cost_std": float(np.std(sol.local.cost)),
        "local_queries_mean": float(np.mean(np.sum(sol.local.queries, axis=1))),
        "final_position_error_mean": float(np.mean(np.abs(final - 1.0))),
        "final_position_error_std": float(np.std(np.abs(final - 1.0))),
        "global_le_local_all_seeds": bool(np.all(sol.cost <= sol.local.cost)),
    })
    arrays = {"LS": (sol.local.xs, sol.local.us), "GS": (sol.xs, sol.us)}
    return summary, arrays


CART_POLE_PAPER = dict(horizon=60, dt=0.05, control_horizon=2, coarse=5, fine=7)
# The nearest configuration that swings up: the paper's, with each window predicting
# 15 steps (0.75 s) instead of to T (experiments/cart_pole.py).
CART_POLE_SWING_UP_HORIZON = 15


def run_cart_pole(seeds: int = 10, policy: str = "shifted", progress=None, gas=GasConfig(),
                  horizon=CART_POLE_PAPER["horizon"], dt=CART_POLE_PAPER["dt"],
                  control_horizon=CART_POLE_PAPER["control_horizon"], coarse=CART_POLE_PAPER["coarse"],
                  fine=CART_POLE_PAPER["fine"], prediction_horizon=None):
    """Cart-pole swing-up over ``seeds`` keys (no local stage); ``prediction_horizon``
    ``None`` is the paper's window to ``T``."""
    problem = cart_pole_problem(horizon=horizon, dt=dt, bits=fine)
    config = QuantGraphConfig(global_bits=cart_pole_bits(horizon, control_horizon, coarse, fine),
                              control_horizon=control_horizon, policy=policy, gas=gas,
                              prediction_horizon=prediction_horizon)
    sol = _solve_seeds(problem, config, seeds, progress)
    theta_T = wrap_angle(sol.xs[:, -1, 1])
    rate_T = np.asarray(sol.xs[:, -1, 3])
    swung = (np.abs(theta_T) < 0.1) & (np.abs(rate_T) < 1.0)
    summary = _closed_loop_summary("cart-pole", sol, seeds, config, {
        "horizon": horizon, "dt": dt, "control_horizon": control_horizon, "bits": [coarse, fine],
        "prediction_horizon": prediction_horizon,
        "final_angle_wrapped_mean": float(np.mean(theta_T)),
        "final_angle_wrapped_abs_max": float(np.max(np.abs(theta_T))),
        "final_rate_abs_max": float(np.max(np.abs(rate_T))),
        "swung_up_fraction": float(np.mean(swung)),
    })
    return summary, {"GS": (sol.xs, sol.us)}


def run_static_graph(seeds: int = 10, progress=None, gas=GasConfig()):
    """Table I over ``seeds`` keys: paths, local stage, pruned share, best path."""
    graph = paper_static_graph()
    keys = jax.random.split(jax.random.key(2025), seeds)
    sols = []
    for k in keys:
        sols.append(solve_graph(graph, "a", "h", k, gas=gas))
        if progress:
            progress()
    first = sols[0]
    summary = {
        "problem": "static-graph", "seeds": seeds,
        "paths": [{"path": "-".join(p), "cost": c} for p, c in first.paths],
        "local_path": "-".join(first.local_path), "local_cost": first.local_cost,
        "pruned_fraction": first.pruned_fraction,
        "best_path": "-".join(min(sols, key=lambda s: s.cost).path),
        "best_cost": float(min(s.cost for s in sols)),
        "cost_mean": float(np.mean([s.cost for s in sols])), "cost_std": float(np.std([s.cost for s in sols])),
        "optimal_fraction": float(np.mean([s.optimal for s in sols])),
        "queries_mean": float(np.mean([s.queries for s in sols])),
        "local_queries_mean": float(np.mean([s.local_queries for s in sols])),
    }
    return summary, {}
