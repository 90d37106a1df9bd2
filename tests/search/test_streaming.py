"""The streaming engine (engines.streaming) against the counting and the analytic engine, brute
force, and its boundary checks."""

import dataclasses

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


def streamed(qubo, config, threshold=jnp.inf, keys=KEYS):
    """Searches one key after another (as the solver runs them: each pass only on an improvement)."""
    run = jax.jit(lambda ks: jax.lax.map(lambda k: grover_min_stream_traced(qubo, k, threshold, config), ks))
    return jax.tree.map(np.asarray, run(keys))


def in_memory(costs, config, threshold=jnp.inf, keys=KEYS):
    run = jax.jit(jax.vmap(lambda k: grover_min_traced(jnp.asarray(costs), k, threshold, config)))
    return jax.tree.map(np.asarray, run(keys))


CONFIGS = {
    "default": (GasConfig(engine="streaming"), None),
    "paper stop, paper growth": (GasConfig(engine="streaming", stop="cap_failures", growth="paper", patience=3), None),
    "warm start": (GasConfig(engine="streaming"), "median"),
    "depolarizing 0.97": (GasConfig(engine="streaming", fidelity=0.97), None),
    "fixed budget": (GasConfig(engine="streaming", stop="budget", max_queries=200), None),
}


@pytest.mark.parametrize("name, restrict", [(name, streaming.RESTRICT) for name in CONFIGS]
                         + [("default", 0.0), ("default", 1.01)])
def test_streaming_measures_the_counting_engines_strings(rng, monkeypatch, name, restrict):
    """With the same key and costs, every field of every search equals the counting engine's bit for
    bit: with the default switch to restricted passes, with full passes only, restricted only."""
    monkeypatch.setattr(streaming, "RESTRICT", restrict)
    config, start = CONFIGS[name]
    for n, integer in ((11, True), (12, False)) + (((20, False),) if restrict == streaming.RESTRICT and name == "default" else ()):
        qubo = random_qubo(rng, n, integer)
        costs = np.asarray(jax.jit(lambda q: stream.stream_costs(stream.stream_tables(q)))(qubo))
        threshold = float(np.median(costs)) if start == "median" else jnp.inf
        keys = KEYS[:50] if n < 20 else KEYS[:5]
        got = streamed(qubo, config, threshold, keys)
        want = in_memory(costs, dataclasses.replace(config, engine="counting"), threshold, keys)
        assert got.streamed.all() and not want.streamed.any()
        for field in want._fields:
            if field != "streamed":
                np.testing.assert_array_equal(getattr(got, field), getattr(want, field), err_msg=field)


@pytest.mark.parametrize("n", [12, 16])
def test_streaming_has_the_analytic_distribution(rng, n):
    """Two-sample tests at the 1 % level over 2000 keys against the analytic engine on the same
    costs: success (the true minimum), queries, rounds; the cost reported is the string's.  (At 20
    bits the benchmark runs it: ``experiments/benchmark.py``, section streaming.)"""
    keys = KEYS
    qubo = random_qubo(rng, n, integer=n == 12)
    costs = np.asarray(jax.jit(lambda q: stream.stream_costs(stream.stream_tables(q)))(qubo))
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
            np.testing.assert_array_equal(np.asarray(now.cumulative), np.cumsum((costs < tau).reshape(
                now.cumulative.shape[0], -1).sum(axis=1)))
            previous = now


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
    costs = jax.jit(lambda q: stream.stream_costs(stream.stream_tables(q)))(qubo)
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    counted = qg.grover_min(costs, key, config=GasConfig(engine="counting"))
    on_vector = qg.grover_min(costs, key, config=GasConfig(engine="streaming"))
    for a, b, c in zip(auto[:-1], counted[:-1], on_vector[:-1]):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        np.testing.assert_array_equal(np.asarray(b), np.asarray(c))
    assert float(auto.cost) == float(np.min(np.asarray(costs)))
    assert float(auto.cost) == pytest.approx(float(fits.cost), rel=1e-14)  # all_costs rounds as its BLAS does


def test_streaming_scale_against_a_numpy_scan(rng):
    """A 24-bit random QUBO searched to the minimum an independent blocked numpy scan finds."""
    n = 24
    qubo = random_qubo(rng, n, integer=False)
    Q, q, c = (np.asarray(part) for part in qubo)
    lo = (np.arange(2**12)[:, None] >> np.arange(12)) & 1
    hi = (np.arange(2**12)[:, None] >> np.arange(12)) & 1
    least = np.inf
    for block in np.array_split(np.arange(2**12), 16):  # strings hi·2^12 + lo, by explicit bits
        bits = np.concatenate([np.repeat(lo[None], block.size, 0), np.repeat(hi[block][:, None], 2**12, 1)], 2)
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
    huge = qg.make_qubo(np.full((20, 20), 1e299), np.zeros(20), 0.0)
    with pytest.raises(ValueError, match="could overflow"):
        qg.grover_min(huge, KEYS[0], config=GasConfig(engine="streaming"))
    with pytest.raises(ValueError, match="62 an index can hold"):
        streaming.check_stream(63, Streaming(), "grover_min")
    with pytest.raises(TypeError, match="streaming engine"):
        GasConfig(engine="streaming").base_engine.prepare(jnp.zeros(4))
