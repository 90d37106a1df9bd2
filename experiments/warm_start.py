"""Warm starts: threshold policies paper/shifted/cold with and without the local stage; the static graph's pruned share.

Run: `python experiments/warm_start.py [--quick] [--out DIR]` (the same as
`quantgraph study warm-start`, writing to experiments/results by default): a
resumable sweep, `warm-start.jsonl` (one line per finished cell), `warm-start.json`,
`warm-start.md` and `warm-start.png`.  Grid and summary: `quantgraph/studies/warm_start.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("warm-start", __file__)
