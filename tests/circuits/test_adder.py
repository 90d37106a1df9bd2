"""The adder oracle (``grover_circuit(..., oracle="adder")``): exact on Aer, exact on every basis
state, and its closed-form counts equal to qdk's count of the lowered circuit.

Truth: the closed form of Grover's distribution (numpy, here), an independent numpy simulation of
the reversible circuit on every basis state, ``qiskit.quantum_info.Operator`` and qdk's estimator.
"""

import math

import numpy as np
import pytest
from qiskit import QuantumCircuit, transpile
from qiskit.quantum_info import Operator

import quantgraph as qg
from quantgraph import circuits as C
from quantgraph.circuits.adder import _Layout

SIZES = [2, 3, 4, 5, 6, 7, 8, 2, 3]   # test_circuits' first random QUBOs (the same generator and seed)


def _random_integer_qubos(rng, max_bits=6):
    """test_circuits' QUBOs in order (those of more than ``max_bits`` variables drawn but skipped), as
    the ``IntegerQubo`` that ``to_integer(make_qubo(triu(Q, 1), q, c), scale=1)`` makes of them:
    ``U = triu(Q, 1)``, ``v = q``, ``w = c`` (built directly: no enumeration, no JAX)."""
    for n in SIZES:
        Q = rng.integers(-6, 7, size=(n, n))
        q = rng.integers(-6, 7, size=n)
        c = int(rng.integers(-3, 4))
        if n <= max_bits:
            yield C.IntegerQubo(np.triu(Q, 1), q, c, 1.0, 0.0, None)


def _costs(iq):
    """Every string's integer cost, in numpy (string ``s`` has bit ``j`` = ``(s >> j) & 1``)."""
    bits = (np.arange(2**iq.n_bits)[:, None] >> np.arange(iq.n_bits)) & 1
    return np.einsum("si,ij,sj->s", bits, iq.U, bits) + bits @ iq.v + iq.w


def _thresholds(costs):
    s = np.unique(costs)
    return [int(s[0]) - 1, int(s[min(1, len(s) - 1)]), int(s[len(s) // 2]), int(s[-1]) + 1]


def _closed_form(costs, tau, r):
    """Grover's distribution after ``r`` iterations: ``sin²((2r+1)θ)`` spread over the ``t`` marked strings."""
    N, marked = costs.size, costs < tau
    t = int(marked.sum())
    theta = math.asin(math.sqrt(t / N))
    return np.where(marked, math.sin((2 * r + 1) * theta) ** 2 / max(t, 1),
                    math.cos((2 * r + 1) * theta) ** 2 / max(N - t, 1))


def _basis_action(circuit, n):
    """Each key basis state ``|b⟩|0⟩`` through a circuit of X/CX/CCX/Z: ``(final bits (q, 2^n), phase (2^n,))``."""
    bits = np.zeros((circuit.num_qubits, 2**n), dtype=bool)
    bits[:n] = (np.arange(2**n)[None, :] >> np.arange(n)[:, None]) & 1
    phase = np.ones(2**n)
    index = {qubit: i for i, qubit in enumerate(circuit.qubits)}
    for inst in circuit.data:
        q = [index[b] for b in inst.qubits]
        name = inst.operation.name
        if name == "x":
            bits[q[0]] ^= True
        elif name == "cx":
            bits[q[1]] ^= bits[q[0]]
        elif name == "ccx":
            bits[q[2]] ^= bits[q[0]] & bits[q[1]]
        elif name == "z":
            phase[bits[q[0]]] *= -1
        else:
            raise AssertionError(f"unexpected gate {name}")
    return bits, phase


def test_adder_oracle_equals_the_closed_form_on_aer(rng):
    """Aer statevector, every ``r ≤ ⌊π/4·√N⌋``, within 1e-12 and no probability left on the ancillas
    (``simulate_rotations`` raises on a leak).  ``n + 2m`` qubits: the 2-variable QUBO at every
    threshold and the 3-variable one at its median (13 qubits) keep Aer fast and single-threaded;
    the basis-state test below covers every other instance, exactly."""
    qubos = list(_random_integer_qubos(rng, max_bits=3))           # 2, 3, 2, 3 variables
    for iq, which in ((qubos[0], slice(None)), (qubos[1], slice(2, 3))):
        costs = _costs(iq)
        r_max = int(math.pi / 4 * math.sqrt(costs.size))
        for tau in _thresholds(costs)[which]:
            aer = C.simulate_rotations(iq, tau, r_max, oracle="adder")
            for r in range(r_max + 1):
                assert np.max(np.abs(aer[r] - _closed_form(costs, tau, r))) <= 1e-12, (iq.n_bits, tau, r)
    iq = qubos[0]
    sim = C.simulate(C.grover_circuit(iq, _thresholds(_costs(iq))[2], 1, oracle="adder"))
    assert sim.ancilla_mass <= 1e-24


def test_adder_oracle_is_the_marked_phase_on_every_basis_state(rng):
    """On test_circuits' Aer instances (random QUBOs of 2 … 6 variables at four thresholds, the
    integer-scaled 6-bit double-integrator windows at two): ``O|b⟩|0⟩ = (−1)^[L̃(b) < τ] |b⟩|0⟩``
    for every ``b``, exactly (X, CX and CCX permute basis states; Z only signs them)."""
    cases = [(iq, _thresholds(_costs(iq))) for iq in _random_integer_qubos(rng)]
    problem = qg.double_integrator_problem(bits=3)                  # the 6-bit windows (24 qubits)
    for t, x in [(0, problem.x0), (6, np.array([0.6, 0.9]))]:
        iq = C.to_integer(qg.window_qubo(problem, x, t, 2), max_coefficient=2**6)
        cases.append((iq, _thresholds(_costs(iq))[1:3]))
    for iq, taus in cases:
        n, costs = iq.n_bits, _costs(iq)
        for tau in taus:
            final, phase = _basis_action(C.adder_oracle(iq, tau), n)
            assert not final[n:].any(), (n, tau)
            np.testing.assert_array_equal(final[:n], (np.arange(2**n)[None, :] >> np.arange(n)[:, None]) & 1)
            np.testing.assert_array_equal(phase, np.where(costs < tau, -1.0, 1.0))
    iq, taus = cases[3]                                               # a wider register than needed: the same
    for tau in taus:
        final, phase = _basis_action(C.adder_oracle(iq, tau, value_qubits=C.value_register_width(iq, tau) + 2), 5)
        assert not final[5:].any()
        np.testing.assert_array_equal(phase, np.where(_costs(iq) < tau, -1.0, 1.0))


def test_ladder_diffusion_is_the_diffusion_with_clean_ancillas():
    for n in range(1, 6):
        ancillas = max(0, n - 3)
        ladder = Operator(C.ladder_diffusion(n)).data
        block = ladder.reshape(2**ancillas, 2**n, 2**ancillas, 2**n)[:, :, 0, :]   # ancillas start at |0⟩
        want = Operator(C.diffusion(n)).data
        phase = np.vdot(want, block[0]) / np.vdot(want, want)           # the global phase
        assert abs(abs(phase) - 1) < 1e-12
        np.testing.assert_allclose(block[0], phase * want, atol=1e-12)
        np.testing.assert_allclose(block[1:], 0, atol=1e-12)            # and end at |0⟩


def _lowered(circuit):
    return transpile(circuit, basis_gates=["ccx", "cx", "rz", "h", "x"], optimization_level=0)


def test_adder_counts_equal_qdk_logical_counts(rng):
    """The closed form against qdk's logical counts of the circuit lowered to ``{ccx, cx, rz, h, x}``
    (``cczCount`` = Toffolis, no T gates or rotations, ``numQubits``), and CNOTs against the lowered
    circuit itself: one oracle call, one diffusion, one iteration."""
    from qdk.qiskit import estimate

    qubos = list(_random_integer_qubos(rng, max_bits=5))
    for iq in qubos[:4]:                                             # 2, 3, 4 and 5 variables
        tau = _thresholds(_costs(iq))[2]
        counts = C.adder_counts(iq, tau)
        layout = _Layout(iq.n_bits, C.value_register_width(iq, tau))
        parts = {"oracle": C.adder_oracle(iq, tau), "iteration": C.adder_iteration(iq, tau),
                 "diffusion": C.ladder_diffusion(iq.n_bits, layout.clean, layout.qubits)}
        for part, circuit in parts.items():
            want, lowered = getattr(counts, part), _lowered(circuit)
            assert lowered.count_ops().get("cx", 0) == want.cnots, part
            assert lowered.count_ops().get("ccx", 0) == want.toffolis, part
            assert want.t_count == 7 * want.toffolis and want.qubits == circuit.num_qubits == iq.n_bits + 2 * layout.m
            if iq.n_bits != 5:
                continue                  # qdk (0.5 s a call) on the largest: every gadget (ladder, pairs, carries)
            got = estimate(lowered, skip_transpilation=True)["logicalCounts"]
            assert (got["cczCount"], got["numQubits"], got["tCount"], got["rotationCount"], got["ccixCount"]) == (
                want.toffolis, want.qubits, 0, 0, 0), (part, got, want)
    # a wider value register than needed is honoured, and counted
    iq = qubos[0]
    tau = _thresholds(_costs(iq))[2]
    m = C.value_register_width(iq, tau) + 2
    wide = _lowered(C.adder_iteration(iq, tau, value_qubits=m)).count_ops()
    counts = C.adder_counts(iq, tau, value_qubits=m).iteration
    assert (wide["ccx"], wide["cx"], counts.qubits) == (counts.toffolis, counts.cnots, iq.n_bits + 2 * m)


def test_adder_counts_closed_form_and_monotone():
    """``T(k) = 2(m − 1 − t_k)`` per constant adder, ``2`` more per pair term, ``2n − 5`` in the
    diffusion; counts never fall as terms or variables are added."""
    def integer(U, v, w=0):                                           # no enumeration: the counts need none
        return C.IntegerQubo(np.triu(np.asarray(U, np.int64), 1), np.asarray(v, np.int64), int(w), 1.0,
                             math.nan, None)

    one = integer(np.zeros((1, 1)), [1])
    m = C.value_register_width(one, 0)                                # 0 … 1 → 2 bits
    assert m == 2 and C.adder_counts(one, 0).oracle.toffolis == 2 * 2 * (m - 1)
    # bits below the constant's lowest set bit are skipped: 4 = 0100 and 3 = 0011 on m = 4 bits
    low = integer(np.zeros((2, 2)), [4, 3])
    assert C.value_register_width(low, 0) == 4
    assert C.adder_counts(low, 0).oracle.toffolis == 2 * (2 * (4 - 1 - 2) + 2 * (4 - 1 - 0))
    # a constant whose lowest set bit is the sign bit (−8 ≡ 1000 on 4 bits) is one CNOT, no Toffoli
    sign = integer(np.zeros((1, 1)), [-8])
    assert C.value_register_width(sign, 0) == 4
    assert C.adder_counts(sign, 0).oracle[:2] == (0, 2)
    rng = np.random.default_rng(7)
    U, v = np.triu(rng.integers(1, 7, size=(6, 6)), 1), rng.integers(1, 7, size=6)
    previous = None
    for k in range(1, 22):                                            # terms switched on one by one
        mask = np.zeros(21, bool)
        mask[:k] = True
        lin, pair = mask[:6], mask[6:]
        Uk = np.zeros((6, 6), np.int64)
        Uk[np.triu_indices(6, 1)] = U[np.triu_indices(6, 1)] * pair
        iq = integer(Uk, v * lin)
        counts = C.adder_counts(iq, 0)
        if previous is not None:
            assert all(a >= b for a, b in zip(counts.iteration, previous.iteration))
            assert counts.oracle.toffolis > previous.oracle.toffolis or k <= 6
        previous = counts
    last = None
    for n in range(1, 9):                                             # variables added, one term each
        iq = integer(np.zeros((n, n)), np.ones(n))
        counts = C.adder_counts(iq, 0)
        assert counts.diffusion.toffolis == (2 * n - 5 if n >= 3 else 0)
        if last is not None:
            assert counts.iteration.toffolis > last.iteration.toffolis
            assert counts.iteration.qubits > last.iteration.qubits
        last = counts


def test_oracle_choice_in_grover_circuit():
    """``oracle="phase"`` (the default) is the circuit built from ``arithmetic_oracle`` and ``diffusion``
    as before, instruction for instruction; an unknown name, or the adder on a cost vector, is refused."""
    iq = C.IntegerQubo(np.array([[0, 2], [0, 0]]), np.array([-3, 1]), 1, 1.0, 0.0, None)
    reference = QuantumCircuit(2 + C.value_register_width(iq, 0))
    reference.h(range(2))
    for _ in range(2):
        reference.compose(C.arithmetic_oracle(iq, 0), inplace=True)
        reference.compose(C.diffusion(2), range(2), inplace=True)
    signature = lambda qc: [(i.operation.name, [qc.find_bit(b).index for b in i.qubits], i.operation.params)
                            for i in qc.data]
    for built in (C.grover_circuit(iq, 0, 2), C.grover_circuit(iq, 0, 2, oracle="phase")):
        assert signature(built) == signature(reference) and built.metadata == {"key_qubits": 2}
        assert _lowered(built) == _lowered(reference)
    adder = C.grover_circuit(iq, 0, 2, oracle="adder")
    assert adder.metadata == {"key_qubits": 2} and adder.num_qubits == 2 + 2 * C.value_register_width(iq, 0)
    with pytest.raises(ValueError, match=r"oracle must be one of \('phase', 'adder'\), got 'ripple'"):
        C.grover_circuit(iq, 0, 1, oracle="ripple")
    with pytest.raises(TypeError, match="adder oracle needs an IntegerQubo"):
        C.grover_circuit(np.arange(4.0), 1.5, 1, oracle="adder")
    with pytest.raises(TypeError, match="made integer first"):
        C.grover_circuit(qg.make_qubo(np.zeros((2, 2)), np.ones(2)), 0, 1, oracle="adder")
    with pytest.raises(ValueError, match="threshold must be an integer"):
        C.adder_oracle(iq, 0.5)
    with pytest.raises(ValueError, match="too small"):
        C.adder_oracle(iq, 0, value_qubits=2)
