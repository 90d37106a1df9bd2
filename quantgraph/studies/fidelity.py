"""The fidelity study: the paper's experiments under every reading of its text and scripts.

docs/paper.md lists where the paper's text and the authors' scripts differ; the
figures were made by the scripts.  This sweep runs each paper experiment under
every combination of the readings, ten GroverMin seeds (one ``solve_batch``)
and one exhaustive-window run per combination:

* **double integrator** (Fig. 3): local lookahead ``terminal`` (text: ``P`` on
  ``x_{k+1}``) or ``next-stage`` (script: ``Q_{k+1}``, ``P`` at the last step)
  × window ``text`` (held tail to ``T``, ``φ`` at the end), ``script`` (the
  window's own stage costs, ``N_p = N_c``, no ``φ``) or ``script+P`` (the same
  with the script's 12th stage weight ``Q_{T−1} = P``).  The cost reported is
  the text's objective ``Σ ℓ_k + φ(x_T)`` on the closed loop, for every row.
  Fig. 3's local-stage curve ends at ``q_T ≈ 0.87``; its global stage reaches
  the target ``(1, 0)``.
* **cart pole** (Fig. 4): window ``text`` (held tail to ``T``, ``φ`` at the end)
  or ``script`` (held tail to ``T``, running costs only) × model ``paper`` /
  ``point-mass`` / ``rod`` × ``dt`` 0.05 (the script file) / 0.1 (the figure's
  time axis) × bits ``5/7`` (the script's intent) / ``7`` (the script as
  written), ``T = 60``.  Swung up: ``|wrap(θ_T)| < 0.05`` rad and
  ``|θ̇_T| < 0.5`` rad/s.

A setting reproduces a figure when every one of its ten GroverMin seeds and its
exhaustive run do: Fig. 3 LS ``|q_T − 0.87| < 0.02``; Fig. 3 GS
``|q_T − 1| < 0.01`` and ``|q̇_T| < 0.05``; Fig. 4 swung up.
"""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from quantgraph.studies.common import Study, markdown_table, window_bytes
from quantgraph.studies.paper import (CART_POLE_FIGURE_DT, CART_POLE_PAPER, cart_pole_setup, double_integrator_setup,
                    seed_records, solve_seeds, wrap_angle)
from quantgraph.model.problem import trajectory_cost
from quantgraph.model.systems import CART_POLE_MODELS

LOOKAHEADS = ("terminal", "next-stage")
# window readings of the double integrator: prediction horizon, φ at the window's end, Q_{T−1} = P
DI_WINDOWS = {"text": dict(prediction_horizon=None, window_terminal=True, last_stage_terminal_weight=False),
              "script": dict(prediction_horizon=2, window_terminal=False, last_stage_terminal_weight=False),
              "script+P": dict(prediction_horizon=2, window_terminal=False, last_stage_terminal_weight=True)}
CP_WINDOWS = {"text": True, "script": False}  # window_terminal
CP_DTS = (CART_POLE_PAPER["dt"], CART_POLE_FIGURE_DT)
CP_SCHEDULES = {"5/7": 5, "7": 7}  # coarse bits of the first three quarters; 7 after
LS_TARGET, LS_TOL = 0.87, 0.02
GS_POSITION_TOL, GS_RATE_TOL = 0.01, 0.05
SEEDS = 10


def grid(quick: bool) -> list[dict]:
    """Every reading combination; GroverMin seeds and one exhaustive run each.  ``quick``:
    two seeds, the double integrator's two pure readings (text, script) and the cart pole's
    text window on the paper model with bits 5/7 at both ``dt``."""
    seeds = range(2) if quick else range(SEEDS)
    cells = []

    def add(base):
        cells.append({**base, "search": "exhaustive", "seed": 0})
        cells.extend({**base, "search": "gas", "seed": s} for s in seeds)

    for lookahead in LOOKAHEADS:
        for window in DI_WINDOWS:
            if quick and (lookahead, window) not in (("terminal", "text"), ("next-stage", "script")):
                continue
            add({"experiment": "double-integrator", "lookahead": lookahead, "window": window})
    for window in (("text",) if quick else CP_WINDOWS):
        for model in (("paper",) if quick else CART_POLE_MODELS):
            for dt in CP_DTS:
                for schedule in (("5/7",) if quick else CP_SCHEDULES):
                    add({"experiment": "cart-pole", "window": window, "model": model, "dt": dt,
                         "schedule": schedule})
    return cells


def setup(config: dict):
    """``(problem, solver config)`` of one cell's configuration."""
    if config["experiment"] == "double-integrator":
        return double_integrator_setup(local_lookahead=config["lookahead"], **DI_WINDOWS[config["window"]])
    return cart_pole_setup(dt=config["dt"], coarse=CP_SCHEDULES[config["schedule"]], model=config["model"],
                           window_terminal=CP_WINDOWS[config["window"]])


def evaluate(config: dict, seeds: list) -> list[dict]:
    """Run one configuration of the fidelity grid over ``seeds``: one record per seed."""
    problem, solver_config = setup(config)
    exhaustive = config["search"] == "exhaustive"
    keys = jax.numpy.stack([jax.random.key(int(s)) for s in seeds])
    sol = solve_seeds(problem, solver_config, len(seeds), search="exhaustive" if exhaustive else "gas", keys=keys)
    cart_pole = config["experiment"] == "cart-pole"
    records = seed_records(sol, cart_pole)
    if not cart_pole:  # the text's objective on every row (the script+P problem charges P at T−1 too)
        text_problem, _ = double_integrator_setup()
        costs = jax.vmap(lambda xs, us: trajectory_cost(text_problem, xs, us))(sol.xs, sol.us)
    for i, rec in enumerate(records):
        rec["xs"], rec["us"] = np.asarray(sol.xs[i]).tolist(), np.asarray(sol.us[i]).tolist()
        if not cart_pole:
            rec["cost"] = float(costs[i])
            rec["local_xs"], rec["local_us"] = (np.asarray(sol.local.xs[i]).tolist(),
                                                np.asarray(sol.local.us[i]).tolist())
    return records


def fields(cell: dict) -> dict:
    """What ``evaluate`` records per seed (``sweeps.check_result``)."""
    out = {"final_state": "numbers", "cost": "number", "queries": "int", "window_optimal_fraction": "number",
           "feasible": "bool", "xs": "numbers", "us": "numbers"}
    if cell["experiment"] == "cart-pole":
        return {**out, "final_angle_wrapped": "number", "swung_up": "bool"}
    return {**out, "local_final_state": "numbers", "local_cost": "number", "local_queries": "int",
            "local_xs": "numbers", "local_us": "numbers"}


def memory(config: dict, batch: int) -> int:
    """Bytes one batch of ``batch`` seeds of ``config`` holds (its windows' tables)."""
    bits = 12 if config["experiment"] == "double-integrator" else 14
    return window_bytes(bits, batch) + (window_bytes(10, batch) if config["experiment"] == "double-integrator"
                                         else 0)


def _stats(values) -> tuple[float, float]:
    values = np.asarray(values, dtype=float)
    return float(values.mean()), float(values.std())


def _reproduces_ls(rec) -> bool:
    return abs(rec["local_final_state"][0] - LS_TARGET) < LS_TOL


def _reproduces_gs(rec) -> bool:
    q, rate = rec["final_state"]
    return abs(q - 1.0) < GS_POSITION_TOL and abs(rate) < GS_RATE_TOL


def summarize(rows: list) -> dict:
    """The study's summary from its cells: each reading's numbers next to the paper's, per experiment."""
    groups: dict[tuple, dict] = {}
    for cell, result in rows:
        config = tuple((k, v) for k, v in cell.items() if k not in ("seed", "search"))
        groups.setdefault(config, {"gas": [], "exhaustive": []})[cell["search"]].append(result)
    di, cp, figures = [], [], {}
    for config, runs in groups.items():
        config = dict(config)
        gas, exh = runs["gas"], runs["exhaustive"][0] if runs["exhaustive"] else None
        every = gas + ([exh] if exh else [])
        row = {**config, "seeds": len(gas),
               "cost_mean": _stats([r["cost"] for r in gas])[0], "cost_std": _stats([r["cost"] for r in gas])[1],
               "queries_mean": _stats([r["queries"] for r in gas])[0],
               "window_optimal_fraction": _stats([r["window_optimal_fraction"] for r in gas])[0],
               "all_windows_optimal_seeds": sum(r["window_optimal_fraction"] == 1.0 for r in gas),
               "final_state_mean": np.mean([r["final_state"] for r in gas], axis=0).tolist(),
               "final_state_std": np.std([r["final_state"] for r in gas], axis=0).tolist(),
               "exhaustive_final_state": exh["final_state"] if exh else None,
               "exhaustive_cost": exh["cost"] if exh else None,
               "feasible_fraction": _stats([r["feasible"] for r in every])[0]}
        if config["experiment"] == "double-integrator":
            row["local_final_state_mean"] = np.mean([r["local_final_state"] for r in gas], axis=0).tolist()
            row["local_final_state_std"] = np.std([r["local_final_state"] for r in gas], axis=0).tolist()
            row["reproduces_ls"] = all(_reproduces_ls(r) for r in every)
            row["reproduces_gs"] = all(_reproduces_gs(r) for r in every)
            di.append(row)
            if row["reproduces_ls"] and row["reproduces_gs"] and "double-integrator" not in figures:
                figures["double-integrator"] = {"label": _label(config), "dt": 0.1, "batches": {
                    "LS": ([r["local_xs"] for r in gas], [r["local_us"] for r in gas]),
                    "GS": ([r["xs"] for r in gas], [r["us"] for r in gas])}}
        else:
            row["swung_up_seeds"] = sum(r["swung_up"] for r in gas)
            row["exhaustive_swung_up"] = exh["swung_up"] if exh else None
            row["final_angle_wrapped_mean"] = _stats([r["final_angle_wrapped"] for r in gas])[0]
            row["reproduces_fig4"] = bool(gas) and all(r["swung_up"] for r in every)
            cp.append(row)
            if row["reproduces_fig4"]:
                figures.setdefault("cart-pole", []).append(
                    {"label": _label(config), "dt": config["dt"], "model": config["model"],
                     "schedule": config["schedule"],
                     "batches": {"GS": ([r["xs"] for r in gas], [r["us"] for r in gas])}})
    if "cart-pole" in figures:  # the two drawn: on the paper's equation with its 5/7 bits first
        figures["cart-pole"] = sorted(figures["cart-pole"],
                                      key=lambda r: (r["model"] != "paper", r["schedule"] != "5/7"))[:2]
    return {"double_integrator": di, "cart_pole": cp, "figures": figures, "conclusion": _conclusion(di, cp)}


def _label(config: dict) -> str:
    if config["experiment"] == "double-integrator":
        return f"lookahead {config['lookahead']}, window {config['window']}"
    return f"window {config['window']}, model {config['model']}, dt {config['dt']}, M {config['schedule']}"


def _conclusion(di: list, cp: list) -> str:
    def names(rows):
        return "; ".join(_label({**r, "experiment": e}) for r, e in rows) or "none"

    ls = [(r, "double-integrator") for r in di if r["reproduces_ls"]]
    gs = [(r, "double-integrator") for r in di if r["reproduces_gs"]]
    both = [(r, "double-integrator") for r in di if r["reproduces_ls"] and r["reproduces_gs"]]
    fig4 = [(r, "cart-pole") for r in cp if r["reproduces_fig4"]]
    paper = [r for r in cp if r["model"] == "paper" and r["schedule"] == "5/7" and r["window"] == "text"]
    text = "; ".join(f"dt={r['dt']}: {r['swung_up_seeds']}/{r['seeds']} seeds swing up, exhaustive "
                     f"{'yes' if r['exhaustive_swung_up'] else 'no'}" for r in paper)
    return (f"Fidelity (the readings: docs/paper.md): Fig. 3's local stage (q_T ≈ {LS_TARGET}) is reproduced by "
            f"[{names(ls)}]; its global stage reaching (1, 0) by [{names(gs)}]; both by [{names(both)}]. "
            f"Fig. 4 (swung up in every seed and exhaustively) is reproduced by [{names(fig4)}] of {len(cp)} "
            f"cart-pole settings. The paper's configuration as printed (eq. cart_pole, text window, M 5/7): {text}.")


def table(summary: dict) -> str:
    """The summary as Markdown tables, one per experiment."""
    def fmt_state(mean, std=None, digits=3):
        if mean is None:
            return "–"
        if std is None:
            return "(" + ", ".join(f"{v:+.{digits}f}" for v in mean) + ")"
        return "(" + ", ".join(f"{m:+.{digits}f}±{s:.{digits}f}" for m, s in zip(mean, std)) + ")"

    di = markdown_table(
        ["local lookahead", "window", "LS (q_T, q̇_T)", "GS (q_T, q̇_T)", "GS exhaustive", "cost (text objective)",
         "queries", "windows optimal", "Fig. 3 LS", "Fig. 3 GS"],
        [[r["lookahead"], r["window"], fmt_state(r["local_final_state_mean"], r["local_final_state_std"]),
          fmt_state(r["final_state_mean"], r["final_state_std"]), fmt_state(r["exhaustive_final_state"]),
          f"{r['cost_mean']:.4g} ± {r['cost_std']:.2g}", f"{r['queries_mean']:.0f}", r["window_optimal_fraction"],
          "yes" if r["reproduces_ls"] else "no", "yes" if r["reproduces_gs"] else "no"]
         for r in summary["double_integrator"]])
    cp = markdown_table(
        ["window", "model", "dt", "M", "swung up (GroverMin)", "exhaustive: wrap θ_T, θ̇_T", "GroverMin q_T",
         "cost", "queries", "windows optimal", "in box", "Fig. 4"],
        [[r["window"], r["model"], r["dt"], r["schedule"], f"{r['swung_up_seeds']}/{r['seeds']}",
          "–" if r["exhaustive_final_state"] is None else
          f"{float(wrap_angle(r['exhaustive_final_state'][1])):+.3f}, {r['exhaustive_final_state'][3]:+.3f}"
          + (" ✓" if r["exhaustive_swung_up"] else ""),
          f"{r['final_state_mean'][0]:+.2f}", f"{r['cost_mean']:.0f} ± {r['cost_std']:.0f}",
          f"{r['queries_mean']:.0f}", r["window_optimal_fraction"], r["feasible_fraction"],
          "yes" if r["reproduces_fig4"] else "no"] for r in summary["cart_pole"]])
    return f"Double integrator (Fig. 3):\n\n{di}\n\nCart pole (Fig. 4, T = 60):\n\n{cp}"


def figure(summary: dict, path: Path) -> Path:
    """Paper-style figures (mean ± σ over the seeds) of the settings that reproduce the paper:
    ``path`` the double integrator's LS beside GS, ``<stem>-cart-pole.png`` the cart pole's
    (two reproducing settings, those on the paper's equation with its 5/7 bits first).
    A figure without such a setting says so."""
    from quantgraph.studies.plotting import plot_closed_loops, plot_message

    path = Path(path)
    di = summary["figures"].get("double-integrator")
    if di:
        plot_closed_loops(di["batches"], ("q [m]", "q̇ [m/s]"), di["dt"], path,
                          title=f"double integrator, {di['label']}")
    else:
        plot_message("no double-integrator setting reproduces Fig. 3", path)
    runs = summary["figures"].get("cart-pole", [])
    cp_path = path.with_name(f"{path.stem}-cart-pole{path.suffix}")
    if runs:
        plot_closed_loops({r["label"]: r["batches"]["GS"] for r in runs},
                          ("q [m]", "θ [rad]", "q̇ [m/s]", "θ̇ [rad/s]"), {r["label"]: r["dt"] for r in runs}, cp_path,
                          title=f"cart pole, mean ± σ over {len(runs[0]['batches']['GS'][0])} seeds")
    else:
        plot_message("no cart-pole setting reproduces Fig. 4", cp_path)
    return path


STUDY = Study("fidelity", grid, evaluate, summarize, memory, table, figure, fields)
