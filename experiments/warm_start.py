"""Warm starts: threshold policies paper/shifted/cold with and without the local stage; the static graph's pruned share.

Run: `python experiments/warm_start.py [--quick] [--out DIR]` (the same as
`quantgraph study warm-start`, writing to experiments/results by default): a
resumable sweep, `warm-start.jsonl` (one line per finished cell), `warm-start.json`,
`warm-start.md` and `warm-start.png`.  Grid and summary: `quantgraph/studies/warm_start.py`.
"""

import sys
from pathlib import Path

from quantgraph.cli import study_script

if __name__ == "__main__":
    sys.exit(study_script("warm-start", sys.argv[1:], Path(__file__).resolve().parent / "results"))
