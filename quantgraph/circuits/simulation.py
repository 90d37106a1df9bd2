"""Ideal gate-level runs on Aer's statevector simulator, and the agreement suite with the JAX engines."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quantgraph.circuits.integer import IntegerQubo, to_integer, value_register_width
from quantgraph.circuits.oracles import grover_iteration

MAX_SIMULATED_QUBITS = 26


class Simulation(NamedTuple):
    """Aer result: ``probabilities`` over the key register ``(2**n,)``;
    ``ancilla_mass`` the probability of any nonzero value/ancilla state;
    ``counts`` ``(2**n,)`` when shots were asked for."""

    probabilities: np.ndarray
    ancilla_mass: float
    counts: np.ndarray | None


def simulate(circuit, shots: int | None = None, seed: int | None = None) -> Simulation:
    """Run on ``AerSimulator`` (statevector); exact probabilities, and shots if asked."""
    from qiskit import transpile
    from qiskit_aer import AerSimulator

    total = circuit.num_qubits
    if total > MAX_SIMULATED_QUBITS:
        raise ValueError(f"the circuit has {total} qubits; the statevector simulator here holds at most "
                         f"{MAX_SIMULATED_QUBITS} ({2**MAX_SIMULATED_QUBITS * 16 / 2**30:.0f} GiB)")
    n = (circuit.metadata or {}).get("key_qubits", total)
    sim = AerSimulator(method="statevector", seed_simulator=seed)
    qc = circuit.copy()
    qc.save_statevector()
    compiled = transpile(qc, sim, optimization_level=0)
    state = np.asarray(sim.run(compiled).result().get_statevector())
    probs = np.abs(state.reshape(2 ** (total - n), 2**n)) ** 2
    key = probs.sum(axis=0)
    ancilla_mass = float(probs[1:].sum())
    counts = None
    if shots is not None:
        measured = circuit.copy()
        measured.measure_all()
        compiled = transpile(measured, sim, optimization_level=0)
        raw = sim.run(compiled, shots=shots).result().get_counts()
        counts = np.zeros(2**n, dtype=np.int64)
        for bitstring, count in raw.items():
            counts[int(bitstring.replace(" ", ""), 2) & (2**n - 1)] += count
    return Simulation(key, ancilla_mass, counts)


def simulate_rotations(window, threshold, max_rotations: int, value_qubits: int | None = None,
                       oracle: str = "phase") -> np.ndarray:
    """Key-register distributions after ``r = 0 … max_rotations`` iterations from one Aer run
    (a labelled statevector is saved after each iteration); returns ``(R + 1, 2**n)`` and
    raises if any value/ancilla qubit is left nonzero (``> 1e-9`` probability).
    ``oracle``: as in ``grover_circuit``."""
    from qiskit import QuantumCircuit, transpile
    from qiskit_aer import AerSimulator

    iteration = grover_iteration(window, threshold, value_qubits, oracle)
    n = iteration.metadata["key_qubits"]
    total = iteration.num_qubits
    if total > MAX_SIMULATED_QUBITS:
        raise ValueError(f"the circuit has {total} qubits; the statevector simulator here holds at most "
                         f"{MAX_SIMULATED_QUBITS}")
    sim = AerSimulator(method="statevector")
    iteration = transpile(iteration, sim, optimization_level=0)  # decompose the oracle once
    qc = QuantumCircuit(total)
    qc.h(range(n))
    qc.save_statevector(label="r0")
    for r in range(1, max_rotations + 1):
        qc.compose(iteration, range(total), inplace=True)
        qc.save_statevector(label=f"r{r}")
    data = sim.run(transpile(qc, sim, optimization_level=0)).result().data(0)
    out = np.empty((max_rotations + 1, 2**n))
    for r in range(max_rotations + 1):
        probs = np.abs(np.asarray(data[f"r{r}"]).reshape(2 ** (total - n), 2**n)) ** 2
        leaked = float(probs[1:].sum())
        if leaked > 1e-9:
            raise RuntimeError(f"after {r} iterations {leaked:.3g} probability sits on nonzero value "
                               "qubits: the oracle did not uncompute")
        out[r] = probs[0]
    return out


def verify_instances(max_qubits: int = 16, seed: int = 0):
    """The gate-level agreement suite behind ``quantgraph verify``.

    Instances: random integer QUBOs (2–6 variables), integer-scaled
    double-integrator windows (``M = 2``, ``N_c = 1, 2``) with the arithmetic
    oracle, and cart-pole windows (``M = 2``, ``N_c = 2``) with the lookup oracle;
    each at thresholds below the minimum, at the median and above the maximum,
    for every ``r ≤ ⌊π/4·√N⌋``.  Yields one dict per instance with the largest
    ``|p_Aer − p_JAX|`` over both JAX engines, and whether it is ≤ 1e-9.
    """
    import time

    from quantgraph.search import grover
    from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
    from quantgraph.window.qubo import make_qubo, window_qubo
    from quantgraph.window.rollout import window_costs

    rng = np.random.default_rng(seed)
    cases = []
    for n in range(2, 7):
        Q = rng.integers(-6, 7, size=(n, n)).astype(float)
        qubo = make_qubo(np.triu(Q, 1), rng.integers(-6, 7, size=n).astype(float), 0.0)
        cases.append((f"random integer QUBO, {n} variables", to_integer(qubo, scale=1.0)))
    di = double_integrator_problem(bits=2)
    for n_c in (1, 2):
        cases.append((f"double integrator window t=0, M=2, N_c={n_c} (integer-scaled)",
                      to_integer(window_qubo(di, di.x0, 0, n_c), max_coefficient=2**5)))
    cp = cart_pole_problem(bits=2)
    free = type(cp)(cp.system, cp.cost, cp.grid, cp.horizon, cp.x0)
    for t in (0, 58):
        cases.append((f"cart pole window t={t}, M=2, N_c=2 (lookup oracle)",
                      np.asarray(window_costs(free, free.x0, t, 2))))
    for name, window in cases:
        costs = window.costs().astype(float) if isinstance(window, IntegerQubo) else window
        finite = np.unique(costs[np.isfinite(costs)])
        if isinstance(window, IntegerQubo):
            taus = [int(finite[0]) - 1, int(np.median(finite)), int(finite[-1]) + 1]
            qubits = window.n_bits + max(value_register_width(window, tau) for tau in taus)
        else:
            taus = [finite[0] - 1, float(np.median(finite)), finite[-1] + 1]
            qubits = int(math.log2(costs.size))
        if qubits > max_qubits:
            continue
        start, worst = time.perf_counter(), 0.0
        r_max = int(math.pi / 4 * math.sqrt(costs.size))
        for tau in taus:
            aer = simulate_rotations(window, tau, r_max)
            for r in range(r_max + 1):
                for engine in ("analytic", "statevector"):
                    jax_p = np.asarray(grover.outcome_probabilities(costs, tau, r, engine))
                    worst = max(worst, float(np.max(np.abs(aer[r] - jax_p))))
        yield {"instance": name, "qubits": qubits, "max_abs_dp": worst, "passed": worst <= 1e-9,
               "seconds": time.perf_counter() - start}
