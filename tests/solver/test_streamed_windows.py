"""The solver's streamed windows (engines.Streaming): chosen, or picked when a window does not fit."""

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.search.gas import GasConfig

KEYS = jax.random.split(jax.random.key(4), 3)


def test_streamed_closed_loop_equals_the_counting_engines(monkeypatch):
    """engine='streaming' makes the counting engine's decisions on the paper's double integrator
    (window costs equal to rounding); a window that does not fit is streamed with the analytic
    engine, and solve_batch equals single solves."""
    problem = qg.double_integrator_problem()
    counted = qg.solve(problem, KEYS[0], qg.QuantGraphConfig(gas=GasConfig(engine="counting")))
    config = qg.QuantGraphConfig(gas=GasConfig(engine="streaming"))
    streamed = qg.solve(problem, KEYS[0], config)
    assert np.asarray(streamed.streamed).all() and not np.asarray(counted.streamed).any()
    for field in ("us", "plans", "queries", "rounds", "improved", "fallback", "status", "window_optimal"):
        np.testing.assert_array_equal(np.asarray(getattr(streamed, field)), np.asarray(getattr(counted, field)))
    for field in ("cost", "window_cost", "window_min", "xs"):  # terms of 1e8 (P) cancel: ulps of 1e-8
        np.testing.assert_allclose(np.asarray(getattr(streamed, field)), np.asarray(getattr(counted, field)),
                                   rtol=1e-13, atol=1e-6)
    exhaustive = qg.solve(problem, KEYS[0], config, search="exhaustive")
    np.testing.assert_allclose(float(exhaustive.cost), float(qg.solve(problem, KEYS[0], search="exhaustive").cost),
                               rtol=1e-13)
    batch = qg.solve_batch(problem, KEYS, config)
    for i in range(len(KEYS)):
        single = qg.solve(problem, KEYS[i], config)
        for a, b in zip(jax.tree.leaves(batch), jax.tree.leaves(single)):
            np.testing.assert_array_equal(np.asarray(a)[i], np.asarray(b))

    wide = qg.QuantGraphConfig(global_bits=8)  # 16-bit windows: 3.1 MB of analytic table each
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "2600000")
    auto = qg.solve(problem, KEYS[1], wide)
    assert np.asarray(auto.streamed).all()
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    reference = qg.solve(problem, KEYS[1], qg.QuantGraphConfig(global_bits=8, gas=GasConfig(engine="counting")))
    np.testing.assert_array_equal(np.asarray(auto.plans), np.asarray(reference.plans))
    assert np.mean(np.asarray(auto.window_optimal)) > 0.8


def test_a_changed_memory_limit_recompiles(monkeypatch):
    """The memory limit decides at compile time whether a window streams, so solve and
    solve_batch key their compiled loops by it: lowering it after a run streams the next.
    The windows and the limit of the test above: its streamed solve is compiled once for both."""
    problem = qg.double_integrator_problem()
    config = qg.QuantGraphConfig(global_bits=8)  # 16-bit windows: 3.1 MB of analytic table each
    for run in (lambda: qg.solve(problem, KEYS[2], config), lambda: qg.solve_batch(problem, KEYS[:2], config)):
        monkeypatch.delenv("QUANTGRAPH_MAX_BYTES", raising=False)
        assert not np.asarray(run().streamed).any()
        monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "2600000")  # a window streams (as in the test above)
        assert np.asarray(run().streamed).all()
        monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
        assert not np.asarray(run().streamed).any()


def test_streamed_windows_refuse_what_they_cannot_do(monkeypatch):
    streaming = qg.QuantGraphConfig(global_bits=3, gas=GasConfig(engine="streaming"))
    pole = qg.cart_pole_problem(horizon=8, bits=3)  # a state box: rolled-out windows, no QUBO
    with pytest.raises(ValueError, match="streams QUBO windows only .* use engine='counting'"):
        qg.solve(pole, KEYS[0], streaming)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(2**16))
    with pytest.raises(ValueError, match="does not fit in memory and only QUBO windows stream"):
        qg.solve(qg.cart_pole_problem(horizon=8, bits=6), KEYS[0], qg.QuantGraphConfig(global_bits=6))
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "2600000")  # 16-bit windows stream
    with pytest.raises(ValueError, match="is streamed"):
        qg.solve(qg.double_integrator_problem(), KEYS[0], qg.QuantGraphConfig(global_bits=8),
                 search="straight-through", temperature=1.0)
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    with pytest.raises(ValueError, match=r"expected to take about .* more than time_budget"):
        qg.solve(qg.double_integrator_problem(), KEYS[0], qg.QuantGraphConfig(
            global_bits=12, gas=GasConfig(engine=qg.search.engines.Streaming(time_budget=1e-6))))
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(2**16))
    with pytest.raises(ValueError, match="streaming a window of 16 bits needs"):
        qg.solve(qg.double_integrator_problem(), KEYS[0], qg.QuantGraphConfig(global_bits=8))
