"""Continuous-control reference optima with CasADi (``Opti`` + IPOPT).

* ``open_loop_optimum``: ``min_u Σ_k ℓ_k(x_k, u_k) + φ(x_T)`` over the whole
  horizon on the problem's discrete dynamics, ``u`` continuous within the
  grid's box (and the state box, if any).
* ``receding_horizon_optimum``: the paper's receding-horizon loop with
  continuous controls: each window optimises ``u_t … u_{t+N_c−1}`` with the held
  tail to ``T`` (or to ``t + H``), applies the first input, and the last window
  its whole plan: the ``M → ∞`` limit of the discretised closed loop.

Systems: ``LinearSystem`` and ``CartPole``; costs: ``QuadraticCost``,
``AngleCost`` and sums of them.  A solve that IPOPT does not report as
successful raises ``RuntimeError``; nothing is returned as a number.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .costs import AngleCost, QuadraticCost, SumCost
from .systems import CartPole, LinearSystem


class Reference(NamedTuple):
    """States ``(T+1, n_x)``, controls ``(T, n_u)``, true cost, IPOPT's return status."""

    xs: np.ndarray
    us: np.ndarray
    cost: float
    status: str


def _step(system, x, u):
    """One step of ``system`` on CasADi symbols."""
    import casadi as ca

    if isinstance(system, LinearSystem):
        return ca.mtimes(np.asarray(system.A), x) + ca.mtimes(np.asarray(system.B), u)
    if isinstance(system, CartPole):
        m, M, l, g, dt = (float(np.asarray(v)) for v in (system.pole_mass, system.cart_mass,
                                                         system.half_length, system.gravity, system.dt))
        theta, theta_dot = x[1], x[3]
        total = m + M
        push = (u[0] + m * l * theta_dot**2 * ca.sin(theta)) / total
        theta_acc = (g * ca.sin(theta) - ca.cos(theta) * push) / (l * (4.0 / 3.0 - m * ca.cos(theta) ** 2 / total))
        cart_acc = push - m * l * theta_acc * ca.cos(theta) / total
        acc = ca.vertcat(cart_acc, theta_acc)
        return ca.vertcat(x[0:2] + x[2:4] * dt + acc * dt**2, x[2:4] + acc * dt)
    raise TypeError(f"reference optima support LinearSystem and CartPole, got {type(system).__name__}")


def _terms(cost):
    terms = cost.terms if isinstance(cost, SumCost) else (cost,)
    for term in terms:
        if not isinstance(term, (QuadraticCost, AngleCost)):
            raise TypeError(f"reference optima support QuadraticCost and AngleCost terms, got {type(term).__name__}")
    return terms


def _stage(cost, x, u, k):
    import casadi as ca

    total = 0
    for term in _terms(cost):
        if isinstance(term, QuadraticCost):
            dx, du = x - np.asarray(term.state_ref(k)), u - np.asarray(term.input_ref(k))
            total += ca.mtimes([dx.T, np.asarray(term.state_weight(k)), dx]) + ca.mtimes(
                [du.T, np.asarray(term.input_weight(k)), du])
        else:
            total += _angle(term, x, float(np.asarray(term.weight)))
    return total


def _terminal(cost, x):
    import casadi as ca

    total = 0
    for term in _terms(cost):
        if isinstance(term, QuadraticCost):
            dx = x - np.asarray(term.terminal_ref())
            total += ca.mtimes([dx.T, np.asarray(term.P), dx])
        else:
            total += _angle(term, x, float(np.asarray(term.terminal_weight)))
    return total


def _angle(term, x, weight):
    import casadi as ca

    ref, theta = float(np.asarray(term.reference)), x[term.index]
    return weight * ((np.sin(ref) - ca.sin(theta)) ** 2 + (np.cos(ref) - ca.cos(theta)) ** 2)


def _solve_window(problem, x0, t, n_free, end, initial=None):
    """Optimise ``n_free`` controls from ``x0`` at time ``t`` to ``end`` (held tail)."""
    import casadi as ca

    n_x, n_u = problem.n_states, problem.n_inputs
    opti = ca.Opti()
    U = opti.variable(n_u, n_free)
    lo, hi = np.asarray(problem.grid.u_min), np.asarray(problem.grid.u_max)
    x = ca.DM(np.asarray(x0, dtype=float))
    total = 0
    for k in range(t, end):
        u = U[:, min(k - t, n_free - 1)]
        total += _stage(problem.cost, x, u, k)
        x = _step(problem.system, x, u)
        if problem.state_bounds is not None:
            lower, upper = (np.asarray(b) for b in problem.state_bounds)
            for i in range(n_x):
                if np.isfinite(lower[i]):
                    opti.subject_to(x[i] >= lower[i])
                if np.isfinite(upper[i]):
                    opti.subject_to(x[i] <= upper[i])
    total += _terminal(problem.cost, x)
    for i in range(n_u):
        opti.subject_to(opti.bounded(lo[i], U[i, :], hi[i]))
    opti.minimize(total)
    if initial is not None:
        opti.set_initial(U, np.asarray(initial).T)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                                 "acceptable_tol": 1e-10, "bound_relax_factor": 0.0,
                                                 "honor_original_bounds": "yes"})
    try:
        sol = opti.solve()
    except RuntimeError as err:
        status = opti.stats().get("return_status", "unknown")
        raise RuntimeError(f"IPOPT failed on the window at t={t}: {status}") from err
    status = sol.stats()["return_status"]
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        raise RuntimeError(f"IPOPT did not succeed on the window at t={t}: {status}")
    return np.asarray(sol.value(U)).reshape(n_u, n_free).T, status


def _rollout(problem, us):
    from .solver import trajectory_cost
    from .systems import rollout

    xs = rollout(problem.system, problem.x0, us)
    return np.asarray(xs), float(trajectory_cost(problem, xs, us))


def open_loop_optimum(problem) -> Reference:
    """The full-horizon optimum with continuous controls on the discrete dynamics."""
    us, status = _solve_window(problem, problem.x0, 0, problem.horizon, problem.horizon)
    xs, cost = _rollout(problem, us)
    return Reference(xs, us, cost, status)


def receding_horizon_optimum(problem, control_horizon: int, prediction_horizon: int | None = None) -> Reference:
    """The continuous-control receding-horizon closed loop (same windows as ``solve``)."""
    T, n_c = problem.horizon, control_horizon
    if not 1 <= n_c <= T:
        raise ValueError(f"control_horizon must be in [1, {T}], got {n_c}")
    x = np.asarray(problem.x0, dtype=float)
    applied, statuses = [], []
    for t in range(T - n_c + 1):
        end = T if prediction_horizon is None else min(t + prediction_horizon, T)
        plan, status = _solve_window(problem, x, t, n_c, end)
        statuses.append(status)
        steps = plan if t == T - n_c else plan[:1]
        for u in steps:
            applied.append(u)
            x = np.asarray(problem.system.step(x, u))
    us = np.stack(applied)
    xs, cost = _rollout(problem, us)
    worst = "Solve_Succeeded" if all(s == "Solve_Succeeded" for s in statuses) else "Solved_To_Acceptable_Level"
    return Reference(xs, us, cost, worst)
