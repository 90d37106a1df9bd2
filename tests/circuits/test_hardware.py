"""Device-aware resources (``circuits.resources(circuit, target)``) and device-sampled distributions
(``circuits.device_source``) on fake IBM backends.

Truth: the closed-form Grover distribution (``sin²((2r+1)θ)`` over the marked set), a hand-built ``Target``
whose durations and errors give the expected duration and success probability by hand, and binomial
tolerances for sampled counts.  FakeTorino (133 qubits) for layout and routing, FakeManilaV2 (5
qubits: a noise model built in well under a second) for sampling.
"""

import math
import time

import jax
import numpy as np
import pytest
from qiskit import QuantumCircuit
from qiskit.circuit import Measure
from qiskit.circuit.library import CXGate, HGate, XGate
from qiskit.providers import QubitProperties
from qiskit.transpiler import CouplingMap, InstructionProperties, Target
from qiskit_aer import AerSimulator
from qiskit_ibm_runtime.fake_provider import FakeManilaV2, FakeTorino

import quantgraph as qg
from quantgraph import circuits as C
from quantgraph.circuits.resources import compile_for
from quantgraph.search.engines import LazyTabulated

DEVICE_KEYS = {"qubits", "key_qubits", "value_qubits", "target", "optimization_level", "physical_qubits", "depth",
               "two_qubit_gates", "two_qubit_depth", "duration_s", "success_probability", "idle_fidelity", "missing"}


@pytest.fixture(scope="module")
def torino():
    return FakeTorino()


@pytest.fixture(scope="module")
def manila():
    return FakeManilaV2()


def _window():
    """16 distinct costs and a threshold marking the 2 cheapest strings (``sin²θ = 1/8``: the marked
    mass is 0.78 after one iteration, 0.95 after two)."""
    costs = np.random.default_rng(0).permutation(16) + 0.5
    return costs, 2.0


def _closed_form(costs, tau, r):
    """Grover's distribution after ``r`` iterations: ``sin²((2r+1)θ)`` spread over the ``M`` marked
    strings, ``cos²((2r+1)θ)`` over the rest, ``sin²θ = M/N``."""
    marked = costs < tau
    theta = math.asin(math.sqrt(marked.mean()))
    hit = math.sin((2 * r + 1) * theta) ** 2
    return np.where(marked, hit / max(marked.sum(), 1), (1 - hit) / max((~marked).sum(), 1))


def test_two_qubit_gates_grow_with_the_window_on_a_device(torino):
    """Lookup windows of 2, 3, 4 key qubits, one iteration, on FakeTorino: more two-qubit gates, deeper,
    longer and less likely to succeed with each bit; every metric priced; no target keeps the old keys."""
    rows = [C.resources(C.grover_circuit(np.arange(2.0**n), 1.5, 1), torino) for n in (2, 3, 4)]
    for row in rows:
        assert set(row) == DEVICE_KEYS and row["missing"] == {} and row["target"] == "fake_torino"
        assert row["physical_qubits"] >= row["qubits"] and 0 < row["success_probability"] < 1
        assert 0 < row["idle_fidelity"] < 1 and row["two_qubit_depth"] <= row["two_qubit_gates"]
    for small, large in zip(rows, rows[1:]):
        for metric in ("two_qubit_gates", "two_qubit_depth", "duration_s"):
            assert large[metric] > small[metric], metric
        assert large["success_probability"] < small["success_probability"]
    basis = C.resources(C.grover_circuit(np.arange(4.0), 1.5, 1))
    assert set(basis) == {"qubits", "key_qubits", "value_qubits", "depth", "two_qubit_gates", "basis",
                          "optimization_level"}


@pytest.mark.parametrize("level", [1, 3])
def test_the_compiled_circuit_keeps_the_ideal_distribution(torino, level):
    """The circuit compiled for FakeTorino, simulated without noise on the physical qubits its final layout
    puts the key register on, gives the closed-form Grover distribution to 1e-9."""
    costs, tau = _window()
    for r in (1, 2):
        compiled = compile_for(C.grover_circuit(costs, tau, r), torino, level)
        final = compiled.layout.final_index_layout()
        compiled.save_probabilities([final[j] for j in range(4)])
        p = AerSimulator(method="statevector").run(compiled).result().data(0)["probabilities"]
        np.testing.assert_allclose(p, _closed_form(costs, tau, r), rtol=0, atol=1e-9)


def _line_target(durations=True, errors=True, coherence=True):
    """3 qubits on a line; h 30 ns (ε 1e-3), x 20 ns (ε 2e-3), cx 200 ns (ε 1e-2), measure 1 µs (ε 3e-2);
    T1 100 µs, T2 80 µs.  Leaving out durations or errors leaves ``None`` in their place."""
    qp = [QubitProperties(t1=100e-6, t2=80e-6) for _ in range(3)] if coherence else None
    target = Target(description="line3", num_qubits=3, qubit_properties=qp)
    props = lambda d, e: InstructionProperties(duration=d if durations else None, error=e if errors else None)  # noqa
    edges = [(0, 1), (1, 0), (1, 2), (2, 1)]
    target.add_instruction(HGate(), {(q,): props(30e-9, 1e-3) for q in range(3)})
    target.add_instruction(XGate(), {(q,): props(20e-9, 2e-3) for q in range(3)})
    target.add_instruction(CXGate(), {e: props(200e-9, 1e-2) for e in edges})
    target.add_instruction(Measure(), {(q,): props(1e-6, 3e-2) for q in range(3)})
    return target


SUCCESS = (1 - 1e-3) * (1 - 2e-3) * (1 - 1e-2)**2 * (1 - 3e-2)**3   # h, x, 2 cx, 3 measurements


def _chain():
    """h(0), x(2), cx(0,1), cx(1,2), measured: the critical path is h → cx → cx → measure."""
    qc = QuantumCircuit(3)
    qc.h(0)
    qc.x(2)
    qc.cx(0, 1)
    qc.cx(1, 2)
    qc.measure_all()
    return qc


def test_a_hand_built_target_gives_the_exact_duration_and_success_probability():
    """Duration = the critical path h + 2·cx + measure (not the sum of every duration); success =
    Π(1 − ε) over the 7 instructions; idle fidelity = Π_q (3 + e^{−t/T1} + 2e^{−t/T2})/6, t = D − busy_q."""
    row = C.resources(_chain(), _line_target())
    D = 30e-9 + 2 * 200e-9 + 1e-6
    assert row["duration_s"] == pytest.approx(D, rel=1e-12)
    assert row["success_probability"] == pytest.approx(SUCCESS, rel=1e-12)
    busy = [30e-9 + 200e-9 + 1e-6, 400e-9 + 1e-6, 20e-9 + 200e-9 + 1e-6]
    fid = lambda t: (3 + math.exp(-t / 100e-6) + 2 * math.exp(-t / 80e-6)) / 6  # noqa: E731
    assert row["idle_fidelity"] == pytest.approx(math.prod(fid(D - b) for b in busy), rel=1e-12)
    assert (row["target"], row["physical_qubits"], row["two_qubit_gates"], row["two_qubit_depth"]) == ("line3", 3, 2, 2)
    assert row["missing"] == {}


def test_a_target_without_durations_or_errors_reports_what_it_can():
    """Missing calibrations: the metric is None and ``missing`` says which and why; the counts stay."""
    no_durations = C.resources(_chain(), _line_target(durations=False))
    assert no_durations["duration_s"] is None and no_durations["idle_fidelity"] is None
    assert "no duration for" in no_durations["missing"]["duration_s"]
    assert "needs duration_s" in no_durations["missing"]["idle_fidelity"]
    assert no_durations["success_probability"] == pytest.approx(SUCCESS, rel=1e-12)
    no_errors = C.resources(_chain(), _line_target(errors=False, coherence=False))
    assert no_errors["success_probability"] is None and "no error for" in no_errors["missing"]["success_probability"]
    assert no_errors["duration_s"] == pytest.approx(1.43e-6) and "T1/T2" in no_errors["missing"]["idle_fidelity"]
    bare = Target.from_configuration(["h", "x", "cx", "measure"], num_qubits=3,
                                     coupling_map=CouplingMap([(0, 1), (1, 0), (1, 2), (2, 1)]))
    row = C.resources(_chain(), bare)
    assert set(row["missing"]) == {"duration_s", "success_probability", "idle_fidelity"}
    assert row["two_qubit_gates"] == 2 and row["duration_s"] is row["success_probability"] is None


def test_bad_targets(manila):
    six = C.grover_circuit(np.arange(64.0), 1.5, 0)
    with pytest.raises(ValueError, match="needs 6 qubits but the target 'fake_manila' has only 5"):
        C.resources(six, manila)
    with pytest.raises(TypeError, match="target must be a qiskit Target, a qiskit BackendV2"):
        C.resources(six, "fake_torino")
    with pytest.raises(TypeError, match="pass the gate basis as basis="):
        C.resources(six, ["cx", "rz"])
    with pytest.raises(ValueError, match="not both"):
        C.resources(six, manila, basis=["cx"])
    with pytest.raises(TypeError, match="optimization_level must be an integer"):
        C.resources(six, manila, optimization_level=(1, 3))


def _total_variation(p, q):
    return 0.5 * float(np.abs(np.asarray(p) - np.asarray(q)).sum())


def test_grover_min_on_a_fake_backends_noise(manila):
    """A 4-bit GroverMin through LazyTabulated(device_source(FakeManilaV2, 128 shots)): a valid string in
    seconds; the sampled distribution after one iteration is far from the ideal one (the device's noise)."""
    costs, tau = _window()
    cache = C.DeviceCache()
    source = C.device_source(manila, shots=128, seed=5, cache=cache)
    start = time.perf_counter()
    config = qg.GasConfig(engine=LazyTabulated(source, max_bits=4))
    result = qg.grover_min(costs, jax.random.key(3), threshold=3.0, config=config)
    assert 0 <= int(result.index) < 16 and float(result.cost) == costs[int(result.index)]
    assert cache.jobs == len(cache) >= 1 and cache.shots == 128 * cache.jobs
    assert time.perf_counter() - start < 60
    p = source(costs, tau, 1)
    assert np.all(p * 128 == np.round(p * 128)) and p.sum() == pytest.approx(1.0)
    assert _total_variation(p, _closed_form(costs, tau, 1)) > 0.2
    assert source.describe() == {"source": "device", "sampler": "qiskit_ibm_runtime.SamplerV2",
                                 "backend": "fake_manila", "backend_type": "FakeManilaV2", "simulated": True,
                                 "shots": 128, "optimization_level": 1, "seed": 5, "reproducible": True}
    assert "fake_manila" in repr(source) and "SamplerV2" in repr(source)


def test_an_ideal_backend_samples_the_closed_form_reproducibly():
    """On a noiseless AerSimulator every sampled probability is within 5σ of the closed form; a threshold
    marking the same set is a lookup; the same seed in a fresh cache, visited in another order, repeats
    the counts; another noise model on the same-named backend is another memo entry."""
    costs, tau = _window()
    shots, cache = 4000, C.DeviceCache()
    source = C.device_source(AerSimulator(), shots=shots, seed=1, cache=cache)
    pairs = [(tau, r) for r in range(4)] + [(np.median(costs), 2)]
    sampled = [source(costs, t, r) for t, r in pairs]
    for (t, r), p_hat in zip(pairs, sampled):
        p = _closed_form(costs, t, r)
        assert np.all(np.abs(p_hat - p) <= 5 * np.sqrt(p * (1 - p) / shots) + 1e-12), (t, r)
    jobs = cache.jobs
    between = 1.7   # marks the same 2 strings as tau
    np.testing.assert_array_equal(source(costs, between, 2), sampled[2])
    assert cache.jobs == jobs == len(pairs)
    again = C.device_source(AerSimulator(), shots=shots, seed=1, cache=C.DeviceCache())
    for (t, r), p_hat in reversed(list(zip(pairs, sampled))):
        np.testing.assert_array_equal(again(costs, t, r), p_hat)
    noisy = C.device_source(AerSimulator(noise_model=C.depolarizing_noise(0.0, 0.2)), shots=shots, cache=cache)
    assert noisy != source and not noisy.describe()["reproducible"]
    assert _total_variation(noisy(costs, tau, 1), sampled[1]) > 0.05


def test_device_source_bad_input(manila):
    with pytest.raises(ValueError, match="shots must be >= 1, got 0"):
        C.device_source(manila, shots=0)
    with pytest.raises(TypeError, match="shots must be an integer, got 64.5"):
        C.device_source(manila, shots=64.5)
    with pytest.raises(TypeError, match="backend must be a qiskit BackendV2"):
        C.device_source(manila.target, shots=64)
    with pytest.raises(ValueError, match="a window of 6 key qubits needs 6 qubits but the target 'fake_manila'"):
        C.device_source(manila, shots=64)(np.arange(64.0), 1.5, 1)
    with pytest.raises(ValueError, match="rotations must be >= 0"):
        C.device_source(manila, shots=64)(np.arange(16.0), 1.5, -1)
