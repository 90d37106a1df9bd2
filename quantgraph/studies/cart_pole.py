"""Study ``cart-pole``: the swing-up of Fig. 4 on eq. cart_pole as printed, over seeds at the
script file's ``dt`` and the figure's, and nearby variants searched exhaustively.

1. The paper configuration (docs/paper.md, ``model="paper"``, ``paper.cart_pole_setup``)
   solved by QuantGraph at ``dt = 0.05`` (the script file) and ``dt = 0.1``
   (the figure's time axis); a cell is one seed (key ``i`` of
   ``paper.paper_keys``, as ``quantgraph run cart-pole``), ``--seeds N`` sets
   their number (default 10).  Each step's summary is ``paper.run_cart_pole``'s,
   its figure the mean ± σ of ``q, θ, q̇, θ̇, u``.
2. Variants searched *exhaustively* in every window (the exact receding-horizon
   optimum, so GroverMin cannot be the reason a variant fails): time step,
   horizon, control horizon, bits, state box, terminal weights, prediction
   horizon; a cell is one variant.  Swung up: ``|wrap(θ_T)| < 0.05`` rad and
   ``|θ̇_T| < 0.5`` rad/s.

``NAME.md`` holds one line per step and the variants table, ``NAME.json`` the
summaries (``paper_config``, ``variants_exhaustive``), ``NAME-dt0.05.png`` and
``NAME-dt0.1.png`` each step's figure and ``NAME.png`` both.  The readings of
the paper's text and scripts, and the other cart-pole models, are in the
``fidelity`` study.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import numpy as np

from quantgraph.model.examples import CART_POLE_TERMINAL, cart_pole_bits, cart_pole_problem
from quantgraph.solver.config import QuantGraphConfig
from quantgraph.solver.receding import solve
from quantgraph.studies.common import SOLUTION_FIELDS, Study, solution_records, stacked, window_bytes
from quantgraph.studies.paper import (CART_POLE_FIGURE_DT, CART_POLE_PAPER, CART_POLE_STATE_NAMES, cart_pole_setup,
                                      cart_pole_summary, paper_keys, solve_seeds, swung_up, wrap_angle)

SEEDS = 10
PAPER_DTS = (CART_POLE_PAPER["dt"], CART_POLE_FIGURE_DT)
# (label, horizon, dt, control horizon, coarse bits, fine bits, state box, terminal diag,
#  prediction horizon N_p: None = to T, the paper's objective)
VARIANTS = [
    ("paper (T=60, dt=0.05, N_c=2, M=5/7)", 60, 0.05, 2, 5, 7, True, CART_POLE_TERMINAL, None),
    ("paper at dt=0.1 (the figure's 6 s)", 60, 0.1, 2, 5, 7, True, CART_POLE_TERMINAL, None),
    ("M=7 throughout (the script as written)", 60, 0.05, 2, 7, 7, True, CART_POLE_TERMINAL, None),
    ("dt=0.1, M=7 throughout", 60, 0.1, 2, 7, 7, True, CART_POLE_TERMINAL, None),
    ("no state box", 60, 0.05, 2, 5, 7, False, CART_POLE_TERMINAL, None),
    ("T=80 (4 s)", 80, 0.05, 2, 5, 7, True, CART_POLE_TERMINAL, None),
    ("T=120 (6 s at dt=0.05)", 120, 0.05, 2, 5, 7, True, CART_POLE_TERMINAL, None),
    ("N_c=3, M=5", 60, 0.05, 3, 5, 5, True, CART_POLE_TERMINAL, None),
    ("terminal θ̇ weight 100", 60, 0.05, 2, 5, 7, True, (3000.0, 0.01, 1.0, 100.0), None),
    ("terminal q̇ 30, θ̇ 300", 60, 0.05, 2, 5, 7, True, (3000.0, 0.01, 30.0, 300.0), None),
] + [(f"paper, prediction horizon N_p={H}", 60, 0.05, 2, 5, 7, True, CART_POLE_TERMINAL, H)
     for H in (5, 10, 15, 20, 30)]
QUICK_VARIANTS = VARIANTS[:2]  # the paper configuration at both steps


def _grid(quick: bool, seeds: int | None = None) -> list[dict]:
    n = seeds or (2 if quick else SEEDS)
    cells = [{"part": "paper", "dt": dt, "seed": s} for dt in PAPER_DTS for s in range(n)]
    for label, horizon, dt, n_c, coarse, fine, box, terminal, H in (QUICK_VARIANTS if quick else VARIANTS):
        cells.append({"part": "variant", "variant": label, "horizon": horizon, "dt": dt, "control_horizon": n_c,
                      "coarse": coarse, "fine": fine, "state_box": box, "terminal": list(terminal),
                      "prediction_horizon": H, "seed": 0})
    return cells


def _evaluate(config: dict, seeds: list) -> list[dict]:
    if config["part"] == "paper":
        problem, solver_config = cart_pole_setup(dt=config["dt"])
        return solution_records(solve_seeds(problem, solver_config, len(seeds), keys=paper_keys(seeds)), len(seeds))
    horizon, n_c, fine = config["horizon"], config["control_horizon"], config["fine"]
    problem = cart_pole_problem(horizon=horizon, dt=config["dt"], bits=fine, terminal=tuple(config["terminal"]),
                                state_box=config["state_box"])
    solver_config = QuantGraphConfig(global_bits=cart_pole_bits(horizon, n_c, config["coarse"], fine),
                                     control_horizon=n_c, prediction_horizon=config["prediction_horizon"])
    out = []
    for s in seeds:
        start = time.perf_counter()
        sol = jax.block_until_ready(solve(problem, jax.random.key(int(s)), solver_config, search="exhaustive"))
        x = np.asarray(sol.xs[-1])
        out.append({"final_q": float(x[0]), "final_theta_wrapped": float(wrap_angle(x[1])),
                    "final_q_dot": float(x[2]), "final_theta_dot": float(x[3]), "cost": float(sol.cost),
                    "feasible": bool(sol.feasible), "swung_up": bool(swung_up(x)),
                    "seconds": time.perf_counter() - start})
    return out


VARIANT_FIELDS = {"final_q": "number", "final_theta_wrapped": "number", "final_q_dot": "number",
                  "final_theta_dot": "number", "cost": "number", "feasible": "bool", "swung_up": "bool",
                  "seconds": "number"}


def _fields(cell: dict) -> dict:
    return SOLUTION_FIELDS if cell["part"] == "paper" else VARIANT_FIELDS


def _memory(config: dict, batch: int) -> int:
    if config["part"] == "paper":
        return window_bytes(CART_POLE_PAPER["control_horizon"] * CART_POLE_PAPER["fine"], batch)
    return window_bytes(config["control_horizon"] * max(config["coarse"], config["fine"]), 1)


def _describe(s: dict) -> str:
    return (f"QuantGraph, paper config on eq. cart_pole, dt={s['dt']}, {s['seeds']} seeds: swung up in "
            f"{s['swung_up_fraction']:.0%}; |wrap(θ_T)| ≤ {s['final_angle_wrapped_abs_max']:.3f} rad, "
            f"|θ̇_T| ≤ {s['final_rate_abs_max']:.3f} rad/s; window optimum found in "
            f"{s['window_optimal_fraction']:.1%} of windows; cost {s['cost_mean']:.0f} ± {s['cost_std']:.0f}; "
            f"queries per closed loop {s['queries_mean']:.0f}.")


def _summarize(rows: list) -> dict:
    runs, figures = [], []
    for dt in dict.fromkeys(c["dt"] for c, _ in rows if c["part"] == "paper"):
        results = [r for c, r in rows if c["part"] == "paper" and c["dt"] == dt]
        _, solver_config = cart_pole_setup(dt=dt)
        runs.append(cart_pole_summary(stacked(results), solver_config, model="paper", **{**CART_POLE_PAPER, "dt": dt}))
        figures.append({"dt": dt, "seeds": len(results), "xs": [r["xs"] for r in results],
                        "us": [r["us"] for r in results]})
    variants = [{"variant": c["variant"], **r} for c, r in rows if c["part"] == "variant"]
    return {"paper_config": runs, "variants_exhaustive": variants,
            "conclusion": "\n\n".join(_describe(s) for s in runs), "figures": figures}


def _table(summary: dict) -> str:
    lines = ["| variant (exhaustive window search) | q_T | wrap(θ_T) | q̇_T | θ̇_T | cost | in box | swung up |",
             "|---|---|---|---|---|---|---|---|"]
    for r in summary["variants_exhaustive"]:
        lines.append(f"| {r['variant']} | {r['final_q']:+.3f} | {r['final_theta_wrapped']:+.3f} | "
                     f"{r['final_q_dot']:+.3f} | {r['final_theta_dot']:+.3f} | {r['cost']:.0f} | "
                     f"{'yes' if r['feasible'] else 'no'} | {'yes' if r['swung_up'] else 'no'} |")
    return "\n".join(lines)


def _figure(summary: dict, path: Path) -> Path:
    """``<stem>-dt<dt>.png`` per step (mean ± σ over the seeds) and ``path`` with both steps."""
    from quantgraph.studies.plotting import plot_closed_loops, plot_message

    path = Path(path)
    runs = summary["figures"]
    for run in runs:
        plot_closed_loops({"GS": (run["xs"], run["us"])}, CART_POLE_STATE_NAMES, run["dt"],
                          path.with_name(f"{path.stem}-dt{run['dt']}{path.suffix}"),
                          title=f"cart pole, paper config, dt={run['dt']}, {run['seeds']} seeds")
    if not runs:
        return plot_message("no closed loops of the paper configuration", path)
    return plot_closed_loops({f"dt={r['dt']}": (r["xs"], r["us"]) for r in runs}, CART_POLE_STATE_NAMES,
                             {f"dt={r['dt']}": r["dt"] for r in runs}, path,
                             title=f"cart pole, paper config: mean ± σ over {runs[0]['seeds']} seeds")


STUDY = Study("cart-pole", _grid, _evaluate, _summarize, _memory, _table, _figure, _fields, seeds=SEEDS)
