"""Differentiable-ready: jax.grad of a window cost against central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.window.qubo import window_qubo_traced
from quantgraph.window.rollout import plan_cost, window_costs_traced

INDEX = 2345  # a fixed string of the 12-bit window


def _window_cost(A, B, Q, R, x, via):
    cost = qg.QuadraticCost(Q, R, 1e3 * jnp.eye(2), jnp.array([1.0, 0.0]))
    problem = qg.TrajectoryProblem(qg.LinearSystem(A, B), cost, qg.ControlGrid(-5.0, 5.0, 6), 12,
                                   jnp.zeros(2))
    if via == "qubo":
        qubo = window_qubo_traced(problem, x, 3, 2)
        return qg.evaluate(qubo, qg.bits_from_index(INDEX, 12))
    if via == "window_costs":  # every string's rollout, differentiated at one of them
        return window_costs_traced(problem, x, 3, 2)[INDEX]
    plan = problem.grid.controls_from_index(INDEX, 2)
    return plan_cost(problem, x, 3, plan)


BASE = dict(A=jnp.array([[1.0, 0.1], [0.0, 1.0]]), B=jnp.array([[0.005], [0.1]]),
            Q=jnp.diag(jnp.array([20.0, 5.0])), R=jnp.array([[0.1]]), x=jnp.array([0.2, -0.4]))


@pytest.mark.parametrize("via", ["qubo", "rollout", "window_costs"])
@pytest.mark.parametrize("wrt", ["A", "B", "Q", "R", "x"])
def test_gradient_matches_finite_differences(via, wrt):
    def f(value):
        args = dict(BASE, **{wrt: value})
        return _window_cost(args["A"], args["B"], args["Q"], args["R"], args["x"], via)

    value = BASE[wrt]
    grad = np.asarray(jax.grad(f)(value))
    fd = np.zeros(value.shape)
    h = 1e-6
    for idx in np.ndindex(value.shape):
        e = jnp.zeros(value.shape).at[idx].set(h)
        fd[idx] = (float(f(value + e)) - float(f(value - e))) / (2 * h)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()))
