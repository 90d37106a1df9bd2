"""Study ``static-graph``: Table I, the paper's static graph (source ``a``, target ``h``), its
five paths, the local stage's threshold and the optimum.

A cell is one seed (key ``i`` of ``paper.paper_keys``, as ``quantgraph run static-graph``),
``--seeds N`` sets their number (default 10); the summary is ``paper.run_static_graph``'s
with the exact shortest path by dynamic programming (``exact_path``, ``exact_cost``).
``NAME.md`` is Table I: one line on the local stage, QuantGraph over the seeds and the exact
optimum, then every path with its cost and whether the local stage's ``τ₀`` prunes it;
``NAME.png`` the paths' costs against ``τ₀``.
"""

from __future__ import annotations

from pathlib import Path

from quantgraph.graphs.dag import dag_shortest_path, paper_static_graph, solve_graph
from quantgraph.studies.common import Study
from quantgraph.studies.paper import graph_record, paper_keys, static_graph_summary

SEEDS = 10


def _grid(quick: bool, seeds: int | None = None) -> list[dict]:
    return [{"seed": s} for s in range(seeds or (2 if quick else SEEDS))]


def _evaluate(config: dict, seeds: list) -> list[dict]:
    graph = paper_static_graph()
    return [graph_record(solve_graph(graph, "a", "h", key, encoding="per-step")) for key in paper_keys(seeds)]


FIELDS = {"path": "text", "cost": "number", "local_path": "text", "local_cost": "number",
          "pruned_fraction": "number", "queries": "int", "local_queries": "int", "optimal": "bool"}


def _summarize(rows: list) -> dict:
    summary = static_graph_summary([r for _, r in rows])
    exact_path, exact_cost = dag_shortest_path(paper_static_graph(), "a", "h")
    summary["exact_path"], summary["exact_cost"] = "-".join(exact_path), exact_cost
    summary["conclusion"] = (
        f"Local stage: {summary['local_path']} (τ₀ = {summary['local_cost']:g}), pruning "
        f"{summary['pruned_fraction']:.0%} of paths. QuantGraph over {summary['seeds']} seeds: best "
        f"{summary['best_path']} = {summary['best_cost']:g}, optimal in {summary['optimal_fraction']:.0%} "
        f"of seeds, {summary['queries_mean']:.1f} global + {summary['local_queries_mean']:.1f} local queries. "
        f"Exact (DP): {summary['exact_path']} = {summary['exact_cost']:g}.")
    return summary


def _table(summary: dict) -> str:
    lines = ["| path | cost | above τ₀ (pruned) |", "|---|---|---|"]
    lines += [f"| {p['path']} | {p['cost']:g} | {'yes' if p['cost'] > summary['local_cost'] else 'no'} |"
              for p in summary["paths"]]
    return "\n".join(lines)


def _figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_static_graph

    return plot_static_graph(summary, path)


STUDY = Study("static-graph", _grid, _evaluate, _summarize, lambda config, n: 2**20, _table, _figure,
              lambda cell: FIELDS, seeds=SEEDS)
