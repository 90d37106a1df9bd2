"""Gate level (Qiskit + Aer) against the JAX engines and the closed form."""

import functools
import math

import jax
import numpy as np
import pytest
from scipy.stats import chisquare

import quantgraph as qg
from quantgraph import circuits as C
from quantgraph.search import grover


SIZES = [2, 3, 4, 5, 6, 7, 8] + [2, 3, 4, 5, 6] * 4 + [3, 4, 5]   # 30 QUBOs, 2 … 8 variables


def _random_integer_qubos(rng, count=30):
    for i in range(count):
        n = SIZES[i % len(SIZES)]
        Q = rng.integers(-6, 7, size=(n, n)).astype(float)
        q = rng.integers(-6, 7, size=n).astype(float)
        yield qg.make_qubo(np.triu(Q, 1), q, float(rng.integers(-3, 4)))


def _thresholds(costs):
    """Below the minimum, just above it (one level marked), the median, above the maximum."""
    s = np.unique(costs)
    return [int(s[0]) - 1, int(s[min(1, len(s) - 1)]), int(s[len(s) // 2]), int(s[-1]) + 1]


@functools.partial(jax.jit, static_argnames="engine")
def _distributions(costs, thresholds, rotations, engine):
    """``outcome_probabilities`` at every threshold × rotation count, ``(τ, r, N)``: one compiled
    call per table size (eagerly, each ``r`` compiles a loop of its own)."""
    at = lambda tau: jax.vmap(lambda r: grover.outcome_probabilities(costs, tau, r, engine))(rotations)
    return jax.vmap(at)(thresholds)


def _check_agreement(window, costs, thresholds):
    N = costs.size
    r_max = int(math.pi / 4 * math.sqrt(N))
    rotations = np.arange(r_max + 1)
    jax_engines = {engine: np.asarray(_distributions(costs, np.asarray(thresholds, float), rotations, engine))
                   for engine in ("statevector", "analytic")}
    for k, tau in enumerate(thresholds):
        aer = C.simulate_rotations(window, tau, r_max)
        t = int(np.sum(costs < tau))
        for r in range(r_max + 1):
            for engine, probs in jax_engines.items():
                assert np.max(np.abs(aer[r] - probs[k, r])) <= 1e-9, (engine, tau, r)
            closed = math.sin((2 * r + 1) * math.asin(math.sqrt(t / N))) ** 2
            assert abs(aer[r][costs < tau].sum() - closed) <= 1e-9


def test_arithmetic_oracle_on_random_integer_qubos(rng):
    # every size 2 … 6, 2 and 3 twice (7 and 8 variables are test_shot_sampling's)
    for qubo in (q for q in _random_integer_qubos(rng, count=9) if q.n_bits <= 6):
        iq = C.to_integer(qubo, scale=1.0)
        assert iq.max_error == 0.0 and iq.argmin_preserved
        costs = iq.costs().astype(float)
        np.testing.assert_array_equal(costs, np.asarray(qg.all_costs(qubo)))
        thresholds = _thresholds(costs)
        _check_agreement(iq, costs, thresholds if qubo.n_bits <= 6 else thresholds[::3] + thresholds[2:3])


def test_shot_sampling_passes_chi_squared(rng):
    for i, qubo in enumerate(_random_integer_qubos(rng, count=30)):
        iq = C.to_integer(qubo, scale=1.0)
        costs = iq.costs().astype(float)
        tau = _thresholds(costs)[2]
        r = max(1, int(math.pi / 4 * math.sqrt(costs.size)) // 2)
        sim = C.simulate(C.grover_circuit(iq, tau, r), shots=10_000, seed=i)
        probs = sim.probabilities
        keep = probs > 1e-12
        assert sim.counts[~keep].sum() == 0 and sim.counts.sum() == 10_000
        if keep.sum() > 1:  # one possible outcome leaves nothing to test beyond the line above
            expected = probs[keep] / probs[keep].sum() * 10_000
            assert chisquare(sim.counts[keep], expected).pvalue > 0.01


@pytest.mark.parametrize("bits", [2, 3])
def test_arithmetic_oracle_on_integer_scaled_double_integrator_windows(bits):
    problem = qg.double_integrator_problem(bits=bits)
    for t, x in [(0, problem.x0), (6, np.array([0.6, 0.9]))]:
        qubo = qg.window_qubo(problem, x, t, 2)
        iq = C.to_integer(qubo, max_coefficient=2**6)
        exact = np.asarray(qg.all_costs(qubo))
        costs = iq.costs().astype(float)
        assert np.max(np.abs(costs / iq.scale - exact)) == pytest.approx(iq.max_error)
        if iq.argmin_preserved:
            assert np.argmin(costs) in np.flatnonzero(np.isclose(exact, exact.min(), atol=iq.max_error))
        _check_agreement(iq, costs, _thresholds(costs)[1:3])


def test_lookup_oracle_on_cart_pole_windows():
    boxed = qg.cart_pole_problem(bits=3)
    free = qg.TrajectoryProblem(boxed.system, boxed.cost, boxed.grid, boxed.horizon, boxed.x0)
    x = np.asarray(boxed.x0)
    for problem, t in ((free, 0), (free, 30), (boxed, 50), (boxed, 58)):
        costs = np.asarray(qg.window_costs(problem, x, t, 2))
        finite = costs[np.isfinite(costs)]
        assert finite.size > 0
        thresholds = [finite.min() - 1, np.median(finite), finite.max() + 1]
        _check_agreement(costs, costs, thresholds)


def test_value_register_is_sized_with_the_threshold_and_refuses_too_few_qubits():
    iq = C.to_integer(qg.make_qubo(np.zeros((2, 2)), np.array([3.0, 4.0]), 0.0), scale=1.0)
    assert iq.bounds() == (0, 7)
    assert C.value_register_width(iq, 0) == 4          # 0 … 7 needs 3 bits + sign
    assert C.value_register_width(iq, 100) == 8        # −100 … −93: the threshold widens it
    with pytest.raises(ValueError, match="too small"):
        C.arithmetic_oracle(iq, 100, value_qubits=4)
    # with the automatic width the oracle marks exactly the strings below the threshold
    aer = C.simulate_rotations(iq, 5, 1)
    np.testing.assert_allclose(aer[1], grover.outcome_probabilities(iq.costs().astype(float), 5, 1,
                                                                     "statevector"), atol=1e-9)


def test_to_integer_reports_rounding_and_argmin():
    qubo = qg.make_qubo(np.array([[0.0, 0.3], [0.3, 0.0]]), np.array([1.01, 1.0]), 0.0)
    coarse = C.to_integer(qubo, scale=1.0)
    assert coarse.max_error > 0
    fine = C.to_integer(qubo, scale=1000.0)
    assert fine.max_error <= 1e-3 and fine.argmin_preserved


def test_resources_grow_with_the_window():
    small = C.resources(C.grover_circuit(C.to_integer(qg.window_qubo(
        qg.double_integrator_problem(bits=2), np.zeros(2), 0, 1), max_coefficient=32), 0, 1))
    large = C.resources(C.grover_circuit(C.to_integer(qg.window_qubo(
        qg.double_integrator_problem(bits=2), np.zeros(2), 0, 2), max_coefficient=32), 0, 1))
    assert large["key_qubits"] == 2 * small["key_qubits"]
    assert large["two_qubit_gates"] > small["two_qubit_gates"] and large["depth"] > small["depth"]


@pytest.mark.parametrize("build,match", [
    (lambda: C.grover_circuit(qg.make_qubo(np.zeros((2, 2)), np.ones(2)), 0, 1), "made integer first"),
    (lambda: C.arithmetic_oracle(qg.make_qubo(np.zeros((2, 2)), np.ones(2)), 0), "to_integer"),
    (lambda: C.arithmetic_oracle(C.to_integer(qg.make_qubo(np.zeros((2, 2)), np.ones(2))), 0.5),
     "threshold must be an integer"),
    (lambda: C.grover_circuit(np.zeros(4), 1.0, -1), "rotations must be"),
    (lambda: C.lookup_oracle(np.zeros(6), 1.0), "2\\*\\*n entries"),
    (lambda: C.simulate(C.grover_circuit(C.to_integer(qg.make_qubo(np.zeros((30, 30)), np.ones(30)),
                                                      scale=1.0), 0, 0)), "at most 26"),
])
def test_bad_circuit_input(build, match):
    with pytest.raises((ValueError, TypeError), match=match):
        build()


def test_tabulated_ideal_aer_equals_the_analytic_engine_and_drives_gas():
    problem = qg.double_integrator_problem(bits=2)
    costs = np.asarray(qg.window_costs(problem, problem.x0, 0, 2))
    table = C.tabulate(costs, costs)
    for k, tau in enumerate(np.asarray(table.thresholds)):
        for r in range(table.probs.shape[1]):
            np.testing.assert_allclose(table.probs[k, r], grover.outcome_probabilities(costs, tau, r), atol=1e-9)
    res = qg.grover_min(costs, jax.random.key(0), config=qg.GasConfig(engine="tabulated"), tabulated=table)
    assert float(res.cost) == costs.min()
    with pytest.raises(ValueError, match="tabulated="):
        qg.grover_min(costs, jax.random.key(0), config=qg.GasConfig(engine="tabulated"))


def test_aer_gate_noise_beside_the_depolarizing_model():
    """At p2 = 1e-2 (p1 = 1e-3) the global model with f from gate counts tracks Aer's marked
    mass within 0.05 (it decays a little faster) and GroverMin still succeeds."""
    from qiskit import QuantumCircuit, transpile

    problem = qg.double_integrator_problem(bits=2)
    costs = np.asarray(qg.window_costs(problem, problem.x0, 0, 2))
    table = C.tabulate(costs, costs, noise_model=C.depolarizing_noise(1e-3, 1e-2))
    it = QuantumCircuit(4)
    it.compose(C.lookup_oracle(costs, np.median(costs)), range(4), inplace=True)
    it.compose(C.diffusion(4), range(4), inplace=True)
    ops = transpile(it, basis_gates=["cx", "rz", "sx", "x"], optimization_level=1, seed_transpiler=0).count_ops()
    f = (1 - 1e-3) ** sum(v for k, v in ops.items() if k != "cx") * (1 - 1e-2) ** ops["cx"]
    tau = np.unique(costs)[1]
    k = int(np.searchsorted(np.asarray(table.thresholds), tau))
    for r in (1, 2):
        aer = float(np.asarray(table.probs[k, r])[costs < tau].sum())
        model = float(np.asarray(grover.outcome_probabilities(costs, tau, r, fidelity=f))[costs < tau].sum())
        ideal = float(np.asarray(grover.outcome_probabilities(costs, tau, r))[costs < tau].sum())
        assert model - 0.01 <= aer < ideal and abs(aer - model) <= 0.05
    keys = jax.random.split(jax.random.key(1), 300)
    res = jax.vmap(lambda key: qg.search.gas.grover_min_traced(jax.numpy.asarray(costs), key, np.inf,
                                                        qg.GasConfig(engine="tabulated"), table))(keys)
    assert np.mean(np.asarray(res.cost) == costs.min()) >= 0.95


def test_to_integer_beyond_enumeration_says_unchecked():
    big = C.to_integer(qg.make_qubo(np.zeros((26, 26)), np.ones(26)), scale=1.0)
    assert math.isnan(big.max_error) and big.argmin_preserved is None


def test_aer_drives_the_closed_loop_through_a_table_source():
    """``solve`` with ``Tabulated(source=circuits.table_source(noise))``: every window is
    tabulated on Aer.  Noiseless, the loop is the statevector engine's (same draws on the
    same keys); under gate noise it still returns a feasible loop with a code per window,
    and the same key gives the same loop."""
    import dataclasses

    from quantgraph.search.engines import Engine, Tabulated

    @dataclasses.dataclass(frozen=True)
    class StatevectorOnItsKey(Engine):
        def measure(self, data, key, threshold, rotations, marked_count, n_total):
            return grover.statevector_sample(data, key, threshold, rotations)

    problem = qg.double_integrator_problem(horizon=4)
    key = jax.random.key(5)

    def run(engine):
        config = qg.QuantGraphConfig(global_bits=2, control_horizon=2, gas=qg.GasConfig(engine=engine))
        return qg.solve(problem, key, config)

    exact, ideal = run(StatevectorOnItsKey()), run(Tabulated(source=C.table_source(), max_bits=4))
    np.testing.assert_array_equal(ideal.plans, exact.plans)
    np.testing.assert_array_equal(ideal.queries, exact.queries)
    noisy_engine = Tabulated(source=C.table_source(C.depolarizing_noise(1e-3, 1e-2)), max_bits=4)
    noisy = run(noisy_engine)
    assert bool(noisy.feasible) and np.isfinite(float(noisy.cost)) and noisy.status.shape == (3,)
    assert set(np.asarray(noisy.status).tolist()) <= {int(c) for c in qg.search.results.RESULTS}
    np.testing.assert_array_equal(run(noisy_engine).plans, noisy.plans)


def test_argmin_preserved_means_the_same_minimisers_exactly():
    """Rounding that moves the argmin (true minimum string 3, cost -0.1; rounded, string 0) or that
    makes a tie is not preserved (hostile review of issue 27); a tie in the window itself is kept."""
    from quantgraph.circuits.integer import to_integer
    from quantgraph.window.qubo import make_qubo

    moved = to_integer(make_qubo([[0.0, -1.3], [0.0, 0.0]], [0.6, 0.6], 0.0), scale=1.0)
    assert moved.argmin_preserved is False     # costs 0, 0.6, 0.6, -0.1 rounded to 0, 1, 1, 0
    tied = to_integer(make_qubo([[0.0, 0.0], [0.0, 0.0]], [0.4, 1.0], 0.0), scale=1.0)
    assert tied.argmin_preserved is False      # 0.4 rounds to 0: strings 0 and 1 tie
    kept = to_integer(make_qubo([[0.0, 0.0], [0.0, 0.0]], [0.0, 1.0], 0.0), scale=1.0)
    assert kept.argmin_preserved is True       # strings 0 and 1 tie exactly, before and after
