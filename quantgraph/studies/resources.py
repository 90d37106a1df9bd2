"""Study ``resources``: the hardware cost of one Grover iteration per window (needs Qiskit).

Qubits, depth and two-qubit gates of one iteration (oracle + diffusion),
transpiled to ``cx, rz, sx, x`` at optimisation level 1: the double
integrator's window (arithmetic ``QuadraticFormGate`` oracle on the
integer-scaled window QUBO, largest coefficient ``2**6``, threshold at the
median of its integer costs) for ``M ∈ {1, 2, 3}`` and ``N_c ∈ {1, 2, 3}``;
the cart pole's first window without state box (lookup oracle, threshold at
the median cost) for ``M ∈ {1, 2}`` and ``N_c ∈ {1, 2, 3}``.  The growth in
``N_c`` at fixed ``M`` is fitted as ``gates ∝ N_c^k`` (log–log slope) for the
arithmetic oracle and as ``gates ∝ 2^{a·n}`` for the lookup oracle.  A cell
is one circuit (its ``seed`` is 0: the transpiler's seed is fixed).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from quantgraph._extras import require
from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.studies.common import Study

DI_GRID = {"M": (1, 2, 3), "N_c": (1, 2, 3)}
CP_GRID = {"M": (1, 2), "N_c": (1, 2, 3)}
QUICK_DI_GRID = {"M": (1, 2), "N_c": (1, 2)}
QUICK_CP_GRID = {"M": (1,), "N_c": (1, 2, 3)}
HEADLINE = "One Grover iteration (oracle + diffusion), transpiled to cx, rz, sx, x at optimisation level 1."


def _grid(quick: bool) -> list[dict]:
    di, cp = (QUICK_DI_GRID, QUICK_CP_GRID) if quick else (DI_GRID, CP_GRID)
    cells = [{"problem": "double integrator", "oracle": "arithmetic", "M": M, "N_c": n_c, "seed": 0}
             for M in di["M"] for n_c in di["N_c"]]
    cells += [{"problem": "cart pole", "oracle": "lookup", "M": M, "N_c": n_c, "seed": 0}
              for M in cp["M"] for n_c in cp["N_c"]]
    return cells


def _circuits():
    require("qiskit", "circuits", "the resources study")
    from quantgraph import circuits

    return circuits


def one_iteration(window, threshold):
    """Oracle then diffusion on the key register, for an ``IntegerQubo`` (arithmetic oracle)
    or a cost vector (lookup oracle); ``metadata["key_qubits"]`` the key register's size."""
    circuits = _circuits()
    from qiskit import QuantumCircuit

    arithmetic = isinstance(window, circuits.IntegerQubo)
    oracle = circuits.arithmetic_oracle(window, threshold) if arithmetic else circuits.lookup_oracle(window, threshold)
    n = window.n_bits if arithmetic else oracle.num_qubits
    qc = QuantumCircuit(oracle.num_qubits)
    qc.compose(oracle, range(oracle.num_qubits), inplace=True)
    qc.compose(circuits.diffusion(n), range(n), inplace=True)
    qc.metadata = {"key_qubits": n}
    return qc


def window_circuit(config: dict):
    """The iteration of one cell: ``(circuit, window, threshold)``, ``window`` the ``IntegerQubo``
    (double integrator) or the cost vector (cart pole) its oracle marks below ``threshold``."""
    circuits = _circuits()
    M, n_c = config["M"], config["N_c"]
    if config["oracle"] == "arithmetic":
        from quantgraph.window.qubo import window_qubo

        problem = double_integrator_problem(bits=M)
        window = circuits.to_integer(window_qubo(problem, problem.x0, 0, n_c), max_coefficient=2**6)
        threshold = int(np.median(window.costs()))
    else:
        from quantgraph.window.rollout import window_costs

        cp = cart_pole_problem(bits=2)
        problem = TrajectoryProblem(cp.system, cp.cost, cp.grid, cp.horizon, cp.x0).with_bits(M)  # no state box
        window = np.asarray(window_costs(problem, problem.x0, 0, n_c))
        threshold = float(np.median(window))
    return one_iteration(window, threshold), window, threshold


def _evaluate(config: dict, seeds: list) -> list[dict]:
    res = _circuits().resources(window_circuit(config)[0])
    return [res for _ in seeds]


FIELDS = {"qubits": "int", "key_qubits": "int", "value_qubits": "int", "depth": "int", "two_qubit_gates": "int"}


def fits(rows: list) -> list[str]:
    """The growth in ``N_c``: a log–log slope per ``M`` (arithmetic), ``log2(gates)`` against ``n`` (lookup)."""
    lines = []
    for M in sorted({r["M"] for r in rows if r["oracle"] == "arithmetic"}):
        sel = [r for r in rows if r["oracle"] == "arithmetic" and r["M"] == M]
        k = np.polyfit(np.log([r["N_c"] for r in sel]), np.log([r["two_qubit_gates"] for r in sel]), 1)[0]
        lines.append(f"double integrator, arithmetic oracle, M={M}: two-qubit gates ∝ N_c^{k:.2f}")
    sel = [r for r in rows if r["oracle"] == "lookup" and r["two_qubit_gates"] > 0]
    a = np.polyfit([r["key_qubits"] for r in sel], np.log2([r["two_qubit_gates"] for r in sel]), 1)[0]
    lines.append(f"cart pole, lookup oracle: two-qubit gates ∝ 2^({a:.2f}·n), n = M·N_c key qubits")
    return lines


def _summarize(rows: list) -> dict:
    table = [{"problem": c["problem"], "oracle": c["oracle"], "M": c["M"], "N_c": c["N_c"], **r} for c, r in rows]
    return {"rows": table, "fits": fits(table), "conclusion": HEADLINE}


def _table(summary: dict) -> str:
    table = ["| problem | oracle | M | N_c | key qubits | value qubits | depth | two-qubit gates |",
             "|---|---|---|---|---|---|---|---|"]
    table += [f"| {r['problem']} | {r['oracle']} | {r['M']} | {r['N_c']} | {r['key_qubits']} | "
              f"{r['value_qubits']} | {r['depth']} | {r['two_qubit_gates']} |" for r in summary["rows"]]
    return "\n".join(table) + "\n\n" + "\n".join(f"- {line}" for line in summary["fits"])


def _figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import plot_resources

    return plot_resources(summary, path)


STUDY = Study("resources", _grid, _evaluate, _summarize, lambda config, n: 2**28, _table, _figure,
              lambda cell: FIELDS, batch=1)
