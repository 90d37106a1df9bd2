"""CasADi reference optima against closed forms and against the discretised solver."""

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.reference import open_loop_optimum, receding_horizon_optimum


def _closed_form_open_loop(A, B, Q, R, P, xr, x0, T):
    """Unconstrained LQ optimum by one linear solve: J(U) = Uᵀ H U + 2 gᵀ U + const."""
    n_x, n_u = B.shape
    Phi = np.zeros((T + 1, n_x, n_x))
    Gam = np.zeros((T + 1, n_x, T * n_u))
    Phi[0] = np.eye(n_x)
    for k in range(T):
        Phi[k + 1] = A @ Phi[k]
        Gam[k + 1] = A @ Gam[k]
        Gam[k + 1][:, k * n_u:(k + 1) * n_u] += B
    H = np.kron(np.eye(T), R)
    g = np.zeros(T * n_u)
    for k in range(T + 1):
        W = P if k == T else Q
        H += Gam[k].T @ W @ Gam[k]
        g += Gam[k].T @ W @ (Phi[k] @ x0 - xr)
    return np.linalg.solve(H, -g).reshape(T, n_u)


def test_open_loop_matches_the_closed_form_quadratic_program():
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    Q, R, P, xr = np.diag([20.0, 5.0]), np.array([[0.1]]), 100 * np.eye(2), np.array([1.0, 0.0])
    problem = qg.TrajectoryProblem(qg.LinearSystem(A, B), qg.QuadraticCost(Q, R, P, xr),
                                   qg.ControlGrid(-1e3, 1e3, 4), 8, np.zeros(2))
    ref = open_loop_optimum(problem)
    truth = _closed_form_open_loop(A, B, Q, R, P, xr, np.zeros(2), 8)
    assert ref.status == "Solve_Succeeded"
    np.testing.assert_allclose(ref.us, truth, atol=1e-6)


def test_bounds_are_respected_and_the_open_loop_optimum_bounds_every_closed_loop():
    problem = qg.double_integrator_problem()
    ref = receding_horizon_optimum(problem, 2)
    assert ref.us.shape == (12, 1)
    assert np.all(ref.us >= -5.0) and np.all(ref.us <= 5.0)
    discrete = qg.solve(problem, jax.random.key(0), qg.QuantGraphConfig(global_bits=6, control_horizon=2),
                        search="exhaustive")
    best = open_loop_optimum(problem)
    assert np.all(best.us >= -5.0) and np.all(best.us <= 5.0)
    # any closed loop is a feasible open-loop control sequence, so the optimum bounds both
    assert best.cost <= ref.cost * (1 + 1e-9) and best.cost <= float(discrete.cost) * (1 + 1e-9)


def test_unsupported_inputs_are_refused():
    cost = qg.FunctionCost(lambda x, u, k: x @ x, lambda x: x @ x)
    problem = qg.TrajectoryProblem(qg.double_integrator(), cost, qg.ControlGrid(-1, 1, 2), 3, np.zeros(2))
    with pytest.raises(TypeError, match="QuadraticCost and AngleCost"):
        open_loop_optimum(problem)
    with pytest.raises(ValueError, match="control_horizon"):
        receding_horizon_optimum(qg.double_integrator_problem(), 0)
