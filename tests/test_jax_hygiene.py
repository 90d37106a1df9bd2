"""JAX hygiene: no recompiles on repeat calls, boxed problems under jit, out-of-range windows,
the float64 policy and the optional extras."""

import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.model.systems import _rollout
from quantgraph.window.rollout import _plan_cost, plan_cost_traced


def _problem(bounds=None):
    return qg.TrajectoryProblem(qg.double_integrator(0.1), qg.QuadraticCost(np.eye(2), 0.1, 10 * np.eye(2)),
                                qg.ControlGrid(-1.0, 1.0, 2), 4, np.array([1.0, 0.0]), state_bounds=bounds)


def test_rollout_and_plan_cost_compile_once_per_shape():
    system, problem = qg.double_integrator(0.1), _problem()
    qg.rollout(system, np.zeros(2), np.zeros((5, 1)))
    qg.plan_cost(problem, np.zeros(2), 0, np.zeros((2, 1)))
    rollouts, plans = _rollout._cache_size(), _plan_cost._cache_size()
    for value in (0.5, -1.0, 2.0):
        qg.rollout(system, np.full(2, value), np.full((5, 1), value))
        qg.plan_cost(problem, np.full(2, value), 1, np.full((2, 1), value))
    assert (_rollout._cache_size(), _plan_cost._cache_size()) == (rollouts, plans)


def test_a_boxed_problem_can_be_built_under_jit_and_vmap():
    x, plan = jnp.array([1.0, 0.0]), jnp.array([[0.5], [-0.5]])

    def cost(upper):
        problem = _problem((-upper, upper))
        return plan_cost_traced(problem, x, 0, plan)

    eager = float(qg.plan_cost(_problem((-jnp.full(2, 5.0), jnp.full(2, 5.0))), x, 0, plan))
    assert float(jax.jit(cost)(jnp.full(2, 5.0))) == pytest.approx(eager, rel=1e-12)
    assert np.isinf(float(jax.jit(cost)(jnp.full(2, 0.9))))  # x_1 leaves the smaller box
    assert np.asarray(jax.vmap(cost)(jnp.stack([jnp.full(2, 5.0), jnp.full(2, 0.9)]))).tolist()[1] == np.inf


@pytest.mark.parametrize("t", [-1, 3, 10])
def test_a_traced_window_start_out_of_range_costs_inf(t):
    problem = _problem()
    costs = jax.jit(lambda t: qg.plan_cost(problem, jnp.zeros(2), t, jnp.zeros((2, 1))))(t)
    assert np.isinf(float(costs))
    assert np.isfinite(float(jax.jit(lambda t: qg.plan_cost(problem, jnp.zeros(2), t, jnp.zeros((2, 1))))(2)))


@pytest.mark.parametrize("t", [-1, 3, 10])
def test_a_traced_window_start_out_of_range_gives_a_qubo_of_inf_costs(t):
    problem = _problem()
    problem = qg.TrajectoryProblem(problem.system, problem.cost, problem.grid, 4, problem.x0)  # no box: a QUBO
    costs = jax.jit(lambda t: qg.all_costs(qg.window_qubo(problem, jnp.zeros(2), t, 2)))
    assert np.all(np.isinf(np.asarray(costs(t))))
    np.testing.assert_allclose(costs(2), qg.window_costs(problem, jnp.zeros(2), 2, 2), rtol=1e-12)
    with pytest.raises(ValueError, match=r"t must be in \[0, T - control_horizon\]"):
        qg.window_qubo(problem, jnp.zeros(2), t, 2)


def test_grover_min_reads_nothing_back_from_the_device_and_flags_nan_there():
    """No host sync in the hot path: a JAX table is not read back to look for NaN; a NaN
    string is never marked and the result says so (a numpy table is still refused)."""
    costs = jnp.asarray(np.random.default_rng(0).normal(size=64))
    jax.block_until_ready(qg.grover_min(costs, jax.random.key(0)))
    with jax.transfer_guard_device_to_host("disallow"):
        clean = qg.grover_min(costs, jax.random.key(1))
        dirty = qg.grover_min(costs.at[int(np.argmin(np.asarray(costs)))].set(jnp.nan), jax.random.key(1))
    assert int(clean.status) == qg.search.results.RESULTS.successful
    assert int(dirty.status) == qg.search.results.RESULTS.nan_costs
    measured = np.asarray(dirty.candidate_costs)[:int(dirty.rounds)]
    assert np.isfinite(float(dirty.cost)) and not np.isnan(measured).any()  # the NaN string reads +inf
    with pytest.raises(ValueError, match="must not contain NaN"):
        qg.grover_min(np.asarray(costs.at[3].set(jnp.nan)), jax.random.key(1))


def _python(code, **env):
    environment = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env={**environment, **env})


def test_float64_is_enabled_unless_the_user_says_otherwise():
    on = _python("import quantgraph, jax; print(jax.config.jax_enable_x64)")
    assert on.stdout.strip() == "True" and "float32" not in on.stderr
    off = _python("import quantgraph, jax; print(jax.config.jax_enable_x64)", JAX_ENABLE_X64="0")
    assert off.stdout.strip() == "False" and "JAX_ENABLE_X64 turns float64 off" in off.stderr


def test_the_core_imports_without_the_extras_and_a_missing_extra_names_its_pip_install():
    core = _python("import sys, quantgraph\n"
                   "print(sorted(m for m in ('qiskit', 'qiskit_aer', 'casadi', 'matplotlib') if m in sys.modules))")
    assert core.stdout.strip() == "[]", core.stderr
    for module, room, extra in (("casadi", "quantgraph.references.continuous", "reference"),
                                ("qiskit", "quantgraph.circuits", "circuits"),
                                ("matplotlib", "quantgraph.studies.plotting", "plot")):
        missing = _python(f"import sys; sys.modules[{module!r}] = None\nimport importlib\n"
                          f"try:\n    importlib.import_module({room!r})\n"
                          "except ImportError as err:\n    print(type(err).__name__, err)")
        assert f"pip install 'quantgraph[{extra}]'" in missing.stdout and "MissingExtra" in missing.stdout, missing


def test_plan_cost_refuses_a_rollout_shorter_than_its_window():
    problem = _problem()
    plan = jnp.zeros((2, 1))
    with pytest.raises(ValueError, match="steps=2 is shorter than the 4 steps"):
        qg.plan_cost(problem, jnp.zeros(2), 0, plan, steps=2)
    with pytest.raises(TypeError, match="steps must be an integer"):
        qg.plan_cost(problem, jnp.zeros(2), 0, plan, steps=2.0)
    assert float(qg.plan_cost(problem, jnp.zeros(2), 2, plan, steps=2)) == float(qg.plan_cost(problem, jnp.zeros(2), 2, plan))
