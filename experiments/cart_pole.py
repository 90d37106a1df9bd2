"""Cart-pole swing-up (paper Fig. 4) on eq. cart_pole as printed: the paper config over seeds
at the script file's dt and at the figure's, and nearby variants searched exhaustively.

Run: `python experiments/cart_pole.py [--seeds 10] [--quick] [--out DIR]` (the same
as `quantgraph study cart-pole`, writing to experiments/results by default): a
resumable sweep, `cart-pole.jsonl` (one line per finished cell), `cart-pole.json`
(the summaries), `cart-pole.md` (one line per step and the variants table),
`cart-pole-dt0.05.png`, `cart-pole-dt0.1.png` and `cart-pole.png`.  Grid and
summary: `quantgraph/studies/cart_pole.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("cart-pole", __file__)
