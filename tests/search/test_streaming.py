"""The streaming engine (engines.streaming) against the counting and the analytic engine, brute
force, and its boundary checks."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from conftest import assert_same_search_distribution
from quantgraph.search.engines import Streaming, streaming
from quantgraph.search.gas import GasConfig, grover_min_stream_traced, grover_min_traced
from quantgraph.window import stream

KEYS = jax.random.split(jax.random.key(23), 2000)


def random_qubo(rng, n, integer=True):
    draw = (lambda *s: rng.integers(-3, 4, size=s).astype(float)) if integer else (lambda *s: rng.normal(size=s))
    Q = draw(n, n)
    return qg.make_qubo((Q + Q.T) / 2, draw(n), 0.0)


@functools.cache
def _streamed(config, restrict):
    """One compiled program per config and shape (``restrict``: the ``restrict_fraction`` it is traced
    under, so that a patched fraction compiles a program of its own)."""
    search = lambda qubo, tau, ks: jax.lax.map(lambda k: grover_min_stream_traced(qubo, k, tau, config), ks)
    return jax.jit(search)


@functools.cache
def _in_memory(config):
    return jax.jit(jax.vmap(lambda costs, tau, k: grover_min_traced(costs, k, tau, config), in_axes=(None, None, 0)))


def streamed(qubo, config, threshold=jnp.inf, keys=KEYS):
    """Searches one key after another (as the solver runs them: each pass only on an improvement)."""
    restrict = streaming.restrict_fraction(stream.layout(qubo.n_bits))
    return jax.tree.map(np.asarray, _streamed(config, restrict)(qubo, jnp.float64(threshold), keys))


def in_memory(costs, config, threshold=jnp.inf, keys=KEYS):
    return jax.tree.map(np.asarray, _in_memory(config)(jnp.asarray(costs), jnp.float64(threshold), keys))


stream_costs = jax.jit(lambda qubo: stream.stream_costs(stream.stream_tables(qubo)))


CONFIGS = {
    "default": (GasConfig(engine="streaming"), None),
    "paper stop, paper growth": (GasConfig(engine="streaming", stop="cap_failures", growth="paper", patience=3), None),
    "warm start": (GasConfig(engine="streaming"), "median"),
    "depolarizing 0.97": (GasConfig(engine="streaming", fidelity=0.97), None),
    "fixed budget": (GasConfig(engine="streaming", stop="budget", max_queries=200), None),
}


@pytest.mark.parametrize("name, restrict", [(name, None) for name in CONFIGS] + [("default", 0.0), ("default", 1.01)])
def test_streaming_measures_the_counting_engines_strings(rng, monkeypatch, name, restrict):
    """With the same key and costs, every field of every search equals the counting engine's bit for
    bit: with the default switch to restricted passes, with full passes only, restricted only (at 20
    bits, 2000 keys against the analytic engine: ``experiments/benchmark.py``, section streaming)."""
    if restrict is not None:
        monkeypatch.setattr(streaming, "restrict_fraction", lambda shape: restrict)
    config, start = CONFIGS[name]
    sizes = ((11, True), (12, False)) if restrict is None and name == "default" else ((11, True),)
    for n, integer in sizes:
        qubo = random_qubo(rng, n, integer)
        costs = np.asarray(stream_costs(qubo))
        threshold = float(np.median(costs)) if start == "median" else jnp.inf
        keys = KEYS[:30]
        got = streamed(qubo, config, threshold, keys)
        want = in_memory(costs, dataclasses.replace(config, engine="counting"), threshold, keys)
        assert got.streamed.all() and not want.streamed.any()
        for field in want._fields:
            if field != "streamed":
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)


def test_streaming_has_the_analytic_distribution(rng, n=12):
    """Two-sample tests at the 1 % level over 2000 keys against the analytic engine on the same
    costs: success (the true minimum), queries, rounds; the cost reported is the string's.  (At 16
    and 20 bits the benchmark runs it: ``experiments/benchmark.py``, section streaming.)"""
    keys = KEYS
    qubo = random_qubo(rng, n, integer=n == 12)
    costs = np.asarray(stream_costs(qubo))
    got = streamed(qubo, GasConfig(engine="streaming"), keys=keys)
    want = in_memory(costs, GasConfig(), keys=keys)
    assert_same_search_distribution(want, got, costs.min())
    np.testing.assert_array_equal(costs[got.index], got.cost)  # the cost reported is the string's


def test_streaming_marked_counts_equal_brute_force(rng):
    """On a tie-heavy integer QUBO the marked count of every threshold a search visits, by a full
    pass and by a pass restricted to the rows of the threshold before it, is a brute-force count."""
    qubo = random_qubo(rng, 13)
    costs = np.asarray(qg.all_costs(qubo))  # integer entries: all_costs and the stream agree exactly
    source = streaming.QuboStream.of(qubo)
    result = streamed(qubo, GasConfig(engine="streaming"), keys=KEYS[:20])
    marked = jax.jit(lambda tau, previous: source.marked_set(tau, previous))
    first = jax.jit(lambda tau: source.marked_set(tau))
    for i in range(20):
        taus = np.unique(result.threshold_history[i, :int(result.rounds[i])])[::-1]
        previous = first(np.inf)
        assert int(previous.count) == costs.size
        for tau in taus:
            now = marked(tau, previous)
            assert int(now.count) == int(first(tau).count) == int(np.sum(costs < tau))
            rows = (costs < tau).reshape(now.counts.shape[0], -1).sum(axis=1)
            np.testing.assert_array_equal(np.asarray(now.counts), rows)
            np.testing.assert_array_equal(np.asarray(now.cumulative),
                                          np.cumsum(rows.reshape(now.cumulative.shape[0], -1).sum(axis=1)))
            previous = now


@pytest.mark.parametrize("n", [1, 3, 9])
def test_streamed_draws_enumerate_the_marked_and_unmarked_sets_in_index_order(rng, n):
    """The k-th marked (unmarked) string of a stream, k = 0, 1, …, is the k-th index of
    ``costs < τ`` (of its complement) by numpy, with its cost, at every threshold of a tie-heavy QUBO."""
    qubo = random_qubo(rng, n)
    costs = brute_costs = np.asarray(qg.all_costs(qubo))
    source = streaming.QuboStream.of(qubo)
    marked_set = jax.jit(lambda tau: source.marked_set(tau))
    draw = jax.jit(source.draw, static_argnames="inside")
    ranks = jnp.arange(costs.size)
    for tau in np.concatenate([np.unique(costs), [np.inf, -np.inf]]):
        marked = marked_set(tau)
        for want, flag in ((np.flatnonzero(costs < tau), True), (np.flatnonzero(~(costs < tau)), False)):
            index, cost = (np.asarray(part)[:want.size] for part in draw(marked, ranks, inside=flag))
            np.testing.assert_array_equal(index, want)
            np.testing.assert_array_equal(cost, brute_costs[want])


def test_streamed_nan_costs_are_flagged_and_never_marked():
    """A traced QUBO with a NaN entry: the status is nan_costs and no NaN string is the result or
    recorded, as with the costs in memory (NaN read as +inf)."""
    qubo = qg.Qubo(jnp.zeros((5, 5)), jnp.array([1.0, jnp.nan, -1.0, 0.0, 2.0]), jnp.float64(0.0))
    got = streamed(qubo, GasConfig(engine="streaming"), keys=KEYS[:20])
    costs = np.asarray(stream_costs(qubo))
    with_nan = np.where(np.isinf(costs), np.nan, costs)
    want = in_memory(with_nan, GasConfig(engine="counting"), keys=KEYS[:20])
    for field in want._fields:
        if field != "streamed":
            np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)
    assert np.all(got.status == int(qg.search.results.RESULTS.nan_costs))


@pytest.mark.parametrize("n", [22, 26])
def test_stream_bytes_bounds_the_compiled_search(n):
    """``stream_bytes + history_bytes`` ≥ XLA's temporaries and outputs of the compiled search."""
    qubo = qg.make_qubo(jnp.zeros((n, n)), jnp.zeros(n), 0.0)
    config = GasConfig(engine="streaming")
    compiled = jax.jit(lambda q, k: grover_min_stream_traced(q, k, jnp.inf, config)).lower(qubo, KEYS[0]).compile()
    analysis = compiled.memory_analysis()
    used = analysis.temp_size_in_bytes + analysis.output_size_in_bytes
    assert used <= stream.stream_bytes(n) + config.history_bytes(2**n)


def test_grover_min_streams_a_qubo_that_does_not_fit(rng, monkeypatch):
    """A QUBO too large for the analytic engine's table is streamed, and says so; the result is the
    counting engine's; engine='streaming' on a cost vector is the counting engine."""
    qubo = random_qubo(rng, 16, integer=False)
    key = KEYS[0]
    fits = qg.grover_min(qubo, key)
    assert not bool(fits.streamed)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "2600000")  # 16 bits: the analytic table 3.1 MB, the stream 2.2
    auto = qg.grover_min(qubo, key)
    assert bool(auto.streamed)
    costs = stream_costs(qubo)
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    counted = qg.grover_min(costs, key, config=GasConfig(engine="counting"))
    on_vector = qg.grover_min(costs, key, config=GasConfig(engine="streaming"))
    for a, b, c in zip(auto[:-1], counted[:-1], on_vector[:-1]):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        np.testing.assert_array_equal(np.asarray(b), np.asarray(c))
    assert float(auto.cost) == float(np.min(np.asarray(costs)))
    assert float(auto.cost) == pytest.approx(float(fits.cost), rel=1e-14)  # all_costs rounds as its BLAS does


def test_streaming_scale_against_a_numpy_scan(rng):
    """A 22-bit random QUBO searched to the minimum an independent blocked numpy scan finds (30 and 32
    bits: ``experiments/benchmark.py``, section streaming)."""
    n, half = 22, 11
    qubo = random_qubo(rng, n, integer=False)
    Q, q, c = (np.asarray(part) for part in qubo)
    lo = (np.arange(2**half)[:, None] >> np.arange(half)) & 1
    hi = (np.arange(2**half)[:, None] >> np.arange(half)) & 1
    least = np.inf
    for block in np.array_split(np.arange(2**half), 8):  # strings hi·2^11 + lo, by explicit bits
        bits = np.concatenate([np.repeat(lo[None], block.size, 0), np.repeat(hi[block][:, None], 2**half, 1)], 2)
        bits = bits.reshape(-1, n).astype(float)
        least = min(least, float(np.min(np.einsum("si,ij,sj->s", bits, Q, bits, optimize=True) + bits @ q + c)))
    found = [qg.grover_min(qubo, k, config=GasConfig(engine="streaming")) for k in KEYS[:3]]
    assert all(bool(r.streamed) for r in found)
    assert max(abs(float(r.cost) - least) for r in found) <= 1e-9 * abs(least)


def test_streaming_refuses_before_any_work(rng, monkeypatch):
    qubo = random_qubo(rng, 20)
    with pytest.raises(ValueError, match="time_budget"):
        Streaming(time_budget=0)
    with pytest.raises(ValueError, match="time_budget"):
        Streaming(time_budget=float("nan"))
    with pytest.raises(ValueError, match=r"expected to take about .* more than time_budget=1e-06 s"):
        qg.grover_min(qubo, KEYS[0], config=GasConfig(engine=Streaming(time_budget=1e-6)))
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(2**16))
    with pytest.raises(ValueError, match="streaming a window of 20 bits needs .* the memory limit is 65536 bytes"):
        qg.grover_min(qubo, KEYS[0], config=GasConfig(engine="streaming"))
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    with pytest.raises(ValueError, match="could overflow"):   # make_qubo refuses it (|.| sum 4e301 >= 1e300)
        qg.make_qubo(np.full((20, 20), 1e299), np.zeros(20), 0.0)
    huge = qg.Qubo(jnp.full((20, 20), 1e299), jnp.zeros(20), jnp.asarray(0.0))   # built unchecked
    with pytest.raises(ValueError, match="could overflow"):
        qg.grover_min(huge, KEYS[0], config=GasConfig(engine="streaming"))
    with pytest.raises(ValueError, match="could overflow"):   # the stream's own check, on the same rule
        streaming.check_stream(20, Streaming(), "grover_min", qubo=huge)
    with pytest.raises(ValueError, match="more than the streaming engine's 44"):
        streaming.check_stream(45, Streaming(), "grover_min")
    assert Streaming(time_budget=np.int64(3)).time_budget == 3
    with pytest.raises(ValueError, match="time_budget"):
        Streaming(time_budget=True)
    # picked by itself, a window must be expected to finish within AUTO_TIME_BUDGET
    with pytest.raises(ValueError, match=r"expected to take about .*engine=Streaming\(time_budget=None\)"):
        qg.solve(qg.double_integrator_problem(), KEYS[0], qg.QuantGraphConfig(global_bits=20))
    with pytest.raises(TypeError, match="streaming engine"):
        GasConfig(engine="streaming").base_engine.prepare(jnp.zeros(4))


def test_estimate_grows_at_most_with_the_strings():
    """Each bit more costs more, and at most twice as much: full passes double, the rows' work
    at most doubles (constant past 26 bits)."""
    from quantgraph.search.engines import streaming

    seconds = np.array([streaming.estimate_seconds(n) for n in range(12, 45)])
    ratios = seconds[1:] / seconds[:-1]
    assert np.all(ratios > 1.0) and np.all(ratios <= 2.0 + 1e-12)
    assert seconds[-1] > 100 * streaming.AUTO_TIME_BUDGET  # 44 bits: days
