"""Query scaling: receding-horizon queries against T, monolithic GroverMin against M·T bits, exhaustive search and dynamic programming.

Run: `python experiments/query_scaling.py [--quick] [--out DIR]` (the same as
`quantgraph study queries`, writing to experiments/results by default): a
resumable sweep, `queries.jsonl` (one line per finished cell), `queries.json`,
`queries.md` and `queries.png`.  Grid and summary: `quantgraph/studies/queries.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("queries", __file__)
