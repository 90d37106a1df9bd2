"""Hardware cost of one Grover iteration per window: qubits, depth, two-qubit gates (needs Qiskit).

Run: `python experiments/resources.py [--quick] [--out DIR]` (the same as
`quantgraph study resources`, writing to experiments/results by default): a
resumable sweep, `resources.jsonl` (one line per circuit), `resources.json`,
`resources.md` and `resources.png`.  Grid and summary: `quantgraph/studies/resources.py`.
"""

from quantgraph.cli import study_script

if __name__ == "__main__": study_script("resources", __file__)
