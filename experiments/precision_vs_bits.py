"""Precision vs bits: window and closed-loop errors against CasADi references, and the budget view (does ε_q ≈ ε_c² hold?).

Run: `python experiments/precision_vs_bits.py [--quick] [--out DIR]` (the same as
`quantgraph study precision`, writing to experiments/results by default): a
resumable sweep, `precision.jsonl` (one line per finished cell), `precision.json`,
`precision.md` and `precision.png`.  Grid and summary: `quantgraph/studies/precision.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("precision", __file__)
