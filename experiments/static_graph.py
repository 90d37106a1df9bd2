"""Table I: the paper's static graph, its five paths, the local stage's threshold and the optimum.

Run: `python experiments/static_graph.py [--seeds 10] [--quick] [--out DIR]` (the same as
`quantgraph study static-graph`, writing to experiments/results by default): a resumable
sweep, `static-graph.jsonl` (one line per seed), `static-graph.json`, `static-graph.md`
(Table I, with the exact shortest path by dynamic programming beside QuantGraph's answer
over the seeds) and `static-graph.png`.  Grid and summary: `quantgraph/studies/static_graph.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("static-graph", __file__)
