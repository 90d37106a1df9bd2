"""Study ``queries``: oracle queries against the horizon ``T``.

The receding-horizon stage (linear fit, ``R²``) beside one monolithic
GroverMin over ``M·T`` bits (exponential fit), exhaustive evaluations (closed
form) and dynamic programming's measured evaluations (``references.dp``).
"""

from __future__ import annotations

import math
from pathlib import Path

import jax
import numpy as np

from quantgraph.model.examples import double_integrator_problem
from quantgraph.solver.batch import solve_batch
from quantgraph.solver.config import QuantGraphConfig
from quantgraph.studies.common import (CLOSED_LOOP_FIELDS, STREAMED_SEEDS, Study, closed_loop_records, fit_line, markdown_table,
                                       mean_std, seed_keys, window_bytes)

QUERY_BITS = 6


def _queries_grid(quick: bool) -> list[dict]:
    seeds = range(2) if quick else range(10)
    # quick: each (M, T) is a program of its own to compile; T = 12 is the warm-start study's,
    # and the monolithic searches of 6 and 12 bits are the fewest an exponent and DP's check need
    horizons = (6, 12, 18) if quick else (10, 20, 50, 100, 150, 200)
    mono = {2: (3, 6), 6: (2,)} if quick else {2: range(1, 17), 6: range(1, 6)}  # to 32 and 30 bits
    dp = {2: (2, 3, 6), 6: (2,)} if quick else {2: (1, 2, 3, 4, 6, 8, 10, 12, 16, 20, 30, 40),
                                                6: (1, 2, 3, 4, 5, 6)}
    cells = [{"series": "receding", "M": QUERY_BITS, "T": T, "seed": s} for T in horizons for s in seeds]
    cells += [{"series": "monolithic", "M": M, "T": T, "seed": s} for M, Ts in mono.items() for T in Ts
              for s in (seeds if M * T <= 24 else STREAMED_SEEDS)]  # past 24 bits the window streams
    cells += [{"series": "dp", "M": M, "T": T, "seed": 0} for M, Ts in dp.items() for T in Ts]
    return cells


def _queries_evaluate(config: dict, seeds: list) -> list[dict]:
    M, T, series = config["M"], config["T"], config["series"]
    problem = double_integrator_problem(bits=M, horizon=T)
    if series == "dp":
        from quantgraph.references.dp import TooManyStates, dynamic_programming

        try:
            res = dynamic_programming(problem)
        except TooManyStates as err:
            return [{"evaluations": None, "cost": None, "skipped": str(err)}]
        return [{"evaluations": res.evaluations, "cost": res.cost, "states": list(res.states)}]
    n_c = 2 if series == "receding" else T
    policy = "shifted" if series == "receding" else "cold"
    config_ = QuantGraphConfig(global_bits=M, control_horizon=n_c, policy=policy)
    sol = jax.device_get(solve_batch(problem, seed_keys(seeds), config_, "gas", check=True))
    return closed_loop_records(sol, seeds, check=True)


def _queries_fields(cell: dict) -> dict:
    if cell["series"] == "dp":
        return {"evaluations": "number", "cost": "number", "states?": "numbers", "skipped?": "text"}
    return CLOSED_LOOP_FIELDS


def _queries_memory(config: dict, batch: int) -> int:
    if config["series"] == "dp":
        return 2**24 * 2 * 8 * 6  # max_expansions pairs of 2 states, a few copies
    n_c = 2 if config["series"] == "receding" else config["T"]
    return window_bytes(config["M"] * n_c, batch)


def _queries_summarize(rows: list) -> dict:
    def series(name):
        return [(c, r) for c, r in rows if c["series"] == name]

    receding = []
    for T in sorted({c["T"] for c, _ in series("receding")}):
        rs = [r for c, r in series("receding") if c["T"] == T]
        q, q_std = mean_std([r["queries"] for r in rs])
        receding.append({"T": T, "queries_mean": q, "queries_std": q_std,
                         "window_optimal": mean_std([r["window_optimal"] for r in rs])[0],
                         "exhaustive_evaluations": (T - 1) * 4.0**QUERY_BITS})
    linear = fit_line([r["T"] for r in receding], [r["queries_mean"] for r in receding])
    mono = []
    for M, T in sorted({(c["M"], c["T"]) for c, _ in series("monolithic")}):
        rs = [r for c, r in series("monolithic") if (c["M"], c["T"]) == (M, T)]
        q, q_std = mean_std([r["queries"] for r in rs])
        mono.append({"M": M, "T": T, "bits": M * T, "queries_mean": q, "queries_std": q_std,
                     "success": mean_std([r["window_optimal"] for r in rs])[0],
                     "exhaustive_evaluations": 2.0 ** (M * T)})
    big = [r for r in mono if r["bits"] >= 6]
    exponential = fit_line([r["bits"] for r in big], np.log2([r["queries_mean"] for r in big]))
    in_memory = [r for r in big if r["bits"] <= 24]  # the range before windows streamed
    exponential_24 = fit_line([r["bits"] for r in in_memory], np.log2([r["queries_mean"] for r in in_memory]))
    dp = [{"M": c["M"], "T": c["T"], "evaluations": r["evaluations"], "cost": r["cost"],
           "skipped": r.get("skipped")} for c, r in series("dp")]
    dp_fits = {}
    for M in sorted({r["M"] for r in dp}):
        pts = [r for r in dp if r["M"] == M and r["evaluations"] and r["T"] >= 2]
        dp_fits[str(M)] = fit_line(np.log([r["T"] for r in pts]), np.log([r["evaluations"] for r in pts]))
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
                  f"2^({exponential['slope']:.3f}·n {exponential['intercept']:+.2f}) for n = {min(r['bits'] for r in big)}…"
                  f"{max(r['bits'] for r in big)} (paper: 2^(n/2)"
                  + (f"; {exponential_24['slope']:.3f}·n fitted to n ≤ 24 alone: the slope is "
                     f"{'closer to' if abs(exponential['slope'] - 0.5) < abs(exponential_24['slope'] - 0.5) else 'farther from'}"
                     f" 1/2 with the streamed points" if len(in_memory) < len(big) else "")
                  + "). Dynamic "
                  f"programming over the merged lattice of states finds the exact monolithic optimum in "
                  f"∝ T^{dp_fits.get('2', {}).get('slope', math.nan):.2f} evaluations at M=2 (polynomial): it "
                  f"needs fewer evaluations than monolithic GroverMin needs queries at {where}. "
                  f"The receding-horizon stage stays far cheaper than either but is not the monolithic optimum; "
                  f"on a nonlinear system states do not merge and DP is the exhaustive tree.")
    return {"receding": receding, "receding_linear_fit": linear, "monolithic": mono,
            "monolithic_exponential_fit_log2": exponential, "monolithic_exponential_fit_log2_to_24_bits": exponential_24,
            "dp": dp, "dp_loglog_fits": dp_fits,
            "dp_beats_monolithic_gas": dp_wins, "dp_crossover": crossover, "conclusion": conclusion}


def _queries_table(summary: dict) -> str:
    rec = markdown_table(["T", "queries (mean ± σ)", "window optimum found", "exhaustive evaluations (T−1)·4^M"],
                    [[r["T"], f"{r['queries_mean']:.0f} ± {r['queries_std']:.0f}", r["window_optimal"],
                      r["exhaustive_evaluations"]] for r in summary["receding"]])
    dp = {(d["M"], d["T"]): d["evaluations"] for d in summary["dp"]}
    mono = markdown_table(["M", "T", "bits", "queries (mean ± σ)", "success", "exhaustive 2^(MT)", "DP evaluations"],
                     [[r["M"], r["T"], r["bits"], f"{r['queries_mean']:.0f} ± {r['queries_std']:.0f}",
                       r["success"], r["exhaustive_evaluations"], dp.get((r["M"], r["T"]))]
                      for r in summary["monolithic"]])
    dps = markdown_table(["M", "T", "DP evaluations", "DP optimum"],
                    [[d["M"], d["T"], d["evaluations"], d["cost"] if d["cost"] is not None else d["skipped"]]
                     for d in summary["dp"]])
    return (f"Receding-horizon stage (M={QUERY_BITS}, N_c=2):\n\n{rec}\n\nMonolithic GroverMin:\n\n{mono}\n\n"
            f"Dynamic programming:\n\n{dps}")


def _queries_figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_query_scaling

    return plot_query_scaling(summary, path)


STUDY = Study("queries", _queries_grid, _queries_evaluate, _queries_summarize, _queries_memory,
              _queries_table, _queries_figure, _queries_fields)
