"""CasADi reference optima against closed forms and against the discretised solver."""

import jax
import numpy as np
import pytest

import quantgraph as qg
import jax.numpy as jnp
from quantgraph.references import continuous as reference
from quantgraph.references.continuous import open_loop_optimum, receding_horizon_optimum
from conftest import NUMPY_STEPS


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


def test_collocation_matches_the_riccati_solution_of_continuous_time_lq():
    """ẋ = A_c x + B_c u, cost (1/dt)∫ eᵀQe + uᵀRu + e_Tᵀ P e_T: J* = e₀ᵀ S(0) e₀ with the
    Riccati ODE −Ṡ = A_cᵀS + S A_c − S B_c (R/dt)⁻¹ B_cᵀ S + Q/dt, S(T) = P."""
    import scipy.integrate

    from quantgraph.references.continuous import continuous_time_optimum

    dt, T = 0.1, 8
    Ac, Bc = np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]])
    Q, R, P, xr = np.diag([20.0, 5.0]), np.array([[0.1]]), 100 * np.eye(2), np.array([1.0, 0.0])
    problem = qg.TrajectoryProblem(qg.LinearSystem.from_continuous(Ac, Bc, dt), qg.QuadraticCost(Q, R, P, xr),
                                   qg.ControlGrid(-1e3, 1e3, 4), T, np.zeros(2))

    def riccati(s, y):
        S = y.reshape(2, 2)
        return -(Ac.T @ S + S @ Ac - S @ Bc @ np.linalg.inv(R / dt) @ Bc.T @ S + Q / dt).ravel()

    S0 = scipy.integrate.solve_ivp(riccati, (T * dt, 0.0), P.ravel(), rtol=1e-12, atol=1e-12).y[:, -1]
    e0 = np.zeros(2) - xr
    ref = continuous_time_optimum(problem, dt=dt, intervals_per_step=8)
    assert ref.status == "Solve_Succeeded"
    np.testing.assert_allclose(ref.cost, e0 @ S0.reshape(2, 2) @ e0, rtol=1e-6)
    assert ref.xs.shape == (T + 1, 2) and ref.us.shape == (T, 1)


def test_collocation_respects_bounds_and_the_window_optimum_bounds_the_grid():
    from quantgraph.references.continuous import continuous_time_optimum, window_optimum

    problem = qg.double_integrator_problem()
    ref = continuous_time_optimum(problem, dt=0.1)
    assert np.all(np.abs(ref.us) <= 5.0) and abs(ref.xs[-1, 0] - 1.0) < 1e-3
    plan, cost, status = window_optimum(problem, problem.x0, 0, 2)
    discrete = qg.window_costs(problem, problem.x0, 0, 2)
    assert np.all(np.abs(plan) <= 5.0) and cost <= float(np.min(discrete))
    with pytest.raises(ValueError, match="dt must be > 0"):
        continuous_time_optimum(problem)
    with pytest.raises(ValueError, match="not the zero-order hold"):
        continuous_time_optimum(qg.TrajectoryProblem(qg.LinearSystem(-np.eye(2), np.ones(2)), problem.cost,
                                                     problem.grid, 3, np.zeros(2)), dt=0.1)


@pytest.mark.parametrize("model", ["paper", "point-mass", "rod"])
def test_casadi_uses_the_solver_s_cart_pole_equations(model, rng):
    """The CasADi references integrate the same model as the JAX solver: both against a
    numpy transcription written by hand (tests/model/test_systems.py)."""
    import casadi as ca

    system = qg.cart_pole(dt=0.1, model=model)
    X, U = ca.MX.sym("x", 4), ca.MX.sym("u", 1)
    step = ca.Function("step", [X, U], [reference._step(system, X, U)])
    ode = ca.Function("ode", [X, U], [reference.continuous_dynamics(system)(X, U)])
    for _ in range(5):
        x, u = rng.normal(size=4) * [1, 3, 2, 4], rng.uniform(-10, 10, size=1)
        by_hand = NUMPY_STEPS[model](x, u[0], dt=0.1)
        np.testing.assert_allclose(np.asarray(step(x, u)).ravel(), by_hand, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(system.step(jnp.asarray(x), jnp.asarray(u)), by_hand, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.asarray(ode(x, u)).ravel(), system.derivative(jnp.asarray(x), jnp.asarray(u)),
                                   rtol=1e-13, atol=1e-13)
