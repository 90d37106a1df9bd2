"""The ``quantgraph`` command.

``quantgraph demo``: one window of the paper's double integrator (``M = 6``,
``N_c = 2``: 4096 strings) searched by GroverMin over several seeds; prints
the found and the true minimum and the oracle queries.
"""

from __future__ import annotations

import argparse
import math
import sys


def _demo(args) -> int:
    import jax
    import numpy as np

    import quantgraph as qg

    problem = qg.double_integrator_problem(bits=args.bits)
    qubo = qg.window_qubo(problem, problem.x0, 0, args.control_horizon)
    costs = qg.all_costs(qubo)
    n = qubo.n_bits
    best = int(np.argmin(np.asarray(costs)))
    true_min = float(costs[best])
    print(f"Double integrator, paper config: window t=0, M={args.bits}, N_c={args.control_horizon}: "
          f"{n} bits, N = {2**n} strings")
    print(f"true minimum (exhaustive): {true_min:.6g} at string {best} "
          f"(u = {np.asarray(problem.grid.controls_from_index(best, args.control_horizon)).ravel()})")
    print(f"{'seed':>4}  {'found cost':>14}  {'optimal':>7}  {'queries':>7}  {'rounds':>6}")
    queries = []
    for seed in range(args.seeds):
        res = qg.grover_min(costs, jax.random.key(seed))
        queries.append(int(res.queries))
        print(f"{seed:>4}  {float(res.cost):>14.6g}  {str(float(res.cost) == true_min):>7}  "
              f"{int(res.queries):>7}  {int(res.rounds):>6}")
    print(f"mean queries {np.mean(queries):.1f} = {np.mean(queries) / math.sqrt(2**n):.2f}·√N; "
          f"exhaustive search evaluates N = {2**n}; Dürr–Høyer budget {qg.durr_hoyer_bound(2**n):.0f}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="quantgraph", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="search one double-integrator window with GroverMin")
    demo.add_argument("--seeds", type=_positive_int, default=10, help="number of keys (default 10)")
    demo.add_argument("--bits", type=_positive_int, default=6, help="bits per control M (default 6)")
    demo.add_argument("--control-horizon", type=_positive_int, default=2,
                      help="window length N_c (default 2)")
    demo.set_defaults(run=_demo)
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.run(args)
    except (ValueError, TypeError) as err:
        print(f"quantgraph: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
