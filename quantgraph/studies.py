"""The paper's analytical claims as measurements: resumable sweeps and their summaries.

Each study is a grid of cells (a configuration × a seed) run by
``sweeps.run_sweep`` (closed loops batched with ``solve_batch``) and a summary
of plain numbers; ``run_study`` writes ``<name>.jsonl`` (the cells),
``<name>.json`` (the summary), ``<name>.md`` (its table and one-line
conclusion) and ``<name>.png``.  ``quick=True`` runs a small grid into
``<name>-quick.*``.

* ``precision``: the double integrator (paper config, ``N_c = 2``), ``M = 2 …
  12``: closed-loop cost with exhaustive window search and with GroverMin
  (measured queries), errors against the CasADi references (continuous-control
  receding horizon, open loop, continuous time), the window-level
  discretisation error ``ε_w(M) = mean_t [min_b L_t(b) − min_u L_t(u)]`` at the
  continuous loop's states, and the budget view: for ``Q`` queries per window,
  ``ε_c(Q) = min{ε_w(M) : 4^M ≤ Q}`` (exhaustive) against
  ``ε_q(Q) = min{ε_w(M) : q̄(M) ≤ Q}`` (GroverMin, measured ``q̄``); the fitted
  slope of ``log ε_q`` on ``log ε_c`` tests ``ε_q ≈ ε_c²`` (slope 2).
* ``queries``: oracle queries of the receding-horizon stage against ``T``
  (linear fit, ``R²``), of one monolithic GroverMin over ``M·T`` bits
  (exponential fit), beside exhaustive evaluations (closed form) and dynamic
  programming's measured evaluations (``dp.py``).
* ``warm-start``: threshold policies ``paper``/``shifted``/``cold`` with and
  without the local stage (queries, rounds, success); the static graph with and
  without its local stage (pruned share).
* ``noise``: GroverMin on Aer's noisy distributions (``engine="tabulated"``)
  beside the JAX global-depolarizing model, on a 4-bit double-integrator window.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ._io import json_text, write_text_atomic
from .examples import double_integrator_problem
from .gas import GasConfig, grover_min_traced
from .grover import WHOLE_SORT_BITS
from .solver import QuantGraphConfig, global_window_costs, solve_batch
from .sweeps import run_sweep


@dataclasses.dataclass(frozen=True)
class Study:
    """A sweep and its summary: ``grid(quick) -> cells``, ``evaluate(config, seeds) -> results``,
    ``summarize(rows) -> dict`` (``rows`` ``[(cell, result)]``), ``memory(config, n) -> bytes``,
    ``table(summary) -> markdown``, ``figure(summary, path)``, ``fields(cell) -> {name: kind}``
    (what every result holds, ``sweeps.check_result``: a results file is checked line by line)."""

    name: str
    grid: Callable[[bool], list[dict]]
    evaluate: Callable[[dict, list], list[dict]]
    summarize: Callable[[list], dict]
    memory: Callable[[dict, int], int]
    table: Callable[[dict], str]
    figure: Callable[[dict, Path], Path]
    fields: Callable[[dict], dict]
    batch: int = 10


def run_study(name: str, out_dir, quick: bool = False, progress: bool | None = None) -> dict:
    """Run (or resume) study ``name`` into ``out_dir``; returns its summary."""
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; the studies are {', '.join(STUDIES)}")
    study = STUDIES[name]
    stem = f"{name}-quick" if quick else name
    out_dir = Path(out_dir)
    rows = run_sweep(stem, study.grid(quick), study.evaluate, out_dir, study.batch, study.memory, progress,
                     study.fields)
    summary = {"study": name, "quick": quick, "cells": len(rows), **study.summarize(rows)}
    write_text_atomic(out_dir / f"{stem}.json", json_text(summary, indent=2))
    write_text_atomic(out_dir / f"{stem}.md", f"{summary['conclusion']}\n\n{study.table(summary)}\n")
    summary["figure"] = str(study.figure(summary, out_dir / f"{stem}.png"))
    return summary


# ------------------------------------------------------------------ shared pieces
def _keys(seeds) -> jax.Array:
    return jnp.stack([jax.random.key(int(s)) for s in seeds])


def _window_bytes(n_bits: int, batch: int) -> int:
    """Peak bytes of a batch of searches over ``2**n_bits`` costs: the costs, the
    sorted table and the pivot compaction (~6 arrays of float64); batches over
    ``WHOLE_SORT_BITS`` run one seed at a time (``solve_batch``)."""
    return 6 * 8 * 2**n_bits * (batch if n_bits <= WHOLE_SORT_BITS else 1)


def _mean_std(values) -> tuple[float, float]:
    values = np.asarray([v for v in values if v is not None], dtype=float)
    return (float(values.mean()), float(values.std())) if values.size else (math.nan, math.nan)


CLOSED_LOOP_FIELDS = {"cost": "number", "queries": "int", "rounds": "int", "queries_per_window": "number",
                      "window_optimal": "number", "fallback": "number", "final_state": "numbers",
                      "local_queries": "int"}


def _closed_loop_records(sol, seeds, check: bool) -> list[dict]:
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


def _fit_line(x, y) -> dict:
    """Least squares ``y = a + b·x`` with ``R²``."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 2:
        return {"slope": math.nan, "intercept": math.nan, "r2": math.nan, "points": int(x.size)}
    b, a = np.polyfit(x, y, 1)
    resid = y - (a + b * x)
    total = np.sum((y - y.mean()) ** 2)
    return {"slope": float(b), "intercept": float(a),
            "r2": float(1 - np.sum(resid**2) / total) if total > 0 else 1.0, "points": int(x.size)}


def _markdown(header: list[str], rows: list[list]) -> str:
    def fmt(v):
        if v is None or (isinstance(v, float) and not math.isfinite(v)):
            return "–"
        if isinstance(v, float):
            return f"{v:.4g}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


# ------------------------------------------------------------------ precision vs bits
PRECISION_CONTROL_HORIZON = 2
# per system: the grid of M (full, quick), the prediction horizon of its windows, dt and the
# collocation intervals per step of its continuous-time reference
PRECISION_SYSTEMS = {
    "double-integrator": dict(bits=range(2, 13), quick_bits=range(2, 5), prediction_horizon=None, dt=0.1,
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
        cells += [{**base, "search": "gas", "seed": s} for s in seeds]
    return cells


def _precision_problem(system: str, bits: int):
    if system == "double-integrator":
        return double_integrator_problem(bits=bits)
    if system == "cart-pole":
        from .examples import cart_pole_problem

        return cart_pole_problem(bits=bits)
    raise ValueError(f"the precision study knows systems {tuple(PRECISION_SYSTEMS)}, got {system!r}")


@functools.lru_cache(maxsize=None)
def precision_references(system: str = "double-integrator") -> dict:
    """CasADi references of the precision study's problem: the continuous-control
    receding-horizon loop, the open-loop optimum, the continuous-time optimum (each
    the better of IPOPT from zero input and from the receding loop's controls, ``None``
    with the reasons in ``failures`` if both fail), and the continuous optimum of
    every window at the receding loop's states (from zero input)."""
    from . import reference

    spec = PRECISION_SYSTEMS[system]
    problem = _precision_problem(system, 6)
    n_c, H = PRECISION_CONTROL_HORIZON, spec["prediction_horizon"]
    receding = reference.receding_horizon_optimum(problem, n_c, H)
    windows = [reference.window_optimum(problem, receding.xs[t], t, n_c, H)[1]
               for t in range(problem.horizon - n_c + 1)]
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
    from . import reference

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


_window_costs_jit = jax.jit(global_window_costs, static_argnums=(3, 4, 5))


def _precision_evaluate(config: dict, seeds: list) -> list[dict]:
    M, search, system = config["M"], config["search"], config["system"]
    problem = _precision_problem(system, M)
    n_c, H = PRECISION_CONTROL_HORIZON, PRECISION_SYSTEMS[system]["prediction_horizon"]
    if search == "window":
        xs = precision_references(system)["receding"].xs
        steps = None if H is None else min(H, problem.horizon)
        mins, plans = [], []
        for t in range(problem.horizon - n_c + 1):
            costs = _window_costs_jit(problem, jnp.asarray(xs[t]), t, n_c, steps, H)
            best = int(jnp.argmin(costs))
            mins.append(float(costs[best]))
            plans.append(np.asarray(problem.grid.controls_from_index(best, n_c)).tolist())
        return [{"window_min": mins, "window_plan": plans}]
    config_ = QuantGraphConfig(global_bits=M, control_horizon=n_c, policy="shifted", prediction_horizon=H)
    sol = jax.device_get(solve_batch(problem, _keys(seeds), config_, search, check=search == "gas"))
    return _closed_loop_records(sol, seeds, check=search == "gas")


def _precision_fields(cell: dict) -> dict:
    if cell["search"] == "window":
        return {"window_min": "numbers", "window_plan": "numbers"}
    return CLOSED_LOOP_FIELDS


def _precision_memory(config: dict, batch: int) -> int:
    return _window_bytes(config["M"] * PRECISION_CONTROL_HORIZON, batch)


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
    fit = _fit_line(np.log([c for c, _ in both]), np.log([q for _, q in both])) if both else _fit_line([], [])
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
        J_gas, J_gas_std = _mean_std([r["cost"] for r in gas])
        q_mean, q_std = _mean_std([r["queries_per_window"] for r in gas])
        w_err = float(np.mean(np.asarray(win[0]["window_min"]) - window_opt)) if win else None
        table.append({
            "M": M, "bits": M * PRECISION_CONTROL_HORIZON, "evaluations_per_window": 4.0**M,
            "exhaustive_cost": J_exh, "gas_cost_mean": J_gas, "gas_cost_std": J_gas_std, "gas_seeds": len(gas),
            "gas_queries_per_window_mean": q_mean, "gas_queries_per_window_std": q_std,
            "gas_window_optimal": _mean_std([r["window_optimal"] for r in gas])[0],
            "error_vs_receding": _difference(J_exh, J["receding"]),
            "error_vs_open_loop": _difference(J_exh, J["open_loop"]),
            "error_vs_continuous_time": _difference(J_exh, J["continuous_time"]),
            "gas_error_vs_receding": J_gas - J["receding"],
            "window_error": w_err,
        })
    good = [r for r in table if r["window_error"] and r["window_error"] > 0]
    alpha = _fit_line([r["M"] for r in good], np.log2([r["window_error"] for r in good]))
    beta = _fit_line([r["M"] for r in table if r["gas_queries_per_window_mean"] > 0],
                     np.log2([r["gas_queries_per_window_mean"] for r in table if r["gas_queries_per_window_mean"] > 0]))
    budget = _budget_view(table)
    slope = budget["exponent_fit"]["slope"]
    conclusion = (f"Precision vs bits ({system.replace('-', ' ')}, N_c=2, M={table[0]['M']}…{table[-1]['M']}): the window "
                  f"error falls as 2^({alpha['slope']:.2f}·M) and GroverMin's queries per window grow as "
                  f"2^({beta['slope']:.2f}·M); at equal query budgets log ε_q ≈ {slope:.2f}·log ε_c "
                  f"(paper: 2), and GroverMin reaches a strictly smaller error "
                  + (f"at every budget from Q = {budget['gas_better_from_budget']:.0f} queries per window on. "
                     if budget["gas_better_from_budget"] else "at no budget from which it stays ahead on this grid. ")
                  + f"The closed-loop cost is not monotone in M (receding-horizon loops "
                  f"do not bound each other): J − J_RH ranges "
                  f"{min(r['error_vs_receding'] for r in table if r['error_vs_receding'] is not None):+.3g} … "
                  f"{max(r['error_vs_receding'] for r in table if r['error_vs_receding'] is not None):+.3g}.")
    return {"system": system, "references": J, "reference_failures": refs["failures"],
            "window_warm_start_failures": warm_failures, "rows": table,
            "window_error_fit": alpha, "gas_query_fit": beta, "budget_view": budget, "conclusion": conclusion}


def _difference(a, b):
    return None if a is None or b is None else a - b


def _precision_table(summary: dict) -> str:
    refs = summary["references"]
    head = ("References (CasADi): " + ", ".join(
        f"{label} {refs[key]:.6g}" if refs[key] is not None else f"{label}: IPOPT failed "
        f"({summary['reference_failures'][key]})" for key, label in (
            ("receding", "receding-horizon continuous control"), ("open_loop", "open loop"),
            ("continuous_time", "continuous time"))) + ".\n\n")
    return head + _markdown(
        ["M", "bits", "J exhaustive", "J GroverMin (mean ± σ)", "queries/window (mean ± σ)", "4^M",
         "window optimum found", "J − J_RH", "J − J_open", "J − J_ct", "ε_w (window)"],
        [[r["M"], r["bits"], r["exhaustive_cost"], f"{r['gas_cost_mean']:.6g} ± {r['gas_cost_std']:.2g}",
          f"{r['gas_queries_per_window_mean']:.0f} ± {r['gas_queries_per_window_std']:.0f}",
          int(r["evaluations_per_window"]), r["gas_window_optimal"], r["error_vs_receding"],
          r["error_vs_open_loop"], r["error_vs_continuous_time"], r["window_error"]] for r in summary["rows"]])


def _precision_figure(summary: dict, path: Path) -> Path:
    from .plotting import plot_precision

    return plot_precision(summary, path)


# ------------------------------------------------------------------ query scaling
QUERY_BITS = 6


def _queries_grid(quick: bool) -> list[dict]:
    seeds = range(2) if quick else range(10)
    horizons = (10, 20, 30) if quick else (10, 20, 50, 100, 150, 200)
    mono = {2: range(1, 7), 6: range(1, 3)} if quick else {2: range(1, 13), 6: range(1, 5)}
    dp = {2: (1, 2, 4, 6), 6: (1, 2)} if quick else {2: (1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 30, 40),
                                                      6: (1, 2, 3, 4, 5, 6)}
    cells = [{"series": "receding", "M": QUERY_BITS, "T": T, "seed": s} for T in horizons for s in seeds]
    cells += [{"series": "monolithic", "M": M, "T": T, "seed": s} for M, Ts in mono.items() for T in Ts
              for s in seeds]
    cells += [{"series": "dp", "M": M, "T": T, "seed": 0} for M, Ts in dp.items() for T in Ts]
    return cells


def _queries_evaluate(config: dict, seeds: list) -> list[dict]:
    M, T, series = config["M"], config["T"], config["series"]
    problem = double_integrator_problem(bits=M, horizon=T)
    if series == "dp":
        from .dp import TooManyStates, dynamic_programming

        try:
            res = dynamic_programming(problem)
        except TooManyStates as err:
            return [{"evaluations": None, "cost": None, "skipped": str(err)}]
        return [{"evaluations": res.evaluations, "cost": res.cost, "states": list(res.states)}]
    n_c = 2 if series == "receding" else T
    policy = "shifted" if series == "receding" else "cold"
    config_ = QuantGraphConfig(global_bits=M, control_horizon=n_c, policy=policy)
    sol = jax.device_get(solve_batch(problem, _keys(seeds), config_, "gas", check=True))
    return _closed_loop_records(sol, seeds, check=True)


def _queries_fields(cell: dict) -> dict:
    if cell["series"] == "dp":
        return {"evaluations": "number", "cost": "number", "states?": "numbers", "skipped?": "text"}
    return CLOSED_LOOP_FIELDS


def _queries_memory(config: dict, batch: int) -> int:
    if config["series"] == "dp":
        return 2**24 * 2 * 8 * 6  # max_expansions pairs of 2 states, a few copies
    n_c = 2 if config["series"] == "receding" else config["T"]
    return _window_bytes(config["M"] * n_c, batch)


def _queries_summarize(rows: list) -> dict:
    def series(name):
        return [(c, r) for c, r in rows if c["series"] == name]

    receding = []
    for T in sorted({c["T"] for c, _ in series("receding")}):
        rs = [r for c, r in series("receding") if c["T"] == T]
        q, q_std = _mean_std([r["queries"] for r in rs])
        receding.append({"T": T, "queries_mean": q, "queries_std": q_std,
                         "window_optimal": _mean_std([r["window_optimal"] for r in rs])[0],
                         "exhaustive_evaluations": (T - 1) * 4.0**QUERY_BITS})
    linear = _fit_line([r["T"] for r in receding], [r["queries_mean"] for r in receding])
    mono = []
    for M, T in sorted({(c["M"], c["T"]) for c, _ in series("monolithic")}):
        rs = [r for c, r in series("monolithic") if (c["M"], c["T"]) == (M, T)]
        q, q_std = _mean_std([r["queries"] for r in rs])
        mono.append({"M": M, "T": T, "bits": M * T, "queries_mean": q, "queries_std": q_std,
                     "success": _mean_std([r["window_optimal"] for r in rs])[0],
                     "exhaustive_evaluations": 2.0 ** (M * T)})
    big = [r for r in mono if r["bits"] >= 6]
    exponential = _fit_line([r["bits"] for r in big], np.log2([r["queries_mean"] for r in big]))
    dp = [{"M": c["M"], "T": c["T"], "evaluations": r["evaluations"], "cost": r["cost"],
           "skipped": r.get("skipped")} for c, r in series("dp")]
    dp_fits = {}
    for M in sorted({r["M"] for r in dp}):
        pts = [r for r in dp if r["M"] == M and r["evaluations"] and r["T"] >= 2]
        dp_fits[str(M)] = _fit_line(np.log([r["T"] for r in pts]), np.log([r["evaluations"] for r in pts]))
    # where DP (exact monolithic optimum) needs fewer evaluations than monolithic GroverMin's queries
    dp_wins = [{"M": m["M"], "T": m["T"], "dp_evaluations": d["evaluations"], "gas_queries": m["queries_mean"]}
               for m in mono for d in dp if (d["M"], d["T"]) == (m["M"], m["T"]) and d["evaluations"]
               and d["evaluations"] < m["queries_mean"]]
    # the T from which on DP's measured evaluations stay below monolithic GroverMin's queries
    # (measured where the window fits in memory, else from the exponential fit: extrapolated)
    crossover = {}
    for M in sorted({r["M"] for r in dp}):
        measured = {m["T"]: m["queries_mean"] for m in mono if m["M"] == M}
        pts = sorted((d for d in dp if d["M"] == M and d["evaluations"]), key=lambda d: d["T"])
        gas = [measured.get(d["T"], 2.0 ** (exponential["intercept"] + exponential["slope"] * M * d["T"]))
               for d in pts]
        start = next((j for j in range(len(pts)) if all(d["evaluations"] < g for d, g in zip(pts[j:], gas[j:]))),
                     None)
        crossover[str(M)] = None if start is None else {
            "T": pts[start]["T"], "dp_evaluations": pts[start]["evaluations"], "gas_queries": gas[start],
            "gas_measured": pts[start]["T"] in measured}
        if start is None and pts:
            crossover[str(M)] = {"T": None, "up_to_T": pts[-1]["T"]}
    where = "; ".join(
        f"M={M}: from T={c['T']} on ({c['dp_evaluations']} evaluations against {c['gas_queries']:.3g} "
        f"{'measured' if c['gas_measured'] else 'extrapolated'} queries there)" if c["T"] is not None
        else f"M={M}: nowhere up to T={c['up_to_T']}" for M, c in crossover.items() if c)
    conclusion = (f"Query scaling (double integrator): the receding-horizon stage (M={QUERY_BITS}, N_c=2) spends "
                  f"{linear['slope']:.0f}·T {linear['intercept']:+.0f} queries (R² = {linear['r2']:.4f}, "
                  f"T = {receding[0]['T']}…{receding[-1]['T']}); a monolithic GroverMin over n = M·T bits spends "
                  f"2^({exponential['slope']:.3f}·n {exponential['intercept']:+.2f}) (paper: 2^(n/2)). Dynamic "
                  f"programming over the merged lattice of states finds the exact monolithic optimum in "
                  f"∝ T^{dp_fits.get('2', {}).get('slope', math.nan):.2f} evaluations at M=2 (polynomial): it "
                  f"needs fewer evaluations than monolithic GroverMin needs queries at {where}. "
                  f"The receding-horizon stage stays far cheaper than either but is not the monolithic optimum; "
                  f"on a nonlinear system states do not merge and DP is the exhaustive tree.")
    return {"receding": receding, "receding_linear_fit": linear, "monolithic": mono,
            "monolithic_exponential_fit_log2": exponential, "dp": dp, "dp_loglog_fits": dp_fits,
            "dp_beats_monolithic_gas": dp_wins, "dp_crossover": crossover, "conclusion": conclusion}


def _queries_table(summary: dict) -> str:
    rec = _markdown(["T", "queries (mean ± σ)", "window optimum found", "exhaustive evaluations (T−1)·4^M"],
                    [[r["T"], f"{r['queries_mean']:.0f} ± {r['queries_std']:.0f}", r["window_optimal"],
                      r["exhaustive_evaluations"]] for r in summary["receding"]])
    dp = {(d["M"], d["T"]): d["evaluations"] for d in summary["dp"]}
    mono = _markdown(["M", "T", "bits", "queries (mean ± σ)", "success", "exhaustive 2^(MT)", "DP evaluations"],
                     [[r["M"], r["T"], r["bits"], f"{r['queries_mean']:.0f} ± {r['queries_std']:.0f}",
                       r["success"], r["exhaustive_evaluations"], dp.get((r["M"], r["T"]))]
                      for r in summary["monolithic"]])
    dps = _markdown(["M", "T", "DP evaluations", "DP optimum"],
                    [[d["M"], d["T"], d["evaluations"], d["cost"] if d["cost"] is not None else d["skipped"]]
                     for d in summary["dp"]])
    return (f"Receding-horizon stage (M={QUERY_BITS}, N_c=2):\n\n{rec}\n\nMonolithic GroverMin:\n\n{mono}\n\n"
            f"Dynamic programming:\n\n{dps}")


def _queries_figure(summary: dict, path: Path) -> Path:
    from .plotting import plot_query_scaling

    return plot_query_scaling(summary, path)


# ------------------------------------------------------------------ warm starts
WARM_POLICIES = ("paper", "shifted", "cold")


def _warm_grid(quick: bool) -> list[dict]:
    seeds = range(2) if quick else range(10)
    cells = [{"problem": "double-integrator", "policy": p, "local": loc, "seed": s}
             for p in WARM_POLICIES for loc in (True, False) for s in seeds]
    cells += [{"problem": "static-graph", "policy": "paper", "local": loc, "seed": s}
              for loc in (True, False) for s in seeds]
    return cells


def _warm_evaluate(config: dict, seeds: list) -> list[dict]:
    if config["problem"] == "static-graph":
        from .graphs import paper_static_graph, solve_graph

        graph = paper_static_graph()
        out = []
        for s in seeds:
            sol = solve_graph(graph, "a", "h", jax.random.key(int(s)), local=config["local"])
            out.append({"cost": sol.cost, "queries": sol.queries, "rounds": sol.rounds,
                        "local_queries": sol.local_queries, "optimal": bool(sol.optimal),
                        "pruned_fraction": sol.pruned_fraction})
        return out
    config_ = QuantGraphConfig(local_bits=10 if config["local"] else None, global_bits=6, control_horizon=2,
                               policy=config["policy"])
    sol = jax.device_get(solve_batch(double_integrator_problem(), _keys(seeds), config_, "gas", check=True))
    return _closed_loop_records(sol, seeds, check=True)


def _warm_fields(cell: dict) -> dict:
    if cell["problem"] == "static-graph":
        return {"cost": "number", "queries": "int", "rounds": "int", "local_queries": "int", "optimal": "bool",
                "pruned_fraction": "number"}
    return CLOSED_LOOP_FIELDS


def _warm_memory(config: dict, batch: int) -> int:
    return _window_bytes(12, batch) + (_window_bytes(10, batch) if config["local"] else 0)


def _warm_summarize(rows: list) -> dict:
    exhaustive = jax.device_get(solve_batch(double_integrator_problem(), _keys([0]),
                                            QuantGraphConfig(global_bits=6, control_horizon=2, policy="cold"),
                                            "exhaustive", check=True))
    J_rh = float(exhaustive.cost[0])
    table = []
    for policy in WARM_POLICIES:
        for local in (True, False):
            rs = [r for c, r in rows if c["problem"] == "double-integrator" and c["policy"] == policy
                  and c["local"] == local]
            if not rs:
                continue
            q, q_std = _mean_std([r["queries"] for r in rs])
            rd, rd_std = _mean_std([r["rounds"] for r in rs])
            table.append({"policy": policy, "local": local, "seeds": len(rs), "queries_mean": q, "queries_std": q_std,
                          "rounds_mean": rd, "rounds_std": rd_std,
                          "local_queries_mean": _mean_std([r["local_queries"] for r in rs])[0],
                          "window_optimal": _mean_std([r["window_optimal"] for r in rs])[0],
                          "fallback": _mean_std([r["fallback"] for r in rs])[0],
                          "cost_mean": _mean_std([r["cost"] for r in rs])[0],
                          "equals_exhaustive_loop": float(np.mean([math.isclose(r["cost"], J_rh, rel_tol=1e-9)
                                                                   for r in rs]))})
    graph = []
    for local in (True, False):
        rs = [r for c, r in rows if c["problem"] == "static-graph" and c["local"] == local]
        if rs:
            graph.append({"local": local, "seeds": len(rs), "queries_mean": _mean_std([r["queries"] for r in rs])[0],
                          "local_queries_mean": _mean_std([r["local_queries"] for r in rs])[0],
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
    di = _markdown(["policy", "local stage", "global queries (mean ± σ)", "rounds (mean ± σ)", "local queries",
                    "window optimum found", "fallback windows", "closed loop = exhaustive loop"],
                   [[r["policy"], "yes" if r["local"] else "no", f"{r['queries_mean']:.0f} ± {r['queries_std']:.0f}",
                     f"{r['rounds_mean']:.0f} ± {r['rounds_std']:.0f}", r["local_queries_mean"], r["window_optimal"],
                     r["fallback"], r["equals_exhaustive_loop"]] for r in summary["rows"]])
    graph = _markdown(["local stage", "global queries", "local queries", "optimal", "pruned share"],
                      [["yes" if r["local"] else "no", r["queries_mean"], r["local_queries_mean"], r["optimal"],
                        r["pruned_fraction"]] for r in summary["static_graph"]])
    return f"{di}\n\nStatic graph (Table I):\n\n{graph}"


def _warm_figure(summary: dict, path: Path) -> Path:
    from .plotting import plot_warm_start

    return plot_warm_start(summary, path)


# ------------------------------------------------------------------ noise
NOISE_RATES = (0.0, 1e-3, 3e-3, 1e-2, 3e-2, 1e-1)


def _noise_grid(quick: bool) -> list[dict]:
    rates, seeds = ((0.0, 1e-1), range(50)) if quick else (NOISE_RATES, range(1000))
    return [{"p2": p2, "seed": s} for p2 in rates for s in seeds]


@functools.lru_cache(maxsize=1)
def _noise_window() -> np.ndarray:
    from .windows import window_costs

    problem = double_integrator_problem(bits=2)
    return np.asarray(window_costs(problem, problem.x0, 0, 2))


@functools.lru_cache(maxsize=1)
def noise_gate_counts() -> tuple[int, int]:
    """One- and two-qubit gates of one Grover iteration (lookup oracle + diffusion) on the noise window."""
    from qiskit import QuantumCircuit, transpile

    from . import circuits

    costs = _noise_window()
    n = int(np.log2(costs.size))
    it = QuantumCircuit(n)
    it.compose(circuits.lookup_oracle(costs, np.median(costs)), range(n), inplace=True)
    it.compose(circuits.diffusion(n), range(n), inplace=True)
    ops = transpile(it, basis_gates=["cx", "rz", "sx", "x"], optimization_level=1, seed_transpiler=0).count_ops()
    return int(sum(v for k, v in ops.items() if k != "cx")), int(ops.get("cx", 0))


@functools.lru_cache(maxsize=None)
def _noise_table(p2: float):
    from . import circuits

    costs = _noise_window()
    noise = circuits.depolarizing_noise(p2 / 10, p2) if p2 else None
    return circuits.tabulate(costs, costs, noise_model=noise)


def _noise_fidelity(p2: float) -> float:
    g1, g2 = noise_gate_counts()
    return max((1 - p2 / 10) ** g1 * (1 - p2) ** g2, 1e-12)


def _noise_evaluate(config: dict, seeds: list) -> list[dict]:
    p2 = float(config["p2"])
    costs = jnp.asarray(_noise_window())
    best = float(costs.min())
    table = _noise_table(p2)
    keys = _keys(seeds)
    aer = jax.vmap(lambda k: grover_min_traced(costs, k, jnp.inf, GasConfig(engine="tabulated"), table))(keys)
    model = jax.vmap(lambda k: grover_min_traced(costs, k, jnp.inf, GasConfig(fidelity=_noise_fidelity(p2))))(keys)
    return [{"aer_success": bool(aer.cost[i] == best), "aer_queries": int(aer.queries[i]),
             "jax_success": bool(model.cost[i] == best), "jax_queries": int(model.queries[i])}
            for i in range(len(seeds))]


def _noise_summarize(rows: list) -> dict:
    from .grover import outcome_probabilities

    costs = _noise_window()
    g1, g2 = noise_gate_counts()
    tau = np.unique(costs)[1]  # only the minimum marked
    marked = costs < tau
    table = []
    for p2 in sorted({c["p2"] for c, _ in rows}):
        rs = [r for c, r in rows if c["p2"] == p2]
        aer = _noise_table(p2)
        probs = np.asarray(aer.probs)[int(np.searchsorted(np.asarray(aer.thresholds), tau))]
        row = {"p2": p2, "p1": p2 / 10, "fidelity_per_iteration": _noise_fidelity(p2), "keys": len(rs)}
        for engine in ("aer", "jax"):
            row[f"{engine}_success"] = float(np.mean([r[f"{engine}_success"] for r in rs]))
            row[f"{engine}_queries"] = float(np.mean([r[f"{engine}_queries"] for r in rs]))
        for r in (1, 2):
            row[f"aer_marked_r{r}"] = float(probs[r][marked].sum())
            row[f"jax_marked_r{r}"] = float(np.asarray(outcome_probabilities(
                costs, tau, r, fidelity=_noise_fidelity(p2)))[marked].sum())
        table.append(row)
    worst = max(abs(r["aer_success"] - r["jax_success"]) for r in table)
    conclusion = (f"Noise (4-bit double-integrator window, {g1} one- and {g2} two-qubit gates per iteration): "
                  f"GroverMin's success on Aer's depolarized circuits and under the JAX global-depolarizing "
                  f"model differ by at most {worst:.3f} over p₂ = {table[0]['p2']:g}…{table[-1]['p2']:g}; success "
                  f"falls from {table[0]['aer_success']:.3f} to {table[-1]['aer_success']:.3f} (Aer).")
    return {"gates_1q": g1, "gates_2q": g2, "rows": table, "conclusion": conclusion}


def _noise_table_md(summary: dict) -> str:
    return _markdown(["p₂ (p₁ = p₂/10)", "f per iteration", "Aer success", "Aer queries", "JAX model success",
                      "JAX model queries", "P(min) r=1 Aer / model", "P(min) r=2 Aer / model"],
                     [[r["p2"], r["fidelity_per_iteration"], r["aer_success"], r["aer_queries"], r["jax_success"],
                       r["jax_queries"], f"{r['aer_marked_r1']:.3f} / {r['jax_marked_r1']:.3f}",
                       f"{r['aer_marked_r2']:.3f} / {r['jax_marked_r2']:.3f}"] for r in summary["rows"]])


def _noise_figure(summary: dict, path: Path) -> Path:
    from .plotting import plot_noise

    return plot_noise(summary, path)


NOISE_FIELDS = {"aer_success": "bool", "aer_queries": "int", "jax_success": "bool", "jax_queries": "int"}

STUDIES: dict[str, Study] = {
    "precision": Study("precision", functools.partial(_precision_grid, "double-integrator"), _precision_evaluate,
                       _precision_summarize, _precision_memory, _precision_table, _precision_figure,
                       _precision_fields),
    "precision-cart-pole": Study("precision-cart-pole", functools.partial(_precision_grid, "cart-pole"),
                                 _precision_evaluate, _precision_summarize, _precision_memory, _precision_table,
                                 _precision_figure, _precision_fields),
    "queries": Study("queries", _queries_grid, _queries_evaluate, _queries_summarize, _queries_memory,
                     _queries_table, _queries_figure, _queries_fields),
    "warm-start": Study("warm-start", _warm_grid, _warm_evaluate, _warm_summarize, _warm_memory,
                        _warm_table, _warm_figure, _warm_fields),
    "noise": Study("noise", _noise_grid, _noise_evaluate, _noise_summarize, lambda config, n: 2**4 * 8 * n,
                   _noise_table_md, _noise_figure, lambda cell: NOISE_FIELDS, batch=1000),
}

from . import fidelity as _fidelity  # noqa: E402  (it reuses the helpers above)

STUDIES["fidelity"] = Study("fidelity", _fidelity.grid, _fidelity.evaluate, _fidelity.summarize, _fidelity.memory,
                            _fidelity.table, _fidelity.figure, _fidelity.fields)
