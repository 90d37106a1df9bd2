"""GroverMin: success rate and queries over many keys, determinism, records, bad input."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.search.gas import GasConfig, grover_min_traced

KEYS = 2000


def _random_qubo_costs(n, seed):
    rng = np.random.default_rng(seed)
    Q = rng.normal(size=(n, n))
    return qg.all_costs(qg.make_qubo((Q + Q.T) / 2, rng.normal(size=n), 0.0))


def _double_integrator_window(bits, seed):
    rng = np.random.default_rng(seed)
    problem = qg.double_integrator_problem(bits=bits)
    x = np.array([rng.uniform(-0.5, 1.5), rng.uniform(-2, 2)])
    return qg.all_costs(qg.window_qubo(problem, x, int(rng.integers(0, 11)), 2))


_search = jax.jit(jax.vmap(lambda c, k: grover_min_traced(c, k, jnp.inf, GasConfig()), in_axes=(None, 0)))


def _stats(costs, seed):
    res = _search(costs, jax.random.split(jax.random.key(seed), KEYS))
    success = float(np.mean(np.asarray(res.cost) == float(jnp.min(costs))))
    return success, float(np.mean(res.queries)) / math.sqrt(costs.shape[0]), res


WINDOWS = [(f"qubo-n{n}", lambda n=n: _random_qubo_costs(n, n)) for n in (8, 9, 10, 12, 14)] + [
    (f"double-integrator-n{2 * m}", lambda m=m: _double_integrator_window(m, m)) for m in (4, 6)]


@pytest.mark.parametrize("case", range(len(WINDOWS)), ids=[w[0] for w in WINDOWS])
def test_default_config_finds_the_minimum_with_few_queries(case):
    # The analytic engine depends only on the ranks of the costs: distinct keys
    # per window keep the windows' samples independent.
    name, make = WINDOWS[case]
    costs = make()
    success, queries_per_sqrt_n, res = _stats(costs, 100 + case)
    print(f"{name}: success {success:.4f}, queries/sqrtN {queries_per_sqrt_n:.2f}")
    assert success >= 0.995
    assert queries_per_sqrt_n <= 8.0
    assert np.all(np.asarray(res.status) == qg.search.gas.CONVERGED)


def test_same_key_same_result_with_and_without_jit_and_vmap():
    """8 bits: the shapes the tests above and below compile (the default config batched over
    ``KEYS`` keys by ``_search``, alone by ``grover_min``); a batch of keys is its members alone."""
    costs = _random_qubo_costs(8, 0)
    keys = jax.random.split(jax.random.key(5), KEYS)
    for config in (GasConfig(), GasConfig(engine="statevector", growth="paper", stop="cap_failures",
                                          patience=3)):
        plain = [qg.grover_min(costs, k, config=config) for k in keys[:6]]
        with jax.disable_jit():
            nojit = qg.grover_min(costs, keys[0], config=config)
        if config == GasConfig():
            batched = jax.tree.map(lambda leaf: leaf[:6], _search(costs, keys))
        else:
            batched = jax.jit(jax.vmap(lambda k: grover_min_traced(costs, k, jnp.inf, config)))(keys[:6])
        for field in ("index", "cost", "queries", "rounds", "status"):
            assert getattr(nojit, field) == getattr(plain[0], field), field
            np.testing.assert_array_equal(getattr(batched, field), [getattr(p, field) for p in plain])
        for i, single in enumerate(plain):  # every leaf of every member, histories included
            for got, want in zip(jax.tree.leaves(batched), jax.tree.leaves(single)):
                np.testing.assert_array_equal(np.asarray(got)[i], np.asarray(want))


def test_vmap_over_cost_vectors_matches_single_runs():
    stack = jnp.stack([_random_qubo_costs(8, s) for s in range(3)])
    key = jax.random.key(2)
    batched = jax.vmap(lambda c: grover_min_traced(c, key, jnp.inf, GasConfig()))(stack)
    for i in range(3):
        single = qg.grover_min(stack[i], key)
        assert int(batched.index[i]) == int(single.index)


def test_result_record_is_consistent():
    costs = _random_qubo_costs(9, 3)
    res = qg.grover_min(costs, jax.random.key(0))
    rounds = int(res.rounds)
    rot = np.asarray(res.rotations)
    assert int(res.queries) == rot[:rounds].sum() and np.all(rot[rounds:] == -1)
    hist = np.asarray(res.threshold_history)[:rounds]
    assert np.all(np.diff(hist) <= 0) and hist[-1] == float(res.cost)
    assert np.all(np.isnan(np.asarray(res.threshold_history)[rounds:]))
    np.testing.assert_array_equal(res.bits, qg.bits_from_index(res.index, 9))
    assert float(costs[int(res.index)]) == float(res.cost)
    assert bool(res.improved)
    cand = np.asarray(res.candidate_costs)[:rounds]
    assert float(res.cost) == cand.min()


def test_warm_threshold_below_the_minimum_returns_best_measured():
    costs = _random_qubo_costs(8, 4)
    floor = float(jnp.min(costs)) - 1.0
    res = qg.grover_min(costs, jax.random.key(1), threshold=floor)
    assert not bool(res.improved)
    assert np.isfinite(float(res.cost)) and float(res.cost) == float(costs[int(res.index)])
    assert int(res.queries) >= 4 * math.sqrt(256)


def test_warm_threshold_prunes_and_is_beaten():
    costs = _random_qubo_costs(12, 5)
    tau = float(np.sort(np.asarray(costs))[50])
    res = qg.grover_min(costs, jax.random.key(9), threshold=tau)
    assert bool(res.improved) and float(res.cost) < tau


def test_infinite_costs_are_never_returned_when_a_finite_one_exists():
    costs = np.full(2**8, np.inf)
    costs[17] = 3.0
    res = qg.grover_min(jnp.asarray(costs), jax.random.key(0))
    assert int(res.index) == 17 and float(res.cost) == 3.0


@pytest.mark.parametrize("stop", ["cap_failures", "budget"])
def test_other_stopping_rules(stop):
    costs = _random_qubo_costs(10, 6)
    config = GasConfig(stop=stop, patience=5, growth="paper")
    res = qg.grover_min(costs, jax.random.key(4), config=config)
    assert float(res.cost) == float(jnp.min(costs)) or stop == "cap_failures"
    if stop == "budget":
        assert int(res.status) == qg.search.gas.BUDGET_SPENT
        assert int(res.queries) >= qg.durr_hoyer_bound(1024)


@pytest.mark.parametrize("kwargs,match", [
    (dict(engine="quantum"), "engine must be one of"),
    (dict(growth=1.0), "growth must be a finite number >= 1.01"),
    (dict(growth=1 + 1e-7), "growth must be a finite number >= 1.01"),
    (dict(growth="fast"), "growth must be a number >= 1.01 or one of"),
    (dict(stop="never"), "stop must be one of"),
    (dict(patience=0), "patience must be"),
    (dict(patience=1e9), r"patience must be a finite number > 0 and <= 10000"),
    (dict(max_queries=-1), "max_queries must be"),
    (dict(max_queries=float("inf")), "max_queries must be a finite number"),
    (dict(max_rounds=0), "max_rounds must be"),
    (dict(max_rounds=10**12), r"max_rounds must be >= 1 and <= 1048576"),
    (dict(fidelity=0.0), r"fidelity must be a finite number > 0 and <= 1"),
    (dict(fidelity=1.5), r"fidelity must be a finite number > 0 and <= 1"),
    (dict(engine="tabulated", fidelity=0.9), "carry their own noise"),
])
def test_bad_config(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GasConfig(**kwargs)


@pytest.mark.parametrize("costs,threshold,match", [
    (np.zeros(6), np.inf, "2\\*\\*n entries"),
    (np.zeros((2, 4)), np.inf, "1-D array"),
    (np.array([0.0, np.nan, 1.0, 2.0]), np.inf, "must not contain NaN"),
    (np.zeros(4), np.nan, "threshold must not be NaN"),
])
def test_bad_search_input(costs, threshold, match):
    """Host tables are checked whole (a JAX table's NaN is flagged in the search: test_jax_hygiene)."""
    with pytest.raises(ValueError, match=match):
        qg.grover_min(costs, jax.random.key(0), threshold)


@pytest.mark.parametrize("engine", ["analytic", "counting"])
def test_grover_min_takes_a_qubo(rng, engine, monkeypatch):
    """A ``Qubo`` is searched through its costs: the same result as the cost vector, bit for bit;
    a QUBO whose window does not fit is streamed (tests/search/test_streaming.py), and one that
    cannot even stream in the memory limit is refused before any work."""
    Q = rng.normal(size=(9, 9))
    qubo = qg.make_qubo((Q + Q.T) / 2, rng.normal(size=9), 0.5)
    config = qg.GasConfig(engine=engine)
    by_qubo = qg.grover_min(qubo, jax.random.key(4), 1.0, config)
    by_costs = qg.grover_min(qg.all_costs(qubo), jax.random.key(4), 1.0, config)
    for a, b in zip(by_qubo, by_costs):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    with pytest.raises(ValueError, match="finite"):
        qg.grover_min(qg.Qubo(qubo.Q, qubo.q.at[0].set(np.nan), qubo.c), jax.random.key(0))
    # too large for the table, and at 9 bits the stream's block and history need more still
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(2**9 * config.search_engine.bytes_per_string - 1))
    with pytest.raises(ValueError, match="grover_min: streaming a window of 9 bits needs"):
        qg.grover_min(qubo, jax.random.key(0), config=config)
