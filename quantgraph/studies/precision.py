"""Study ``precision`` (and ``precision-cart-pole``): precision per bit and per query budget.

The double integrator (paper config, ``N_c = 2``), ``M = 2 … 12``: closed-loop
cost with exhaustive window search and with GroverMin (measured queries),
errors against the CasADi references (continuous-control receding horizon,
open loop, continuous time), the window-level discretisation error
``ε_w(M) = mean_t [min_b L_t(b) − min_u L_t(u)]`` at the continuous loop's
states, and the budget view: for ``Q`` queries per window,
``ε_c(Q) = min{ε_w(M) : 4^M ≤ Q}`` (exhaustive) against
``ε_q(Q) = min{ε_w(M) : q̄(M) ≤ Q}`` (GroverMin, measured ``q̄``); the fitted
slope of ``log ε_q`` on ``log ε_c`` tests ``ε_q ≈ ε_c²`` (slope 2).  The same
on the paper's cart pole.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.model.examples import double_integrator_problem
from quantgraph.solver.batch import solve_batch
from quantgraph.solver.config import QuantGraphConfig, streams_window
from quantgraph.solver.receding import global_window_costs
from quantgraph.window.qubo import window_qubo_traced
from quantgraph.window.spec import Window
from quantgraph.window.stream import stream_min, stream_tables
from quantgraph.studies.common import (CLOSED_LOOP_FIELDS, STREAMED_SEEDS, Study, closed_loop_records, fit_line, markdown_table,
                                       mean_std, seed_keys, window_bytes)

PRECISION_CONTROL_HORIZON = 2
# per system: the grid of M (full, quick), the prediction horizon of its windows, dt and the
# collocation intervals per step of its continuous-time reference
PRECISION_SYSTEMS = {
    "double-integrator": dict(bits=range(2, 16), quick_bits=range(2, 5), prediction_horizon=None, dt=0.1,
                              intervals=8),
    "cart-pole": dict(bits=range(2, 9), quick_bits=range(2, 4), prediction_horizon=15, dt=0.05, intervals=4),
}


def _precision_grid(system: str, quick: bool) -> list[dict]:
    spec = PRECISION_SYSTEMS[system]
    bits, seeds = (spec["quick_bits"], range(2)) if quick else (spec["bits"], range(10))
    cells = []
    for M in bits:
        base = {"system": system, "M": M}
        cells.append({**base, "search": "exhaustive", "seed": 0})
        cells.append({**base, "search": "window", "seed": 0})
        streamed = M * PRECISION_CONTROL_HORIZON > 24 and not quick  # streamed windows: fewer seeds
        cells += [{**base, "search": "gas", "seed": s} for s in (STREAMED_SEEDS if streamed else seeds)]
    return cells


def _precision_problem(system: str, bits: int):
    if system == "double-integrator":
        return double_integrator_problem(bits=bits)
    if system == "cart-pole":
        from quantgraph.model.examples import cart_pole_problem

        return cart_pole_problem(bits=bits)
    raise ValueError(f"the precision study knows systems {tuple(PRECISION_SYSTEMS)}, got {system!r}")


@functools.lru_cache(maxsize=None)
def precision_references(system: str = "double-integrator") -> dict:
    """CasADi references of the precision study's problem: the continuous-control
    receding-horizon loop, the open-loop optimum, the continuous-time optimum (each
    the better of IPOPT from zero input and from the receding loop's controls, ``None``
    with the reasons in ``failures`` if both fail), and the continuous optimum of
    every window at the receding loop's states (from zero input)."""
    from quantgraph.references import continuous as reference

    spec = PRECISION_SYSTEMS[system]
    problem = _precision_problem(system, 6)
    n_c, H = PRECISION_CONTROL_HORIZON, spec["prediction_horizon"]
    receding = reference.receding_horizon_optimum(problem, n_c, H)
    windows = [reference.window_optimum(problem, receding.xs[t], t, Window(n_c, H))[1]
               for t in Window(n_c, H).starts(problem.horizon)]
    out, failures = {"receding": receding, "window_optima": windows}, {}
    # each from zero input and from the receding loop's controls (a feasible point): the best success
    for name, solve_ref in (("open_loop", lambda start: reference.open_loop_optimum(problem, initial=start)),
                            ("continuous_time", lambda start: reference.continuous_time_optimum(
                                problem, dt=spec["dt"], intervals_per_step=spec["intervals"], initial=start))):
        solved, errors = [], []
        for start in (None, receding.us):
            try:
                solved.append(solve_ref(start))
            except RuntimeError as err:
                errors.append(str(err))
        out[name] = min(solved, key=lambda ref: ref.cost) if solved else None
        if not solved:
            failures[name] = "; ".join(errors)
    out["failures"] = failures
    return out


def _window_references(system: str, plans) -> tuple[np.ndarray, int]:
    """Each window's continuous optimum: the better of IPOPT from zero input and IPOPT
    started from the finest grid's best plan (``plans``), so that on nonconvex windows
    a local optimum above the grid's best string is not taken for the optimum.
    Returns the optima and how many warm starts IPOPT failed (those windows keep the
    zero-input optimum)."""
    from quantgraph.references import continuous as reference

    refs = precision_references(system)
    problem = _precision_problem(system, 6)
    n_c, H = PRECISION_CONTROL_HORIZON, PRECISION_SYSTEMS[system]["prediction_horizon"]
    out, failed = [], 0
    for t, (zero, plan) in enumerate(zip(refs["window_optima"], plans)):
        try:
            warm = reference.window_optimum(problem, refs["receding"].xs[t], t, n_c, H, initial=np.asarray(plan))[1]
        except RuntimeError:
            warm, failed = math.inf, failed + 1
        out.append(min(zero, warm))
    return np.asarray(out), failed


@functools.partial(jax.jit, static_argnums=(3, 4))
def _window_argmin(problem, x, t, window, steps):
    """The window's best string and its cost: streamed (``window.stream``) where it does not fit."""
    if streams_window(problem, QuantGraphConfig(), window.bits(problem.grid)):
        return stream_min(stream_tables(window_qubo_traced(problem, x, t, window)))
    costs = global_window_costs(problem, x, t, window, steps)
    best = jnp.argmin(costs)
    return best, costs[best]


def _precision_evaluate(config: dict, seeds: list) -> list[dict]:
    M, search, system = config["M"], config["search"], config["system"]
    problem = _precision_problem(system, M)
    n_c, H = PRECISION_CONTROL_HORIZON, PRECISION_SYSTEMS[system]["prediction_horizon"]
    if search == "window":
        xs = precision_references(system)["receding"].xs
        window = Window(n_c, H)
        mins, plans = [], []
        for t in window.starts(problem.horizon):
            best, least = _window_argmin(problem, jnp.asarray(xs[t]), t, window, window.longest(problem.horizon))
            best = int(best)
            mins.append(float(least))
            plans.append(np.asarray(problem.grid.controls_from_index(best, n_c)).tolist())
        return [{"window_min": mins, "window_plan": plans}]
    config_ = QuantGraphConfig(global_bits=M, control_horizon=n_c, policy="shifted", prediction_horizon=H)
    sol = jax.device_get(solve_batch(problem, seed_keys(seeds), config_, search, check=search == "gas"))
    return closed_loop_records(sol, seeds, check=search == "gas")


def _precision_fields(cell: dict) -> dict:
    if cell["search"] == "window":
        return {"window_min": "numbers", "window_plan": "numbers"}
    return CLOSED_LOOP_FIELDS


def _precision_memory(config: dict, batch: int) -> int:
    return window_bytes(config["M"] * PRECISION_CONTROL_HORIZON, batch)


def _budget_view(rows: list[dict]) -> dict:
    """``ε_c(Q)``, ``ε_q(Q)`` on ``Q = 2^1, 2^2, …`` up to GroverMin's queries at the largest ``M``
    of the grid (beyond it the grid, not the method, caps both), and the fitted exponent."""
    rows = [r for r in rows if r["window_error"] is not None and r["gas_queries_per_window_mean"] > 0]
    top = max(r["gas_queries_per_window_mean"] for r in rows)
    budgets = [2.0**j for j in range(1, 63) if 2.0**j <= top]
    classical, quantum = [], []
    for Q in budgets:
        ec = [r["window_error"] for r in rows if r["evaluations_per_window"] <= Q]
        eq = [r["window_error"] for r in rows if r["gas_queries_per_window_mean"] <= Q]
        classical.append(min(ec) if ec else None)
        quantum.append(min(eq) if eq else None)
    both = [(c, q) for c, q in zip(classical, quantum) if c and q and c > 0 and q > 0]
    fit = fit_line(np.log([c for c, _ in both]), np.log([q for _, q in both])) if both else fit_line([], [])
    better = [Q for Q, c, q in zip(budgets, classical, quantum) if q is not None and (c is None or q < c)]
    from_budget = None  # the smallest Q from which GroverMin is strictly better at every larger budget
    for j, Q in enumerate(budgets):
        if all(q is not None and (c is None or q < c) for c, q in zip(classical[j:], quantum[j:])):
            from_budget = Q
            break
    return {"budgets": budgets, "classical_error": classical, "gas_error": quantum,
            "exponent_fit": fit, "gas_better_budgets": better, "gas_better_from_budget": from_budget}


def _precision_summarize(rows: list) -> dict:
    system = rows[0][0]["system"]
    refs = precision_references(system)
    J = {k: float(refs[k].cost) if refs[k] is not None else None
         for k in ("receding", "open_loop", "continuous_time")}
    finest = max(c["M"] for c, _ in rows if c["search"] == "window")
    plans = next(r.get("window_plan") for c, r in rows if c["search"] == "window" and c["M"] == finest)
    if plans is None:
        raise ValueError(f"the precision study's window cell for M={finest} has no 'window_plan' (written by an "
                         f"older quantgraph); delete the lines with \"search\": \"window\" from the results "
                         f"file and run the study again")
    window_opt, warm_failures = _window_references(system, plans)
    table = []
    for M in sorted({c["M"] for c, _ in rows}):
        exh = [r for c, r in rows if c["M"] == M and c["search"] == "exhaustive"]
        gas = [r for c, r in rows if c["M"] == M and c["search"] == "gas"]
        win = [r for c, r in rows if c["M"] == M and c["search"] == "window"]
        J_exh = exh[0]["cost"] if exh else None
        J_gas, J_gas_std = mean_std([r["cost"] for r in gas])
        q_mean, q_std = mean_std([r["queries_per_window"] for r in gas])
        w_err = float(np.mean(np.asarray(win[0]["window_min"]) - window_opt)) if win else None
        table.append({
            "M": M, "bits": M * PRECISION_CONTROL_HORIZON, "evaluations_per_window": 4.0**M,
            "exhaustive_cost": J_exh, "gas_cost_mean": J_gas, "gas_cost_std": J_gas_std, "gas_seeds": len(gas),
            "gas_queries_per_window_mean": q_mean, "gas_queries_per_window_std": q_std,
            "gas_window_optimal": mean_std([r["window_optimal"] for r in gas])[0],
            "error_vs_receding": _difference(J_exh, J["receding"]),
            "error_vs_open_loop": _difference(J_exh, J["open_loop"]),
            "error_vs_continuous_time": _difference(J_exh, J["continuous_time"]),
            "gas_error_vs_receding": J_gas - J["receding"],
            "window_error": w_err,
        })
    good = [r for r in table if r["window_error"] and r["window_error"] > 0]
    alpha = fit_line([r["M"] for r in good], np.log2([r["window_error"] for r in good]))
    beta = fit_line([r["M"] for r in table if r["gas_queries_per_window_mean"] > 0],
                     np.log2([r["gas_queries_per_window_mean"] for r in table if r["gas_queries_per_window_mean"] > 0]))
    budget = _budget_view(table)
    slope = budget["exponent_fit"]["slope"]
    in_memory = [r for r in table if r["bits"] <= 24]  # the grid before windows streamed
    budget_24 = _budget_view(in_memory) if len(in_memory) < len(table) else None
    if budget_24 is not None:
        closer = abs(slope - 2) < abs(budget_24["exponent_fit"]["slope"] - 2)
        streamed_note = (f" (fitted to M ≤ {in_memory[-1]['M']} alone, the windows held in memory: "
                         f"{budget_24['exponent_fit']['slope']:.2f}; the streamed windows to M = {table[-1]['M']} move "
                         f"the slope {'closer to' if closer else 'farther from'} 2)")
    else:
        streamed_note = ""
    conclusion = (f"Precision vs bits ({system.replace('-', ' ')}, N_c=2, M={table[0]['M']}…{table[-1]['M']}): the window "
                  f"error falls as 2^({alpha['slope']:.2f}·M) and GroverMin's queries per window grow as "
                  f"2^({beta['slope']:.2f}·M); at equal query budgets log ε_q ≈ {slope:.2f}·log ε_c "
                  f"(paper: 2){streamed_note}, and GroverMin reaches a strictly smaller error "
                  + (f"at every budget from Q = {budget['gas_better_from_budget']:.0f} queries per window on. "
                     if budget["gas_better_from_budget"] else "at no budget from which it stays ahead on this grid. ")
                  + f"The closed-loop cost is not monotone in M (receding-horizon loops "
                  f"do not bound each other): J − J_RH ranges "
                  f"{min(r['error_vs_receding'] for r in table if r['error_vs_receding'] is not None):+.3g} … "
                  f"{max(r['error_vs_receding'] for r in table if r['error_vs_receding'] is not None):+.3g}.")
    return {"system": system, "references": J, "reference_failures": refs["failures"],
            "window_warm_start_failures": warm_failures, "rows": table,
            "window_error_fit": alpha, "gas_query_fit": beta, "budget_view": budget,
            "budget_view_in_memory": budget_24, "conclusion": conclusion}


def _difference(a, b):
    return None if a is None or b is None else a - b


def _precision_table(summary: dict) -> str:
    refs = summary["references"]
    head = ("References (CasADi): " + ", ".join(
        f"{label} {refs[key]:.6g}" if refs[key] is not None else f"{label}: IPOPT failed "
        f"({summary['reference_failures'][key]})" for key, label in (
            ("receding", "receding-horizon continuous control"), ("open_loop", "open loop"),
            ("continuous_time", "continuous time"))) + ".\n\n")
    return head + markdown_table(
        ["M", "bits", "J exhaustive", "J GroverMin (mean ± σ)", "queries/window (mean ± σ)", "4^M",
         "window optimum found", "J − J_RH", "J − J_open", "J − J_ct", "ε_w (window)"],
        [[r["M"], r["bits"], r["exhaustive_cost"], f"{r['gas_cost_mean']:.6g} ± {r['gas_cost_std']:.2g}",
          f"{r['gas_queries_per_window_mean']:.0f} ± {r['gas_queries_per_window_std']:.0f}",
          int(r["evaluations_per_window"]), r["gas_window_optimal"], r["error_vs_receding"],
          r["error_vs_open_loop"], r["error_vs_continuous_time"], r["window_error"]] for r in summary["rows"]])


def _precision_figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_precision

    return plot_precision(summary, path)


PRECISION = Study("precision", functools.partial(_precision_grid, "double-integrator"), _precision_evaluate,
                  _precision_summarize, _precision_memory, _precision_table, _precision_figure, _precision_fields)
PRECISION_CART_POLE = Study("precision-cart-pole", functools.partial(_precision_grid, "cart-pole"),
                            _precision_evaluate, _precision_summarize, _precision_memory, _precision_table,
                            _precision_figure, _precision_fields)
