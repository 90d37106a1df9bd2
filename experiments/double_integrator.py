"""Fig. 3: the double integrator, paper config, local (LS) and global (GS) stages over seeds.

Run: `python experiments/double_integrator.py [--seeds 10] [--out experiments/results]`.
Writes `double-integrator.json` (the summary of `quantgraph run double-integrator`,
plus the exhaustive receding-horizon loop and the CasADi references) and
`double-integrator.png` (mean ± σ of q, q̇ and u for LS and GS).
"""

import argparse
import sys
from pathlib import Path

import jax

import quantgraph as qg
from quantgraph.references import continuous as reference
from quantgraph._io import json_text, write_text_atomic
from quantgraph.cli import positive_int
from quantgraph.studies.paper import run_double_integrator
from quantgraph.studies.plotting import plot_closed_loops


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=positive_int, default=10, help="seeds (default 10)")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    args = parser.parse_args(argv)
    summary, arrays = run_double_integrator(args.seeds)
    problem = qg.double_integrator_problem()
    config = qg.QuantGraphConfig(global_bits=6, control_horizon=2)
    summary["exhaustive_receding_cost"] = float(qg.solve(problem, jax.random.key(0), config, "exhaustive").cost)
    summary["casadi"] = {
        "receding_horizon": reference.receding_horizon_optimum(problem, 2).cost,
        "open_loop": reference.open_loop_optimum(problem).cost,
        "continuous_time": reference.continuous_time_optimum(problem, dt=0.1, intervals_per_step=8).cost}
    summary["figure"] = str(plot_closed_loops(arrays, ("q [m]", "q̇ [m/s]"), 0.1, args.out / "double-integrator.png",
                                              title=f"double integrator, paper config, {args.seeds} seeds"))
    write_text_atomic(args.out / "double-integrator.json", json_text(summary, indent=2))
    print(json_text(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
