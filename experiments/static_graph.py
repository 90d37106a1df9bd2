"""Table I: the paper's static graph, its five paths, the local stage's threshold and the optimum.

Run: `python experiments/static_graph.py [--seeds 10] [--out experiments/results]`.
Writes `static-graph.json` and `static-graph.md` (Table I, with the exact
shortest path by dynamic programming beside QuantGraph's answer over the seeds).
"""

import argparse
import sys
from pathlib import Path

import quantgraph as qg
from quantgraph._io import json_text, write_text_atomic
from quantgraph.cli import positive_int
from quantgraph.studies.paper import run_static_graph


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=positive_int, default=10, help="seeds (default 10)")
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results")
    args = parser.parse_args(argv)
    summary, _ = run_static_graph(args.seeds)
    exact_path, exact_cost = qg.dag_shortest_path(qg.paper_static_graph(), "a", "h")
    summary["exact_path"], summary["exact_cost"] = "-".join(exact_path), exact_cost
    lines = ["| path | cost | above τ₀ (pruned) |", "|---|---|---|"]
    lines += [f"| {p['path']} | {p['cost']:g} | {'yes' if p['cost'] > summary['local_cost'] else 'no'} |"
              for p in summary["paths"]]
    text = (f"Local stage: {summary['local_path']} (τ₀ = {summary['local_cost']:g}), pruning "
            f"{summary['pruned_fraction']:.0%} of paths. QuantGraph over {args.seeds} seeds: best "
            f"{summary['best_path']} = {summary['best_cost']:g}, optimal in {summary['optimal_fraction']:.0%} "
            f"of seeds, {summary['queries_mean']:.1f} global + {summary['local_queries_mean']:.1f} local queries. "
            f"Exact (DP): {summary['exact_path']} = {exact_cost:g}.\n\n" + "\n".join(lines) + "\n")
    write_text_atomic(args.out / "static-graph.json", json_text(summary, indent=2))
    write_text_atomic(args.out / "static-graph.md", text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
