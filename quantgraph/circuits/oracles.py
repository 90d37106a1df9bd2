"""Grover oracles and iterations on the key register (Qiskit circuits).

* **Arithmetic oracle** (Gilliam–Woerner–Gonciulea quantum dictionary, the
  paper's implicit oracle): ``QuadraticFormGate`` writes ``L̃(b) − τ`` into an
  ``m``-qubit value register in two's complement, ``Z`` on its sign qubit
  flips the phase of ``{L̃ < τ}``, and the inverse gate returns the register
  to zero.  ``m`` is sized from the bounds of ``L̃ − τ`` *including* ``τ``; a
  register too small would wrap around and flip the oracle's sign, so a
  manual width below that is refused.
* **Lookup oracle**: the diagonal ``±1`` phase of the marked set, for
  windows whose costs come from rollouts (as in the authors' cart-pole script).
* **Diffusion** ``D = 2|u⟩⟨u| − I`` (up to a global phase) on the key register;
  ``grover_circuit`` prepares ``|u⟩`` and applies ``(D·O_τ)^r``; ``oracle="adder"``
  takes the Toffoli-arithmetic oracle and ladder diffusion of ``circuits.adder`` instead.
"""

from __future__ import annotations

import math

import numpy as np

from quantgraph.circuits.adder import adder_iteration
from quantgraph.circuits.integer import IntegerQubo, value_register_width


def arithmetic_oracle(qubo: IntegerQubo, threshold: int, value_qubits: int | None = None):
    """Phase oracle ``(−1)^[L̃(b) < τ]`` on ``n`` key qubits plus ``m`` value qubits.

    The value register (qubits ``n … n+m−1``, sign last) is computed, its sign
    qubit phase-flipped, and uncomputed back to zero.
    """
    from qiskit import QuantumCircuit
    from qiskit.circuit.library import QuadraticFormGate

    if not isinstance(qubo, IntegerQubo):
        raise TypeError("the arithmetic oracle needs an IntegerQubo: call to_integer(qubo) first, "
                        f"got {type(qubo).__name__}")
    if isinstance(threshold, bool) or not float(threshold).is_integer():
        raise ValueError(f"threshold must be an integer for the arithmetic oracle, got {threshold!r}")
    threshold = int(threshold)
    need = value_register_width(qubo, threshold)
    if value_qubits is None:
        value_qubits = need
    elif value_qubits < need:
        raise ValueError(f"value_qubits={value_qubits} is too small: L(b) - threshold spans "
                         f"{[b - threshold for b in qubo.bounds()]}, which needs {need} qubits in two's "
                         "complement; fewer would wrap around and flip the oracle's sign")
    n = qubo.n_bits
    gate = QuadraticFormGate(num_result_qubits=value_qubits, quadratic=qubo.U.tolist(),
                             linear=qubo.v.tolist(), offset=qubo.w - threshold)
    qc = QuantumCircuit(n + value_qubits, name="O_arith")
    qc.append(gate, range(n + value_qubits))
    qc.z(n + value_qubits - 1)
    qc.append(gate.inverse(), range(n + value_qubits))
    return qc


def lookup_oracle(costs, threshold):
    """Phase oracle marking ``{s : costs[s] < τ}`` as one diagonal gate (rollout windows)."""
    from qiskit import QuantumCircuit
    from qiskit.circuit.library import DiagonalGate

    costs = np.asarray(costs, dtype=np.float64)
    n = int(round(math.log2(costs.size)))
    if costs.ndim != 1 or 2**n != costs.size or n < 1:
        raise ValueError(f"costs must be a 1-D array of 2**n entries, got shape {costs.shape}")
    if np.isnan(threshold) or np.any(np.isnan(costs)):
        raise ValueError("costs and threshold must not be NaN")
    qc = QuantumCircuit(n, name="O_lookup")
    qc.append(DiagonalGate(list(np.where(costs < threshold, -1.0, 1.0))), range(n))
    return qc


def diffusion(n: int):
    """``2|u⟩⟨u| − I`` on ``n`` qubits up to a global phase: ``H X (C^{n−1}Z) X H``."""
    from qiskit import QuantumCircuit

    qc = QuantumCircuit(n, name="D")
    qc.h(range(n))
    qc.x(range(n))
    if n == 1:
        qc.z(0)
    else:
        qc.h(n - 1)
        qc.mcx(list(range(n - 1)), n - 1)
        qc.h(n - 1)
    qc.x(range(n))
    qc.h(range(n))
    return qc


ORACLES = ("phase", "adder")


def grover_iteration(window, threshold, value_qubits: int | None = None, oracle: str = "phase"):
    """One Grover iteration ``D·O_τ`` (``metadata["key_qubits"] = n``).

    ``oracle="phase"``: the arithmetic oracle (an ``IntegerQubo``) or the lookup oracle (a cost
    vector), then ``diffusion``; ``"adder"``: ``adder.adder_oracle`` (Toffoli arithmetic, an
    ``IntegerQubo`` only), then the Toffoli-ladder diffusion on its clean ancillas.
    """
    from qiskit import QuantumCircuit

    if oracle not in ORACLES:
        raise ValueError(f"oracle must be one of {ORACLES}, got {oracle!r}")
    if hasattr(window, "Q") and hasattr(window, "q"):
        raise TypeError("a real Qubo must be made integer first: grover_circuit(to_integer(qubo), ...)")
    if oracle == "adder":
        iteration = adder_iteration(window, threshold, value_qubits)
        iteration.metadata = {"key_qubits": window.n_bits}
        return iteration
    if isinstance(window, IntegerQubo):
        oracle_circuit = arithmetic_oracle(window, threshold, value_qubits)
        n = window.n_bits
    else:
        oracle_circuit = lookup_oracle(window, threshold)
        n = oracle_circuit.num_qubits
    iteration = QuantumCircuit(oracle_circuit.num_qubits)
    iteration.compose(oracle_circuit, range(oracle_circuit.num_qubits), inplace=True)
    iteration.compose(diffusion(n), range(n), inplace=True)
    iteration.metadata = {"key_qubits": n}
    return iteration


def grover_circuit(window, threshold, rotations: int, value_qubits: int | None = None, oracle: str = "phase"):
    """``(D·O_τ)^r |u⟩`` for an ``IntegerQubo`` (arithmetic oracle) or a cost vector (lookup).

    Key qubits ``0 … n−1`` hold the string index (qubit ``j`` = bit ``j``); the
    arithmetic oracle adds ``m`` value qubits after them.  ``oracle="adder"`` (an
    ``IntegerQubo`` only) computes ``L̃ − τ`` with Toffoli arithmetic instead
    (``circuits.adder``: ``n + 2m`` qubits, closed-form counts in ``adder_counts``).
    """
    from qiskit import QuantumCircuit

    if isinstance(rotations, bool) or not isinstance(rotations, (int, np.integer)) or rotations < 0:
        raise ValueError(f"rotations must be an integer >= 0, got {rotations!r}")
    iteration = grover_iteration(window, threshold, value_qubits, oracle)
    n = iteration.metadata["key_qubits"]
    qc = QuantumCircuit(iteration.num_qubits)
    qc.h(range(n))
    for _ in range(int(rotations)):
        qc.compose(iteration, range(iteration.num_qubits), inplace=True)
    qc.metadata = {"key_qubits": n}
    return qc
