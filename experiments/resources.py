"""Hardware cost of one Grover iteration per window: qubits, depth, two-qubit gates.

Run: `python experiments/resources.py [--out experiments/results]`.

Double integrator (arithmetic ``QuadraticFormGate`` oracle on the
integer-scaled window QUBO, threshold at the window's median) for
``M ∈ {1, 2, 3}`` and ``N_c ∈ {1, 2, 3}``; cart pole (lookup oracle) for
``M ∈ {1, 2}`` and ``N_c ∈ {1, 2, 3}``.  Transpiled to ``cx, rz, sx, x`` at
optimisation level 1.  The growth in ``N_c`` at fixed ``M`` is fitted as
``gates ∝ N_c^k`` (log–log slope) for the arithmetic oracle and as
``gates ∝ 2^{a·n}`` for the lookup oracle.  Writes ``resources.json`` and
``resources.md``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from qiskit import QuantumCircuit

import quantgraph as qg
from quantgraph._io import json_text, write_text_atomic
from quantgraph import circuits

ROOT = Path(__file__).resolve().parents[1]


def one_iteration(window, threshold) -> QuantumCircuit:
    oracle = (circuits.arithmetic_oracle(window, threshold) if isinstance(window, circuits.IntegerQubo)
              else circuits.lookup_oracle(window, threshold))
    n = window.n_bits if isinstance(window, circuits.IntegerQubo) else oracle.num_qubits
    qc = QuantumCircuit(oracle.num_qubits)
    qc.compose(oracle, range(oracle.num_qubits), inplace=True)
    qc.compose(circuits.diffusion(n), range(n), inplace=True)
    qc.metadata = {"key_qubits": n}
    return qc


def run() -> list[dict]:
    rows = []
    di = qg.double_integrator_problem
    for M in (1, 2, 3):
        problem = di(bits=M)
        for n_c in (1, 2, 3):
            iq = circuits.to_integer(qg.window_qubo(problem, problem.x0, 0, n_c), max_coefficient=2**6)
            tau = int(np.median(iq.costs()))
            res = circuits.resources(one_iteration(iq, tau))
            rows.append({"problem": "double integrator", "oracle": "arithmetic", "M": M, "N_c": n_c, **res})
            print(rows[-1], flush=True)
    cp = qg.cart_pole_problem(bits=2)
    free = qg.TrajectoryProblem(cp.system, cp.cost, cp.grid, cp.horizon, cp.x0)
    for M in (1, 2):
        problem = free.with_bits(M)
        for n_c in (1, 2, 3):
            costs = np.asarray(qg.window_costs(problem, problem.x0, 0, n_c))
            res = circuits.resources(one_iteration(costs, float(np.median(costs))))
            rows.append({"problem": "cart pole", "oracle": "lookup", "M": M, "N_c": n_c, **res})
            print(rows[-1], flush=True)
    return rows


def fits(rows) -> list[str]:
    lines = []
    for M in (1, 2, 3):
        sel = [r for r in rows if r["oracle"] == "arithmetic" and r["M"] == M]
        k = np.polyfit(np.log([r["N_c"] for r in sel]), np.log([r["two_qubit_gates"] for r in sel]), 1)[0]
        lines.append(f"double integrator, arithmetic oracle, M={M}: two-qubit gates ∝ N_c^{k:.2f}")
    sel = [r for r in rows if r["oracle"] == "lookup" and r["two_qubit_gates"] > 0]
    a = np.polyfit([r["key_qubits"] for r in sel], np.log2([r["two_qubit_gates"] for r in sel]), 1)[0]
    lines.append(f"cart pole, lookup oracle: two-qubit gates ∝ 2^({a:.2f}·n), n = M·N_c key qubits")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "results")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = run()
    lines = fits(rows)
    table = ["| problem | oracle | M | N_c | key qubits | value qubits | depth | two-qubit gates |",
             "|---|---|---|---|---|---|---|---|"]
    table += [f"| {r['problem']} | {r['oracle']} | {r['M']} | {r['N_c']} | {r['key_qubits']} | "
              f"{r['value_qubits']} | {r['depth']} | {r['two_qubit_gates']} |" for r in rows]
    text = ("One Grover iteration (oracle + diffusion), transpiled to cx, rz, sx, x at optimisation "
            "level 1.\n\n" + "\n".join(table) + "\n\n" + "\n".join(f"- {line}" for line in lines) + "\n")
    for name, content in (("resources.json", json_text({"rows": rows, "fits": lines}, indent=2)),
                          ("resources.md", text)):
        write_text_atomic(args.out / name, content)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
