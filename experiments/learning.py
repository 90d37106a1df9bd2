"""The soft loop's gradients at work: inverse optimal control and system identification.

Run: `python experiments/learning.py [--quick] [--out DIR]` (the same as `quantgraph study
learning`, writing to experiments/results by default; needs optax, `pip install
'quantgraph[learn]'`): `learning.jsonl` (one line per fit), `learning.json`, `learning.md`
(estimate against truth, steps and wall time of each fit) and `learning.png` (loss and estimate
against the Adam step, and the scans behind the configurations).  1. the double integrator's
state-weight ratio ρ = Q₁₁/Q₂₂ (truth 40, from 4) from a demonstrated closed loop, with
P = 10·Q (the paper's P = 1e8·I makes every ρ give the same loop); 2. the cart pole's pole
mass (truth 0.1, from 0.3) from an observed swing-up, on a reduced swing-up (dt = 0.1, T = 20,
6-bit windows, N_p = 8, the first 8 steps compared).  Fits and summary:
`quantgraph/studies/learning.py`; walkthroughs: notebooks 05 and 06.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("learning", __file__)
