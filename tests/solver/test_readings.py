"""The scripts' readings of the paper (docs/paper.md: where the text and the scripts differ) against independent numpy code:
the local stage's next-stage lookahead, windows without the terminal cost, the
double-integrator script's window and its last-stage weight."""

import itertools

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.solver.local import local_costs_traced
from conftest import numpy_paper_step

Q_RUN, R_RUN, P_TERM, TARGET = np.diag([2000.0, 50.0]), 0.1, 1e8 * np.eye(2), np.array([1.0, 0.0])
A_DI, B_DI = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([0.005, 0.1])


def _numpy_greedy(lookahead: str, bits=10, T=12):
    """The double integrator's local stage by enumeration: ``ℓ_k + λ_{k+1}(x_{k+1})``."""
    levels = -5.0 + 10.0 / (2**bits - 1) * np.arange(2**bits)
    x, xs, us, costs = np.zeros(2), [np.zeros(2)], [], []
    for k in range(T):
        nxt = x[None, :] @ A_DI.T + levels[:, None] * B_DI[None, :]
        d = nxt - TARGET
        weight = P_TERM if lookahead == "terminal" or k + 1 == T else Q_RUN
        ahead = np.einsum("si,ij,sj->s", d, weight, d)
        here = (x - TARGET) @ Q_RUN @ (x - TARGET) + R_RUN * levels**2
        local = here + ahead
        costs.append((x.copy(), local))
        u = levels[np.argmin(local)]
        x = A_DI @ x + B_DI * u
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us), costs


@pytest.mark.parametrize("lookahead,q_T", [("terminal", 0.056), ("next-stage", 0.869)])
def test_local_stage_lookahead_matches_a_numpy_greedy_search(lookahead, q_T):
    xs, us, costs = _numpy_greedy(lookahead)
    assert xs[-1, 0] == pytest.approx(q_T, abs=1e-3)  # next-stage: Fig. 3's LS curve ends at ≈ 0.87
    problem = qg.double_integrator_problem(bits=10)
    for k, (x, want) in enumerate(costs):
        got = np.asarray(local_costs_traced(problem, jax.numpy.asarray(x), k, lookahead))
        np.testing.assert_allclose(got, want, rtol=1e-11)
    config = qg.QuantGraphConfig(local_bits=10, local_lookahead=lookahead)
    local = qg.local_stage(problem, jax.random.key(3), config)
    np.testing.assert_allclose(np.asarray(local.us[:, 0]), us, atol=1e-12)  # GroverMin found every argmin
    np.testing.assert_allclose(np.asarray(local.xs), xs, atol=1e-12)


def test_next_stage_lookahead_needs_a_cost_with_a_state_part():
    cost = qg.FunctionCost(lambda x, u, k: x @ x + u @ u, lambda x: x @ x)
    problem = qg.TrajectoryProblem(qg.double_integrator(), cost, qg.ControlGrid(-1, 1, 3), 4, np.zeros(2))
    with pytest.raises(TypeError, match="does not split its stage cost"):
        qg.local_stage(problem, jax.random.key(0), qg.QuantGraphConfig(local_bits=3, local_lookahead="next-stage"))
    with pytest.raises(ValueError, match="local_lookahead must be one of"):
        qg.QuantGraphConfig(local_lookahead="greedy")
    with pytest.raises(TypeError, match="terminal must be True or False"):
        qg.QuantGraphConfig(window_terminal="no")
    with pytest.raises(ValueError, match="needs a local stage"):
        qg.QuantGraphConfig(local_lookahead="next-stage")
    with pytest.raises(ValueError, match="lookahead must be one of"):
        local_costs_traced(qg.double_integrator_problem(), jax.numpy.zeros(2), 0, "greedy")
    with pytest.raises(TypeError, match="terminal must be True or False"):
        qg.window_costs(problem, np.zeros(2), 0, 1, terminal="no")
    with pytest.raises(TypeError, match="terminal must be True or False"):
        qg.plan_cost(problem, np.zeros(2), 0, np.zeros((1, 1)), terminal=1)


def _levels(grid_min, grid_max, bits):
    return grid_min + (grid_max - grid_min) / (2**bits - 1) * np.arange(2**bits)


def _numpy_window(step, stage, terminal_cost, x, t, n_c, T, end, levels, bits, terminal):
    """Every string's window cost by hand: held tail to ``end``, ``φ`` there if ``terminal``."""
    out = []
    for s in range(len(levels) ** n_c):
        plan = [levels[(s >> (bits * j)) & (2**bits - 1)] for j in range(n_c)]
        y, J = x.copy(), 0.0
        for k in range(t, end):
            u = plan[min(k - t, n_c - 1)]
            J += stage(y, u, k)
            y = step(y, u)
        out.append(J + (terminal_cost(y) if terminal else 0.0))
    return np.array(out)


@pytest.mark.parametrize("last_stage_P", [False, True])
def test_double_integrator_script_window_is_the_sum_of_its_own_stage_costs(last_stage_P):
    """N_p = N_c and no φ: ``Σ_{k=t}^{t+N_c−1} ℓ_k(x_k, u_k)``; with the script's 12th model ``Q_11 = P``."""
    T, bits, n_c = 12, 3, 2
    problem = qg.double_integrator_problem(bits=bits, horizon=T, last_stage_terminal_weight=last_stage_P)
    levels = _levels(-5.0, 5.0, bits)

    def stage(x, u, k):
        W = P_TERM if last_stage_P and k == T - 1 else Q_RUN
        return (x - TARGET) @ W @ (x - TARGET) + R_RUN * u**2

    x = np.array([0.4, 0.9])
    for t in (0, 5, T - n_c):
        want = _numpy_window(lambda y, u: A_DI @ y + B_DI * u, stage, None, x, t, n_c, T, t + n_c, levels, bits,
                             terminal=False)
        via_qubo = qg.all_costs(qg.window_qubo(problem, x, t, n_c, prediction_horizon=n_c, terminal=False))
        via_rollout = qg.window_costs(problem, x, t, n_c, prediction_horizon=n_c, terminal=False)
        np.testing.assert_allclose(via_qubo, want, rtol=1e-10)
        np.testing.assert_allclose(via_rollout, want, rtol=1e-10)


def test_cart_pole_script_window_charges_running_costs_only_with_the_held_tail():

    T, bits, n_c = 7, 2, 2
    problem = qg.cart_pole_problem(horizon=T, bits=bits, state_box=False)
    levels = _levels(-10.0, 10.0, bits)
    ang = lambda th: np.sin(th) ** 2 + (1 - np.cos(th)) ** 2
    Qd = np.diag([10, 0.001, 1, 0.001])

    def stage(x, u, k):
        return x @ Qd @ x + (1e-4 if k == T - 1 else 1e-3) * u**2 + 100 * ang(x[1])

    terminal = lambda x: x @ np.diag([3000, 0.01, 1, 0.01]) @ x + 10000 * ang(x[1])
    x = np.array([0.1, 2.8, -0.3, 0.5])
    for t, use_terminal in itertools.product((0, 3, T - n_c), (True, False)):
        want = _numpy_window(numpy_paper_step, stage, terminal, x, t, n_c, T, T, levels, bits, use_terminal)
        got = qg.window_costs(problem, x, t, n_c, terminal=use_terminal)
        np.testing.assert_allclose(got, want, rtol=1e-10)


def test_solver_uses_the_script_window_in_its_receding_horizon_loop():
    """``solve(search="exhaustive")`` with the script's options is the numpy receding-horizon loop
    over ``Σ_{k=t}^{t+1} ℓ_k`` (an asymmetric grid, so that no two strings tie)."""
    T, bits, n_c = 6, 2, 2
    cost = qg.QuadraticCost(Q=Q_RUN, R=R_RUN, P=P_TERM, x_ref=TARGET)
    problem = qg.TrajectoryProblem(qg.double_integrator(0.1), cost, qg.ControlGrid(-5.0, 4.0, bits), T, np.zeros(2))
    config = qg.QuantGraphConfig(global_bits=bits, control_horizon=n_c, prediction_horizon=n_c,
                                 window_terminal=False, policy="cold")
    sol = qg.solve(problem, jax.random.key(0), config, search="exhaustive")
    levels = _levels(-5.0, 4.0, bits)
    stage = lambda y, u, k: (y - TARGET) @ Q_RUN @ (y - TARGET) + R_RUN * u**2
    x, applied = np.zeros(2), []
    for t in range(T - n_c + 1):
        costs = _numpy_window(lambda y, u: A_DI @ y + B_DI * u, stage, None, x, t, n_c, T, t + n_c, levels, bits,
                              terminal=False)
        s = int(np.argmin(costs))
        plan = [levels[(s >> (bits * j)) & 3] for j in range(n_c)]
        for u in (plan if t == T - n_c else plan[:1]):
            applied.append(u)
            x = A_DI @ x + B_DI * u
    np.testing.assert_allclose(np.asarray(sol.us[:, 0]), applied, atol=1e-12)
