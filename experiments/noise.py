"""GroverMin under noise: Aer depolarizing gate noise (engine="tabulated") beside the JAX global-depolarizing model.

Run: `python experiments/noise.py [--quick] [--out DIR]` (the same as
`quantgraph study noise`, writing to experiments/results by default): a
resumable sweep, `noise.jsonl` (one line per finished cell), `noise.json`,
`noise.md` and `noise.png`.  Grid and summary: `quantgraph/studies/noise.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("noise", __file__)
