"""Graph study: QuantGraph on random DAGs, grids and geometric graphs from 10² to 10⁶ nodes against DP, Dijkstra and A*.

Run: `python experiments/graph_study.py [--quick] [--out DIR]` (the same as
`quantgraph study graphs`, writing to experiments/results by default): a
resumable sweep, `graphs.jsonl` (one line per finished cell), `graphs.json`,
`graphs.md` and `graphs.png`.  Grid and summary: `quantgraph/studies/graph_scaling.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("graphs", __file__)
