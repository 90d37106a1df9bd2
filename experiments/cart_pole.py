"""Cart-pole swing-up (paper Fig. 4) on eq. cart_pole as printed: the paper config over seeds
at the script file's dt and at the figure's, and nearby variants.

Run: `python experiments/cart_pole.py [--seeds 10] [--out experiments/results]`.

1. The paper configuration (DESIGN.md §3, ``model="paper"``) solved by QuantGraph
   over the seeds at ``dt = 0.05`` (the script file) and ``dt = 0.1`` (the
   figure's time axis): summary JSON and mean ± σ figures of ``q, θ, q̇, θ̇, u``.
2. Variants searched *exhaustively* in every window (the exact receding-horizon
   optimum, so GroverMin cannot be the reason a variant fails): time step,
   horizon, control horizon, bits, state box, terminal weights, prediction
   horizon.  Swung up: ``|wrap(θ_T)| < 0.05 rad`` and ``|θ̇_T| < 0.5 rad/s``.

Writes ``cart-pole.json``, ``cart-pole-dt0.05.png``, ``cart-pole-dt0.1.png`` and
``cart-pole-variants.md``.  The readings of the paper's text and scripts, and the
other cart-pole models, are in ``quantgraph study fidelity``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import jax
import numpy as np

import quantgraph as qg
from quantgraph._io import json_text, write_text_atomic
from quantgraph.cli import positive_int
from quantgraph.studies.paper import CART_POLE_FIGURE_DT, run_cart_pole, swung_up, wrap_angle
from quantgraph.studies.plotting import plot_closed_loops

ROOT = Path(__file__).resolve().parents[1]

# (label, horizon, dt, control horizon, coarse bits, fine bits, state box, terminal diag,
#  prediction horizon N_p: None = to T, the paper's objective)
PAPER_TERMINAL = qg.model.examples.CART_POLE_TERMINAL
VARIANTS = [
    ("paper (T=60, dt=0.05, N_c=2, M=5/7)", 60, 0.05, 2, 5, 7, True, PAPER_TERMINAL, None),
    ("paper at dt=0.1 (the figure's 6 s)", 60, 0.1, 2, 5, 7, True, PAPER_TERMINAL, None),
    ("M=7 throughout (the script as written)", 60, 0.05, 2, 7, 7, True, PAPER_TERMINAL, None),
    ("dt=0.1, M=7 throughout", 60, 0.1, 2, 7, 7, True, PAPER_TERMINAL, None),
    ("no state box", 60, 0.05, 2, 5, 7, False, PAPER_TERMINAL, None),
    ("T=80 (4 s)", 80, 0.05, 2, 5, 7, True, PAPER_TERMINAL, None),
    ("T=120 (6 s at dt=0.05)", 120, 0.05, 2, 5, 7, True, PAPER_TERMINAL, None),
    ("N_c=3, M=5", 60, 0.05, 3, 5, 5, True, PAPER_TERMINAL, None),
    ("terminal θ̇ weight 100", 60, 0.05, 2, 5, 7, True, (3000.0, 0.01, 1.0, 100.0), None),
    ("terminal q̇ 30, θ̇ 300", 60, 0.05, 2, 5, 7, True, (3000.0, 0.01, 30.0, 300.0), None),
] + [(f"paper, prediction horizon N_p={H}", 60, 0.05, 2, 5, 7, True, PAPER_TERMINAL, H)
     for H in (5, 10, 15, 20, 30)]


def run_variants() -> list[dict]:
    rows = []
    for label, horizon, dt, n_c, coarse, fine, box, terminal, H in VARIANTS:
        problem = qg.cart_pole_problem(horizon=horizon, dt=dt, bits=fine, terminal=terminal, state_box=box)
        config = qg.QuantGraphConfig(global_bits=qg.cart_pole_bits(horizon, n_c, coarse, fine),
                                     control_horizon=n_c, prediction_horizon=H)
        start = time.perf_counter()
        sol = jax.block_until_ready(qg.solve(problem, jax.random.key(0), config, search="exhaustive"))
        x = np.asarray(sol.xs[-1])
        theta = float(wrap_angle(x[1]))
        rows.append({"variant": label, "final_q": float(x[0]), "final_theta_wrapped": theta,
                     "final_q_dot": float(x[2]), "final_theta_dot": float(x[3]),
                     "cost": float(sol.cost), "feasible": bool(sol.feasible),
                     "swung_up": bool(swung_up(x)), "seconds": time.perf_counter() - start})
        print(f"{label}: θ_T={theta:+.3f} θ̇_T={x[3]:+.3f} swung up: {rows[-1]['swung_up']}", flush=True)
    return rows


def _describe(s: dict, seeds: int) -> str:
    return (f"QuantGraph, paper config on eq. cart_pole, dt={s['dt']}, {seeds} seeds: swung up in "
            f"{s['swung_up_fraction']:.0%}; |wrap(θ_T)| ≤ {s['final_angle_wrapped_abs_max']:.3f} rad, "
            f"|θ̇_T| ≤ {s['final_rate_abs_max']:.3f} rad/s; window optimum found in "
            f"{s['window_optimal_fraction']:.1%} of windows; cost {s['cost_mean']:.0f} ± {s['cost_std']:.0f}; "
            f"queries per closed loop {s['queries_mean']:.0f}.")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=positive_int, default=10, help="seeds of the QuantGraph run (default 10)")
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results", help="output folder")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    names = ("q [m]", "θ [rad]", "q̇ [m/s]", "θ̇ [rad/s]")
    summary = {"paper_config": []}
    for dt in (0.05, CART_POLE_FIGURE_DT):
        run, arrays = run_cart_pole(args.seeds, dt=dt)
        plot_closed_loops(arrays, names, dt, args.out / f"cart-pole-dt{dt}.png",
                          title=f"cart pole, paper config, dt={dt}, {args.seeds} seeds")
        summary["paper_config"].append(run)
    summary["variants_exhaustive"] = run_variants()
    write_text_atomic(args.out / "cart-pole.json", json_text(summary, indent=2))

    lines = ["| variant (exhaustive window search) | q_T | wrap(θ_T) | q̇_T | θ̇_T | cost | in box | swung up |",
             "|---|---|---|---|---|---|---|---|"]
    for r in summary["variants_exhaustive"]:
        lines.append(f"| {r['variant']} | {r['final_q']:+.3f} | {r['final_theta_wrapped']:+.3f} | "
                     f"{r['final_q_dot']:+.3f} | {r['final_theta_dot']:+.3f} | {r['cost']:.0f} | "
                     f"{'yes' if r['feasible'] else 'no'} | {'yes' if r['swung_up'] else 'no'} |")
    head = "\n\n".join(_describe(s, args.seeds) for s in summary["paper_config"])
    write_text_atomic(args.out / "cart-pole-variants.md", head + "\n\n" + "\n".join(lines) + "\n")
    print(head)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
