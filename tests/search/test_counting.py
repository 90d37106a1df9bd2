"""The counting engine and GroverMin in chunks (search.chunked) against the analytic engine
and brute force."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from conftest import assert_same_search_distribution
from quantgraph.search.engines import counting
from quantgraph.search.gas import GasConfig, grover_min_traced
from quantgraph.search.results import RESULTS
from quantgraph.search.threefry import CounterWords

KEYS = jax.random.split(jax.random.key(11), 2000)


def integer_qubo_costs(rng, n):
    """A tie-heavy integer QUBO's costs."""
    Q = rng.integers(-3, 4, size=(n, n)).astype(float)
    return np.array(qg.all_costs(qg.make_qubo((Q + Q.T) / 2, rng.integers(-3, 4, size=n).astype(float), 0.0)))


@functools.cache
def _batched(config):
    """One compiled batch of searches per config and table size (costs and ``τ₀`` are arguments)."""
    return jax.jit(jax.vmap(lambda costs, tau, k: grover_min_traced(costs, k, tau, config), in_axes=(None, None, 0)))


def searches(costs, config, threshold=jnp.inf):
    return jax.tree.map(np.asarray, _batched(config)(jnp.asarray(costs), jnp.float64(threshold), KEYS))


@pytest.mark.parametrize("n", [1, 2, 4, 7, 10])
def test_draws_enumerate_the_marked_and_unmarked_sets_in_index_order(rng, n):
    costs = integer_qubo_costs(rng, n) if n > 1 else np.array([1.0, np.inf])
    costs[rng.integers(0, 2**n)] = np.inf
    marked_set = jax.jit(counting.marked_set)
    draw = jax.jit(counting.draw, static_argnames="inside")
    ranks = jnp.arange(costs.size)  # the first t (or N - t) of them are valid
    for tau in np.concatenate([np.unique(costs), [-np.inf]]):
        marked = marked_set(jnp.asarray(costs), tau)
        inside, outside = np.flatnonzero(costs < tau), np.flatnonzero(~(costs < tau))
        assert int(marked.count) == inside.size
        for want, flag in ((inside, True), (outside, False)):
            got = np.asarray(draw(jnp.asarray(costs), marked, ranks, inside=flag))[:want.size]
            np.testing.assert_array_equal(got, want)


CONFIGS = {
    "default": (GasConfig(), None),
    "paper stop, paper growth": (GasConfig(stop="cap_failures", growth="paper", patience=3), None),
    "warm start": (GasConfig(), "median"),
    "depolarizing 0.97": (GasConfig(fidelity=0.97), None),
    "fixed budget": (GasConfig(stop="budget", max_queries=60), None),
}


# 6 and 10 bits for the default rule, cold and warm (one compiled search each); the others at one size
# (the budget where 60 queries are short of the search: at 10 bits), sharing the other tests' shapes
INSTANCES = [("default", 6), ("default", 10), ("warm start", 6), ("warm start", 10),
             ("paper stop, paper growth", 6), ("depolarizing 0.97", 6), ("fixed budget", 10)]


@pytest.mark.parametrize("name, n", INSTANCES, ids=[f"{name}-n{n}" for name, n in INSTANCES])
def test_counting_search_has_the_analytic_distribution(rng, name, n):
    """Two-sample tests over 2000 keys: success (the true minimum), queries, rounds; and every
    string found where both succeed is the true minimum.  Seven instances, three tests each:
    Bonferroni, each at 1 %/21, so that the family wrongly fails one run in a hundred (at 1 %
    each, about one run in five)."""
    config, start = CONFIGS[name]
    costs = integer_qubo_costs(rng, n)
    threshold = float(np.median(costs)) if start == "median" else jnp.inf
    analytic = searches(costs, config, threshold)
    chunked = searches(costs, dataclasses.replace(config, engine="counting"), threshold)
    assert_same_search_distribution(analytic, chunked, costs.min(), level=0.01 / (3 * len(INSTANCES)))
    assert set(np.unique(chunked.status)) <= set(np.unique(analytic.status)) | {0}


@pytest.mark.parametrize("fidelity", [1.0, 0.97])
def test_counting_history_is_a_valid_search(rng, fidelity):
    """Per round: the threshold after it, its rotations and its measured cost.  A round succeeds
    exactly when its string beats the threshold before it; the counts of every threshold visited
    equal a brute-force count; queries are the rotations' sum and the best is the best measured.
    (6 bits: the distribution test's compiled searches.)"""
    costs = integer_qubo_costs(rng, 6)
    result = searches(costs, GasConfig(engine="counting", fidelity=fidelity))
    marked_count = jax.jit(lambda tau: counting.marked_set(jnp.asarray(costs), tau).count)
    for i in range(200):
        rounds = int(result.rounds[i])
        tau = np.concatenate([[np.inf], result.threshold_history[i, :rounds]])
        cand, rot = result.candidate_costs[i, :rounds], result.rotations[i, :rounds]
        success = cand < tau[:-1]
        np.testing.assert_array_equal(tau[1:], np.where(success, cand, tau[:-1]))
        assert np.all(rot >= 0) and rot.sum() == result.queries[i]
        assert result.cost[i] == cand.min() and costs[result.index[i]] == result.cost[i]
        assert np.all(np.isnan(result.threshold_history[i, rounds:])) and np.all(result.rotations[i, rounds:] == -1)
        for threshold in np.unique(tau):
            assert int(marked_count(threshold)) == int(np.sum(costs < threshold))


def test_counting_search_edge_cases(rng):
    costs = rng.normal(size=64)
    nothing = searches(costs, GasConfig(engine="counting"), threshold=costs.min() - 1)  # t = 0: never marked
    assert not nothing.improved.any() and np.all(nothing.status == 0)
    assert np.all(nothing.cost >= costs.min())
    with_nan = costs.copy()
    with_nan[[0, 5]] = np.nan
    flagged = searches(with_nan, GasConfig(engine="counting"))
    assert np.all(flagged.status == int(RESULTS.nan_costs)) and not np.isin(flagged.index, [0, 5]).any()
    single = grover_min_traced(jnp.asarray(costs), KEYS[3], jnp.inf, GasConfig(engine="counting"))
    batched = searches(costs, GasConfig(engine="counting"))
    for a, b in zip(jax.tree.leaves(single), jax.tree.leaves(batched)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b)[3])
    checked = qg.grover_min(costs, KEYS[3], config=GasConfig(engine="counting"))
    assert float(checked.cost) == float(single.cost)


def test_solver_with_the_counting_engine_batches_bit_for_bit():
    config = qg.QuantGraphConfig(gas=GasConfig(engine="counting"))
    problem = qg.double_integrator_problem()
    keys = jax.random.split(jax.random.key(5), 4)
    x0 = np.array([[0.0, 0.0], [0.5, -1.0], [-0.3, 0.2], [1.0, 1.0]])
    batch = qg.solve_batch(problem, keys, config, x0=x0)
    for i in range(4):
        single = qg.solve(problem.with_initial_state(jnp.asarray(x0[i])), keys[i], config)
        for a, b in zip(jax.tree.leaves(batch), jax.tree.leaves(single)):
            np.testing.assert_array_equal(np.asarray(a)[i], np.asarray(b))
    assert np.mean(np.asarray(batch.window_optimal)) > 0.9
    pole = qg.cart_pole_problem(horizon=8, bits=3)  # a state box: +inf strings
    solution = qg.solve(pole, keys[0], qg.QuantGraphConfig(global_bits=3, gas=GasConfig(engine="counting")))
    assert bool(solution.feasible) and np.all(np.asarray(solution.status) == 0)


def test_counting_takes_any_schedule_rule_and_noise_wrapping():
    """A schedule returning integers, a stop rule that branches on its scalar arguments, and the
    counting engine wrapped by hand in Depolarized (equal to fidelity=, bit for bit)."""
    from quantgraph.search.engines import Counting, Depolarized
    from quantgraph.search.schedules import StopRule

    @dataclasses.dataclass(frozen=True)
    class WholeSteps:
        def grow(self, m, cap):
            return jnp.minimum(jnp.ceil(1.5 * m), cap).astype(jnp.int64)

        def rounds_to_cap(self, cap):
            return 10.0

    branching = StopRule("branching", lambda s, f, cap, p: jax.lax.cond(s >= p * cap, lambda: True, lambda: False),
                         lambda p: 16.0)
    costs = np.arange(64.0)
    for extra in ({"growth": WholeSteps()}, {"stop": branching}):
        results = [qg.grover_min(costs, KEYS[0], config=GasConfig(engine=e, **extra)) for e in ("analytic", "counting")]
        assert all(int(r.rounds) > 0 and float(r.cost) == 0.0 for r in results)
    by_hand = qg.grover_min(costs, KEYS[1], config=GasConfig(engine=Depolarized(Counting(), 0.9)))
    by_field = qg.grover_min(costs, KEYS[1], config=GasConfig(engine="counting", fidelity=0.9))
    for a, b in zip(by_hand, by_field):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    ms = counting.marked_set(jnp.asarray(np.array([0.1, 1.1, 2.1, 3.1] * 4, np.float32)), 2.1)
    assert int(ms.count) == 12  # compared in float64, as draw does (float32(2.1) < 2.1)


def test_analytic_pivot_table_under_vmap_with_an_empty_set_terminates(rng):
    """Above 2**16 strings, under vmap both sides of the draw run: a rejection loop for a set that
    is empty (nothing below a threshold under the minimum) must not wait forever."""
    costs = jnp.asarray(rng.normal(size=2**17))
    thresholds = jnp.array([float(costs.min()) - 1.0, jnp.inf])
    config = GasConfig(max_rounds=64)
    search = lambda k, t: grover_min_traced(costs, k, t, config)
    batched = jax.jit(jax.vmap(search))(KEYS[:2], thresholds)
    alone = jax.jit(search)   # one compiled single search for both (op by op it takes longer than compiling)
    for i in range(2):
        single = alone(KEYS[i], thresholds[i])
        for a, b in zip(jax.tree.leaves(single), jax.tree.leaves(batched)):
            np.testing.assert_array_equal(np.asarray(a), np.asarray(b)[i])
    assert not bool(batched.improved[0]) and bool(batched.improved[1])


def _measure_one(costs, threshold, key, pool, pool_size, failed, improved):
    """``chunked._measure`` for one key on ``costs`` marked below ``threshold``: the step's candidate
    words point at ``pool[word mod pool_size]`` (``pool = arange(16)``: the words themselves, modulo 16)."""
    from quantgraph.search import chunked

    stream = CounterWords.of(key)
    words = stream.words(0, chunked.WORDS)
    pointing = pool[words[2 * chunked.CHUNK:-1] % pool_size]
    return chunked._measure(counting.CostTable(costs), counting.marked_set(costs, threshold), stream, pointing,
                            words[-1], failed, improved)


# one compiled call for every test below (16 strings; the class, the pool and the flags are arguments)
_measure_alone = jax.jit(_measure_one)
_measure_batch = jax.jit(jax.vmap(_measure_one, in_axes=(None, None, 0, None, None, None, None)))
MEASURE_KEYS = 6000
EVERY_STRING = (jnp.arange(16, dtype=jnp.uint64), jnp.uint64(16))


def measured(costs, threshold, keys, pool=EVERY_STRING, failed=True, improved=True):
    """``(unmarked, unmarked_cost, member, member_cost)`` of ``_measure_one`` for each key, as numpy."""
    from quantgraph.search import chunked

    flags = jnp.full(chunked.CHUNK, failed), jnp.bool_(improved)
    return jax.tree.map(np.asarray, _measure_batch(costs, jnp.float64(threshold), keys, *pool, *flags))


def pool_of(indices):
    """``indices`` padded to 16 entries, and their number (the candidates' pool)."""
    return jnp.asarray(np.resize(indices, 16).astype(np.uint64)), jnp.uint64(len(indices))


@pytest.mark.parametrize("t", [0, 1, 5, 12, 16])
def test_measured_strings_are_uniform_in_their_class_and_batched_as_alone(t):
    """``chunked._measure`` over 6000 keys, batched: every failed round's string is unmarked and
    every success's marked, each uniform in its class (chi-square at the 0.1 % level, pooled over
    rounds); ``t = 12`` of 16 leaves rounds without an unmarked candidate (the descent), ``t = 1``
    most successes without a marked one.  A few keys alone give the batch's strings bit for bit."""
    from scipy import stats

    from quantgraph.search import chunked

    costs = jnp.asarray(np.random.default_rng(3).permutation(16).astype(float))
    threshold = float(t) - 0.5 if t else -1.0
    marked = counting.marked_set(costs, threshold)
    assert int(marked.count) == t
    keys = jax.random.split(jax.random.key(5), MEASURE_KEYS)
    unmarked, unmarked_cost, member, member_cost = measured(costs, threshold, keys, failed=t < 16, improved=t > 0)
    is_marked = np.asarray(costs) < t - 0.5
    np.testing.assert_array_equal(unmarked_cost, np.asarray(costs)[unmarked])
    np.testing.assert_array_equal(member_cost, np.asarray(costs)[member])
    for drawn, inside, n_class in ((unmarked.ravel(), False, 16 - t), (member, True, t)):
        if n_class == 0 or (not inside and t == 16):
            continue
        assert np.all(is_marked[drawn] == inside)
        observed = np.bincount(drawn, minlength=16)[is_marked == inside]
        assert n_class == 1 or stats.chisquare(observed).pvalue > 1e-3
    flags = jnp.full(chunked.CHUNK, t < 16), jnp.bool_(t > 0)
    for i in range(5):
        alone = _measure_alone(costs, jnp.float64(threshold), keys[i], *EVERY_STRING, *flags)
        np.testing.assert_array_equal(np.asarray(alone[0]), unmarked[i])
        assert int(alone[2]) == member[i]


@pytest.mark.parametrize("candidates_in", ["marked", "unmarked"])
def test_fallback_draws_are_uniform_and_rounds_independent(candidates_in):
    """Candidate words that all point into one class force the other class's descent: failed
    rounds without an unmarked candidate, or a success without a marked one.  Every string is in
    its class and uniform there, and two rounds' strings are independent (chi-square on their
    joint table, 0.1 %)."""
    from scipy import stats

    t = 6
    costs = jnp.asarray(np.random.default_rng(4).permutation(16).astype(float))
    is_marked = np.asarray(costs) < t - 0.5
    pool = pool_of(np.flatnonzero(is_marked if candidates_in == "marked" else ~is_marked))  # every candidate in one class
    unmarked, _, member, _ = measured(costs, t - 0.5, jax.random.split(jax.random.key(9), MEASURE_KEYS), pool)
    assert np.all(~is_marked[unmarked]) and np.all(is_marked[member])
    drawn, classes = (unmarked[:, :2], ~is_marked) if candidates_in == "marked" else (member[:, None], is_marked)
    for column in drawn.T:
        assert stats.chisquare(np.bincount(column, minlength=16)[classes]).pvalue > 1e-3
    if candidates_in == "marked":  # rounds 0 and 1 both drawn by descent
        joint = np.zeros((16, 16))
        np.add.at(joint, (unmarked[:, 0], unmarked[:, 1]), 1)
        joint = joint[np.ix_(classes, classes)]
        assert stats.chi2_contingency(joint).pvalue > 1e-3


def test_candidate_rounds_are_independent_and_differ():
    """With candidates available, two failed rounds' strings are independent (joint table, 0.1 %)
    and the success's string is independent of the first failure's."""
    from scipy import stats

    t = 4
    costs = jnp.asarray(np.random.default_rng(5).permutation(16).astype(float))
    is_marked = np.asarray(costs) < t - 0.5
    unmarked, _, member, _ = measured(costs, t - 0.5, jax.random.split(jax.random.key(8), MEASURE_KEYS))
    for a, b, rows, cols in ((unmarked[:, 0], unmarked[:, 1], ~is_marked, ~is_marked),
                             (unmarked[:, 0], member, ~is_marked, is_marked)):
        joint = np.zeros((16, 16))
        np.add.at(joint, (a, b), 1)
        assert stats.chi2_contingency(joint[np.ix_(rows, cols)]).pvalue > 1e-3


def test_chunked_search_batched_with_one_key_or_many_equals_alone(rng):
    """Every leaf of every member: keys batched with shared costs, costs batched with one key
    (the CounterWords' key broadcast in the batched loop), and two nested vmaps."""
    stack = jnp.stack([jnp.asarray(integer_qubo_costs(rng, 7)) for _ in range(4)])
    keys = jax.random.split(jax.random.key(21), 4)
    config = GasConfig(engine="counting")
    search = lambda c, k: grover_min_traced(c, k, jnp.inf, config)
    alone = [[jax.jit(search)(stack[i], keys[j]) for j in range(4)] for i in range(4)]
    cases = {(None, 0): lambda: jax.vmap(search, in_axes=(None, 0))(stack[0], keys),
             (0, None): lambda: jax.vmap(search, in_axes=(0, None))(stack, keys[0]),
             "nested": lambda: jax.vmap(lambda c: jax.vmap(lambda k: search(c, k))(keys))(stack)}
    for case, run in cases.items():
        batched = jax.tree.map(np.asarray, jax.jit(run)())
        for i in range(4):
            for j in range(4):
                if case == (None, 0) and i > 0 or case == (0, None) and j > 0:
                    continue
                at = (i, j) if case == "nested" else (j if case == (None, 0) else i,)
                for got, want in zip(jax.tree.leaves(batched), jax.tree.leaves(alone[i][j])):
                    np.testing.assert_array_equal(got[at], np.asarray(want))


def test_chunked_search_with_rbg_keys_batched_equals_alone(rng):
    """Keys of another implementation: batched, every leaf of every member is its search alone."""
    costs = jnp.asarray(integer_qubo_costs(rng, 7))
    keys = jax.random.split(jax.random.key(3, impl="rbg"), 4)
    search = lambda k: grover_min_traced(costs, k, jnp.inf, GasConfig(engine="counting"))
    batched = jax.tree.map(np.asarray, jax.jit(jax.vmap(search))(keys))
    for j in range(4):
        for got, want in zip(jax.tree.leaves(batched), jax.tree.leaves(jax.jit(search)(keys[j]))):
            np.testing.assert_array_equal(got[j], np.asarray(want))
