"""Dynamic programming over the merged trajectory tree against brute-force enumeration."""

import numpy as np
import pytest
from conftest import numpy_window_costs, random_spd

import quantgraph as qg
from quantgraph.references.dp import TooManyStates, dynamic_programming


def _brute_force(problem, A, B, Q, R, P, xr, T, bits, lo, hi):
    n_x, n_u = B.shape
    costs = numpy_window_costs(A, B, np.repeat(Q[None], T, 0), np.repeat(R[None], T, 0), P,
                               np.repeat(xr[None], T + 1, 0), np.zeros((T, n_u)), np.asarray(problem.x0),
                               0, T, T, bits, lo, hi)
    return costs.min()


@pytest.mark.parametrize("case", range(12))
def test_dp_equals_the_brute_force_monolithic_optimum(rng, case):
    n_x, n_u, bits, T = 2 + case % 2, 1 + case % 3 // 2, 1 + case % 3, 2 + case % 3
    if bits * n_u * T > 14:
        bits = 1
    A = np.eye(n_x) + 0.2 * rng.normal(size=(n_x, n_x))
    B = rng.normal(size=(n_x, n_u))
    Q, R, P = random_spd(rng, n_x), random_spd(rng, n_u, 0.1), random_spd(rng, n_x, 5.0)
    xr = rng.normal(size=n_x)
    lo, hi = -np.ones(n_u), np.ones(n_u)
    problem = qg.TrajectoryProblem(qg.LinearSystem(A, B), qg.QuadraticCost(Q, R, P, xr),
                                   qg.ControlGrid(lo, hi, bits), T, rng.normal(size=n_x))
    res = dynamic_programming(problem)
    truth = _brute_force(problem, A, B, Q, R, P, xr, T, bits, lo, hi)
    np.testing.assert_allclose(res.cost, truth, rtol=1e-10)
    xs = qg.rollout(problem.system, problem.x0, res.us)
    np.testing.assert_allclose(float(qg.trajectory_cost(problem, xs, res.us)), res.cost, rtol=1e-10)
    L = 2 ** (bits * n_u)
    assert res.evaluations == sum(s * L for s in res.states[:-1])


def test_double_integrator_states_merge_on_the_lattice():
    problem = qg.double_integrator_problem(bits=2, horizon=5)
    res = dynamic_programming(problem)
    # levels l_j in {0..3}: velocity ∝ Σ l_j, position ∝ Σ (2(k−1−j)+1) l_j; 46 distinct pairs at k = 3
    assert res.states == (1, 4, 16, 46, 103, 196)
    A, B = np.asarray(problem.system.A), np.asarray(problem.system.B)
    truth = _brute_force(problem, A, B, np.diag([2000.0, 50.0]), np.array([[0.1]]), 1e8 * np.eye(2),
                         np.array([1.0, 0.0]), 5, 2, np.array([-5.0]), np.array([5.0]))
    np.testing.assert_allclose(res.cost, truth, rtol=1e-10)


def test_nonlinear_states_do_not_merge_and_big_trees_are_refused():
    problem = qg.cart_pole_problem(horizon=3, bits=2)
    res = dynamic_programming(problem)
    assert res.states == (1, 4, 16, 64)  # the whole tree
    with pytest.raises(TooManyStates, match="max_expansions=100"):
        dynamic_programming(qg.cart_pole_problem(horizon=6, bits=3), max_expansions=100)
    with pytest.raises(TypeError, match="TrajectoryProblem"):
        dynamic_programming("problem")
