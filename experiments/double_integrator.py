"""Fig. 3: the double integrator, paper config, local (LS) and global (GS) stages over seeds.

Run: `python experiments/double_integrator.py [--seeds 10] [--quick] [--out DIR]` (the same
as `quantgraph study double-integrator`, writing to experiments/results by default; needs
CasADi): a resumable sweep, `double-integrator.jsonl` (one line per finished cell),
`double-integrator.json` (the summary of `quantgraph run double-integrator`, plus the
exhaustive receding-horizon loop and the CasADi references), `double-integrator.md` and
`double-integrator.png` (mean ± σ of q, q̇ and u for LS and GS).  Grid and summary:
`quantgraph/studies/double_integrator.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("double-integrator", __file__)
