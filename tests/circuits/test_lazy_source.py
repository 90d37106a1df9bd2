"""The lazy gate-level path (``LazyTabulated(circuits.lazy_source(noise))``) against the eager Aer table.

Truth: ``circuits.tabulate`` (every threshold × ``r`` on Aer), the closed form for the ideal
device, and Aer runs counted on ``AerSimulator.run`` itself.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from qiskit_aer import AerSimulator

import quantgraph as qg
from quantgraph import circuits as C
from quantgraph.search import grover
from quantgraph.search.engines import LazyTabulated, Tabulated
from quantgraph.search.gas import grover_min_traced

NOISE = (None, (1e-3, 1e-2))


def _noise(rates):
    return None if rates is None else C.depolarizing_noise(*rates)


def _windows():
    """A 4-bit double-integrator window (distinct real costs) and 5 bits of integer costs with ties and +inf."""
    problem = qg.double_integrator_problem(bits=2)
    di = np.asarray(qg.window_costs(problem, problem.x0, 0, 2))
    ties = np.random.default_rng(1).integers(0, 7, 32).astype(float)
    ties[[2, 19]] = np.inf
    return [(di, float(np.median(di))), (ties, 3.5)]


@pytest.fixture
def aer_runs(monkeypatch):
    """Counts every ``AerSimulator.run``."""
    calls = []
    run = AerSimulator.run
    monkeypatch.setattr(AerSimulator, "run", lambda self, *a, **k: calls.append(1) or run(self, *a, **k))
    return calls


def _fields_equal(a, b):
    for field in a._fields:
        np.testing.assert_array_equal(np.asarray(getattr(a, field)), np.asarray(getattr(b, field)), err_msg=field)


@pytest.mark.parametrize("rates", NOISE)
def test_lazy_search_equals_the_eager_table_search_bit_for_bit(rates):
    """Same keys, same GasResult (every field) as ``engine="tabulated"`` on ``tabulate``'s full table and
    as ``Tabulated(source=table_source(noise))``, cold and warm-started (``τ₀`` between two costs),
    noiseless and under depolarizing gate noise; noiseless, each distribution is the closed form."""
    noise = _noise(rates)
    for costs, start in _windows():
        n_bits = int(math.log2(costs.size))
        cache = C.DistributionCache()
        lazy = qg.GasConfig(engine=LazyTabulated(C.lazy_source(noise, cache=cache), max_bits=n_bits))
        per_window = qg.GasConfig(engine=Tabulated(source=C.table_source(noise), max_bits=n_bits))
        keys = jax.random.split(jax.random.key(n_bits), 6)
        for tau0 in (np.inf, start):
            table = C.tabulate(costs, costs, tau0, noise)
            search = lambda config, tabulated=None: jax.vmap(lambda k: grover_min_traced(
                jnp.asarray(costs), k, tau0, config, tabulated))(keys)
            result = search(lazy)
            _fields_equal(search(qg.GasConfig(engine="tabulated"), table), result)
            _fields_equal(search(per_window), result)
            assert np.all(np.asarray(result.rounds) > 1)
        if noise is None:   # every distribution held is the ideal device's
            source = C.lazy_source(cache=cache)
            for tau in np.unique(costs):
                for r in range(int(math.ceil(math.sqrt(costs.size)))):
                    np.testing.assert_allclose(source(costs, tau, r), grover.outcome_probabilities(costs, tau, r),
                                               rtol=0, atol=1e-9)


def _visited_runs(costs, tau0, result):
    """From a search's history: the Aer runs a memo must make (a first visit of a marked set, or an ``r``
    above the largest so far for it), the distributions it then holds and the iterations simulated."""
    before = np.concatenate([[tau0], np.asarray(result.threshold_history)[:-1]])
    largest, runs = {}, 0
    for tau, r in zip(before[:int(result.rounds)], np.asarray(result.rotations)[:int(result.rounds)]):
        marked = (costs < tau).tobytes()
        if r > largest.get(marked, -1):
            runs, largest[marked] = runs + 1, int(r)
    return runs, sum(r + 1 for r in largest.values()), sum(largest.values())


@pytest.mark.parametrize("rates", NOISE)
def test_the_memo_simulates_each_visited_pair_once(aer_runs, rates):
    """Aer runs once per first visit of a marked set or larger ``r`` (from the kept density matrix:
    iterations simulated = the largest ``r`` per set); the same key again, the same costs from another
    window and an equal noise model built anew simulate nothing and give the same result."""
    costs, _ = _windows()[1]
    cache = C.DistributionCache()
    config = lambda noise: qg.GasConfig(engine=LazyTabulated(C.lazy_source(noise, cache=cache), max_bits=5))
    key = jax.random.key(11)
    first = qg.grover_min(costs, key, config=config(_noise(rates)))
    runs, held, iterations = _visited_runs(costs, np.inf, first)
    assert len(aer_runs) == cache.simulations == runs and len(cache) == held and cache.iterations == iterations
    assert runs < int(first.rounds)   # rounds at a set's r already simulated cost a lookup
    for other_costs in (costs.copy(), np.asarray(jnp.asarray(costs) + 0.0)):
        _fields_equal(first, qg.grover_min(other_costs, key, config=config(_noise(rates))))
    assert len(aer_runs) == runs
    later = qg.grover_min(costs, jax.random.key(12), config=config(_noise(rates)))
    assert len(aer_runs) - runs <= _visited_runs(costs, np.inf, later)[0]


def test_the_memo_keys_by_marked_set_and_noise_model(aer_runs):
    """Thresholds between the same two costs (and windows whose costs differ but mark the same set)
    share a distribution; another noise model or optimization level does not; without a kept density
    matrix a larger ``r`` starts again from ``|u⟩`` with the same numbers."""
    costs = np.arange(16.0)
    cache = C.DistributionCache()
    ideal = C.lazy_source(cache=cache)
    p = ideal(costs, 3.5, 2)
    np.testing.assert_array_equal(ideal(costs, 4.0, 2), p)
    np.testing.assert_array_equal(ideal(2 * costs - 7.0, 0.5, 2), p)   # {L < 0.5} = strings 0 … 3 again
    assert len(aer_runs) == 1 and len(cache.entries) == 1
    assert C.lazy_source(cache=cache) == ideal and hash(C.lazy_source(cache=cache)) == hash(ideal)
    noisy = C.lazy_source(C.depolarizing_noise(1e-3, 1e-2), cache=cache)
    assert noisy != ideal and noisy == C.lazy_source(C.depolarizing_noise(1e-3, 1e-2), cache=cache)
    q = noisy(costs, 4.0, 2)
    assert len(aer_runs) == 2 and len(cache.entries) == 2 and not np.allclose(q, p)
    C.lazy_source(optimization_level=0, cache=cache)(costs, 4.0, 2)
    assert len(aer_runs) == 3 and len(cache.entries) == 3
    np.testing.assert_array_equal(C.lazy_source(C.depolarizing_noise(1e-3, 1e-2), cache=cache)(costs, 4.0, 2), q)
    assert len(aer_runs) == 3

    eager = np.asarray(C.tabulate(costs, costs, noise_model=C.depolarizing_noise(1e-3, 1e-2)).probs)[4]
    for state_bytes, iterations in ((2**28, 2), (0, 3)):   # r = 1, then 2: resumed, or from |u⟩
        memo = C.DistributionCache(state_bytes=state_bytes)
        source = C.lazy_source(C.depolarizing_noise(1e-3, 1e-2), cache=memo)
        for r in (1, 2, 0):
            np.testing.assert_array_equal(source(costs, 4.0, r), eager[r])
        assert memo.simulations == 2 and memo.iterations == iterations
        assert memo.held_state_bytes == (16 * 4**4 if state_bytes else 0)
    memo.clear()
    assert len(memo) == 0 and memo.simulations == 0

    import pickle   # configs travel to worker processes: a source on DEFAULT_CACHE pickles as its settings
    shared = C.lazy_source(C.depolarizing_noise(1e-3, 1e-2))
    assert pickle.loads(pickle.dumps(qg.GasConfig(engine=LazyTabulated(shared)))).engine.source == shared
    with pytest.raises(TypeError, match="own DistributionCache does not pickle"):
        pickle.dumps(noisy)


@pytest.mark.parametrize("build, error, match", [
    (lambda: C.lazy_source(noise_model="depolarizing"), TypeError, "noise_model must be a qiskit_aer NoiseModel"),
    (lambda: C.lazy_source(optimization_level=4), ValueError, "optimization_level must be >= 0 and <= 3"),
    (lambda: C.lazy_source(cache={}), TypeError, "cache must be a DistributionCache"),
    (lambda: C.DistributionCache(state_bytes=-1), ValueError, "state_bytes must be >= 0"),
    (lambda: C.lazy_source()(np.zeros(6), 0.0, 1), ValueError, "2\\*\\*n entries"),
    (lambda: C.lazy_source()(np.zeros(2**13), 0.0, 1), ValueError, "13 bits; the density-matrix simulator here "
                                                                      "holds at most 12"),
    (lambda: C.lazy_source()(np.zeros(4), np.nan, 1), ValueError, "must not be NaN"),
    (lambda: C.lazy_source()(np.zeros(4), 1.0, -1), ValueError, "rotations must be an integer >= 0, got -1"),
    (lambda: C.lazy_source()(np.zeros(4), 1.0, 1.5), ValueError, "rotations must be an integer >= 0, got 1.5"),
])
def test_bad_lazy_source_input(build, error, match):
    with pytest.raises(error, match=match):
        build()
