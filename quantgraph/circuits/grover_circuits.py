"""Gate-level Grover circuits (Qiskit ≥ 2.1, Aer): the circuits the JAX engines stand for.

* **Integer QUBO.**  ``to_integer`` scales ``L(b) = bᵀQb + qᵀb + c`` by ``s``
  and rounds: ``L̃(b) = Σ_{i<j} U_ij b_i b_j + Σ_j v_j b_j + w`` with integers
  ``U_ij = round(s (Q_ij + Q_ji))``, ``v_j = round(s (Q_jj + q_j))``, ``w = round(s c)``;
  it reports ``s``, the worst rounding error ``max_b |L̃(b)/s − L(b)|`` and
  whether the argmin set survives (by enumeration up to 24 bits; above that
  both are reported as unchecked: NaN and ``None``).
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
  ``grover_circuit`` prepares ``|u⟩`` and applies ``(D·O_τ)^r``.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from quantgraph._extras import require
from quantgraph.model.encoding import bits_from_index

for _module in ("qiskit", "qiskit_aer"):
    require(_module, "circuits", "quantgraph.circuits (the Qiskit/Aer verification)")

MAX_SIMULATED_QUBITS = 26


class IntegerQubo(NamedTuple):
    """``L̃(b) = Σ_{i<j} U_ij b_i b_j + vᵀb + w`` (integers) with ``L̃ ≈ s·L``."""

    U: np.ndarray
    v: np.ndarray
    w: int
    scale: float
    max_error: float            # NaN when not checked (more than 24 bits)
    argmin_preserved: bool | None   # None when not checked

    @property
    def n_bits(self) -> int:
        return self.v.shape[0]

    def costs(self) -> np.ndarray:
        """Every string's integer cost (exact integer arithmetic)."""
        bits = _every_string(self.n_bits)
        return np.einsum("si,ij,sj->s", bits, self.U, bits) + bits @ self.v + self.w

    def bounds(self) -> tuple[int, int]:
        """Lower and upper bounds of ``L̃`` from the signs of its coefficients."""
        coeffs = np.concatenate([self.U[np.triu_indices(self.n_bits, 1)], self.v])
        return int(self.w + coeffs[coeffs < 0].sum()), int(self.w + coeffs[coeffs > 0].sum())


def _every_string(n: int) -> np.ndarray:
    """``(2**n, n)`` int64 bits of every string (``model.encoding``'s decoding)."""
    return np.asarray(bits_from_index(np.arange(2**n), n), dtype=np.int64)


def to_integer(qubo, scale: float | None = None, max_coefficient: int = 2**8) -> IntegerQubo:
    """Scale and round a real QUBO to integers.

    Args:
      qubo: a ``quantgraph.Qubo`` (or ``(Q, q, c)``).
      scale: ``s``; ``None`` picks ``max_coefficient / max |coefficient|``.
      max_coefficient: the largest integer coefficient when ``scale`` is ``None``.
    """
    Q, q, c = (np.asarray(x, dtype=np.float64) for x in qubo)
    n = q.shape[0]
    pair = np.triu(Q + Q.T, 1)
    lin = q + np.diag(Q)
    if scale is None:
        biggest = max(np.abs(pair).max(initial=0.0), np.abs(lin).max(initial=0.0))
        scale = max_coefficient / biggest if biggest > 0 else 1.0
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a finite number > 0, got {scale}")
    U = np.rint(scale * pair).astype(np.int64)
    v = np.rint(scale * lin).astype(np.int64)
    w = int(np.rint(scale * c))
    result = IntegerQubo(U, v, w, float(scale), math.nan, None)
    if n <= 24:
        bits = _every_string(n)
        exact = np.einsum("si,ij,sj->s", bits, Q, bits) + bits @ q + c
        rounded = result.costs()
        error = float(np.max(np.abs(rounded / scale - exact)))
        preserved = set(np.flatnonzero(rounded == rounded.min())) <= set(
            np.flatnonzero(np.isclose(exact, exact.min(), rtol=0, atol=error + 1e-12)))
        result = result._replace(max_error=error, argmin_preserved=bool(preserved))
    return result


def value_register_width(qubo: IntegerQubo, threshold: int) -> int:
    """Qubits that hold every ``L̃(b) − τ`` in two's complement without wrapping."""
    low, high = qubo.bounds()
    low, high = low - threshold, high - threshold
    width = 1
    while not (-(2 ** (width - 1)) <= low and high <= 2 ** (width - 1) - 1):
        width += 1
    return width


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


def grover_circuit(window, threshold, rotations: int, value_qubits: int | None = None):
    """``(D·O_τ)^r |u⟩`` for an ``IntegerQubo`` (arithmetic oracle) or a cost vector (lookup).

    Key qubits ``0 … n−1`` hold the string index (qubit ``j`` = bit ``j``); the
    arithmetic oracle adds ``m`` value qubits after them.
    """
    from qiskit import QuantumCircuit

    if isinstance(rotations, bool) or not isinstance(rotations, (int, np.integer)) or rotations < 0:
        raise ValueError(f"rotations must be an integer >= 0, got {rotations!r}")
    if isinstance(window, IntegerQubo):
        oracle = arithmetic_oracle(window, threshold, value_qubits)
        n = window.n_bits
    elif hasattr(window, "Q") and hasattr(window, "q"):
        raise TypeError("a real Qubo must be made integer first: grover_circuit(to_integer(qubo), ...)")
    else:
        oracle = lookup_oracle(window, threshold)
        n = oracle.num_qubits
    qc = QuantumCircuit(oracle.num_qubits)
    qc.h(range(n))
    for _ in range(int(rotations)):
        qc.compose(oracle, range(oracle.num_qubits), inplace=True)
        qc.compose(diffusion(n), range(n), inplace=True)
    qc.metadata = {"key_qubits": n}
    return qc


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


def resources(circuit, basis=("cx", "rz", "sx", "x"), optimization_level: int = 1) -> dict:
    """Qubits, depth and two-qubit gates after transpiling to ``basis``."""
    from qiskit import transpile

    compiled = transpile(circuit, basis_gates=list(basis), optimization_level=optimization_level,
                         seed_transpiler=0)
    ops = compiled.count_ops()
    n = (circuit.metadata or {}).get("key_qubits", circuit.num_qubits)
    two_qubit = sum(count for name, count in ops.items() if name in ("cx", "cz", "ecr", "swap"))
    return {"qubits": circuit.num_qubits, "key_qubits": n, "value_qubits": circuit.num_qubits - n,
            "depth": compiled.depth(), "two_qubit_gates": int(two_qubit), "basis": list(basis),
            "optimization_level": optimization_level}


def simulate_rotations(window, threshold, max_rotations: int, value_qubits: int | None = None) -> np.ndarray:
    """Key-register distributions after ``r = 0 … max_rotations`` iterations from one Aer run
    (a labelled statevector is saved after each iteration); returns ``(R + 1, 2**n)`` and
    raises if any value/ancilla qubit is left nonzero (``> 1e-9`` probability)."""
    from qiskit import QuantumCircuit, transpile
    from qiskit_aer import AerSimulator

    base = grover_circuit(window, threshold, 1, value_qubits)
    n = base.metadata["key_qubits"]
    total = base.num_qubits
    if total > MAX_SIMULATED_QUBITS:
        raise ValueError(f"the circuit has {total} qubits; the statevector simulator here holds at most "
                         f"{MAX_SIMULATED_QUBITS}")
    oracle = (arithmetic_oracle(window, threshold, value_qubits) if isinstance(window, IntegerQubo)
              else lookup_oracle(window, threshold))
    sim = AerSimulator(method="statevector")
    iteration = QuantumCircuit(total)
    iteration.compose(oracle, range(total), inplace=True)
    iteration.compose(diffusion(n), range(n), inplace=True)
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


def depolarizing_noise(one_qubit: float, two_qubit: float):
    """Aer noise model: depolarizing errors after every 1-qubit (``sx, x, rz``) and
    2-qubit (``cx``) gate, with the given probabilities."""
    from qiskit_aer.noise import NoiseModel, depolarizing_error

    for name, p in (("one_qubit", one_qubit), ("two_qubit", two_qubit)):
        if not (0 <= p <= 1):
            raise ValueError(f"{name} must be a probability in [0, 1], got {p}")
    model = NoiseModel(basis_gates=["cx", "rz", "sx", "x"])
    if one_qubit > 0:
        model.add_all_qubit_quantum_error(depolarizing_error(one_qubit, 1), ["sx", "x", "rz"])
    if two_qubit > 0:
        model.add_all_qubit_quantum_error(depolarizing_error(two_qubit, 2), ["cx"])
    return model


def tabulate(window, costs, start_threshold=np.inf, noise_model=None, optimization_level: int = 1):
    """Outcome distributions of ``grover_circuit(window, τ, r)`` on Aer's density-matrix
    simulator for every threshold GroverMin can reach from ``start_threshold`` and every
    ``r < ⌈√N⌉``: a ``grover.Tabulated`` for ``GasConfig(engine="tabulated")``.

    Circuits are transpiled to ``cx, rz, sx, x`` so that the noise model acts on every gate.
    """
    import jax.numpy as jnp
    from qiskit import QuantumCircuit, transpile
    from qiskit_aer import AerSimulator

    from quantgraph.search.grover import Tabulated

    costs = np.asarray(costs, dtype=np.float64)
    N = costs.size
    R = int(math.ceil(math.sqrt(N)))
    values = np.unique(np.concatenate([costs[np.isfinite(costs)], [start_threshold, np.inf]]))
    sim = AerSimulator(method="density_matrix", noise_model=noise_model)
    probs = np.empty((values.size, R, N))
    for k, tau in enumerate(values):
        arithmetic = isinstance(window, IntegerQubo)
        level = int(min(tau, window.bounds()[1] + 1)) if arithmetic else tau
        oracle = arithmetic_oracle(window, level) if arithmetic else lookup_oracle(window, tau)
        n = window.n_bits if arithmetic else oracle.num_qubits
        total = oracle.num_qubits
        iteration = QuantumCircuit(total)
        iteration.compose(oracle, range(total), inplace=True)
        iteration.compose(diffusion(n), range(n), inplace=True)
        iteration = transpile(iteration, basis_gates=["cx", "rz", "sx", "x"],
                              optimization_level=optimization_level, seed_transpiler=0)
        prep = QuantumCircuit(total)
        prep.h(range(n))
        qc = transpile(prep, basis_gates=["cx", "rz", "sx", "x"], optimization_level=0)
        for r in range(R):
            if r:
                qc.compose(iteration, range(total), inplace=True)
            qc.save_probabilities(list(range(n)), label=f"r{r}")
        data = sim.run(qc).result().data(0)
        for r in range(R):
            probs[k, r] = np.asarray(data[f"r{r}"])
    return Tabulated(jnp.asarray(costs), jnp.asarray(values), jnp.asarray(probs))


def table_source(noise_model=None, optimization_level: int = 1):
    """A ``source`` for ``search.engines.Tabulated``: each window's costs → ``tabulate``
    on the lookup oracle of those costs under ``noise_model`` (Aer, density matrix), so
    ``solve``'s closed loop samples gate-level outcomes.  Use ``Tabulated(source=...,
    max_bits=n)`` with small windows: each table simulates every threshold and ``r``."""
    return functools.partial(_tabulate_window, noise_model=noise_model, optimization_level=optimization_level)


def _tabulate_window(costs, noise_model=None, optimization_level: int = 1):
    return tabulate(np.asarray(costs), costs, np.inf, noise_model, optimization_level)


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
