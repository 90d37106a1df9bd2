"""The global stage's bits default to the problem grid's (issue 30's trap: ControlGrid(bits=3) ran 24-bit
windows under the old default global_bits=6, with 75x the queries and another answer, silently)."""

import dataclasses

import jax
import numpy as np
import pytest

import quantgraph as qg


def _problem():
    problem = qg.double_integrator_problem(bits=6, horizon=6)
    return dataclasses.replace(problem, grid=qg.ControlGrid(-2.0, 2.0, bits=3))


def test_the_default_config_uses_the_grid_bits():
    problem, key = _problem(), jax.random.key(0)
    default = qg.solve(problem, key)
    explicit = qg.solve(problem, key, qg.QuantGraphConfig(global_bits=3))
    for name in ("us", "cost", "queries", "window_cost", "window_min"):
        np.testing.assert_array_equal(getattr(default, name), getattr(explicit, name))
    costs = np.asarray(qg.window_costs(problem, problem.x0, 0, 2))       # 3 bits × 2 steps
    assert costs.shape == (2**6,)
    np.testing.assert_allclose(float(default.window_min[0]), costs.min(), rtol=1e-14)   # rollouts vs the QUBO
    assert qg.QuantGraphConfig().global_bits is None
    assert qg.QuantGraphConfig().for_problem(problem).global_bits == 3


def test_explicit_global_bits_still_override_the_grid():
    problem = _problem()
    sol = qg.solve(problem, jax.random.key(0), qg.QuantGraphConfig(global_bits=4), search="exhaustive")
    levels = np.linspace(-2.0, 2.0, 2**4)
    assert np.all(np.min(np.abs(np.asarray(sol.us) - levels[None, :]), axis=1) < 1e-12)


def test_batches_and_the_checks_resolve_the_default_too():
    problem, keys = _problem(), jax.random.split(jax.random.key(1), 2)
    batch = qg.solve_batch(problem, keys)
    np.testing.assert_array_equal(batch.us[1], qg.solve(problem, keys[1]).us)
    from quantgraph.solver.config import loop_work

    assert loop_work(problem, qg.QuantGraphConfig())  # sized by 6-bit windows, no error
    with pytest.raises(ValueError, match=r"global_bits=None stands for the problem grid's bits"):
        qg.QuantGraphConfig().bits_per_window(5)
