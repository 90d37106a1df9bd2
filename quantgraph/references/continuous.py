"""Continuous-control reference optima with CasADi (``Opti`` + IPOPT).

* ``open_loop_optimum``: ``min_u Σ_k ℓ_k(x_k, u_k) + φ(x_T)`` over the whole
  horizon on the problem's discrete dynamics, ``u`` continuous within the
  grid's box (and the state box, if any).
* ``receding_horizon_optimum``: the paper's receding-horizon loop with
  continuous controls: each window optimises ``u_t … u_{t+N_c−1}`` with the held
  tail to ``T`` (or to ``t + H``), applies the first input, and the last window
  its whole plan: the ``M → ∞`` limit of the discretised closed loop;
  ``window_optimum`` is one of its windows.
* ``continuous_time_optimum``: the ODE ``ẋ = f(x, u)`` (the cart pole's, or the
  LTI system's recovered from its zero-order hold) by Hermite–Simpson direct
  collocation, the running cost integrated: ``(1/dt)∫ℓ ds + φ(x(T·dt))``.

Systems: ``LinearSystem`` and ``CartPole``; costs: ``QuadraticCost``,
``AngleCost`` and sums of them.  A solve that IPOPT does not report as
successful raises ``SolveError`` (``RESULTS.reference_failed``, a ``RuntimeError``);
nothing is returned as a number.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quantgraph._checks import check_int
from quantgraph._extras import require
from quantgraph.model.costs import AngleCost, QuadraticCost, SumCost
from quantgraph.model.systems import CartPole, LinearSystem, MathOps
from quantgraph.search.results import RESULTS, SolveError

require("casadi", "reference", "quantgraph.references.continuous (the CasADi optima)")


class Reference(NamedTuple):
    """States ``(T+1, n_x)``, controls ``(T, n_u)``, true cost, IPOPT's return status."""

    xs: np.ndarray
    us: np.ndarray
    cost: float
    status: str


def _casadi_ops():
    import casadi as ca

    return MathOps(ca.sin, ca.cos, lambda parts: ca.vertcat(*parts))


def _cart_pole_params(system):
    """``(m, M, l, g)`` as floats (CasADi symbols do not mix with JAX arrays)."""
    return tuple(float(np.asarray(v)) for v in system.params)


def _step(system, x, u):
    """One step of ``system`` on CasADi symbols (the cart pole's own equations, via ``MathOps``)."""
    import casadi as ca

    if isinstance(system, LinearSystem):
        return ca.mtimes(np.asarray(system.A), x) + ca.mtimes(np.asarray(system.B), u)
    if isinstance(system, CartPole):
        return system.step(x, u, _casadi_ops(), _cart_pole_params(system), float(np.asarray(system.dt)))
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
    sol, status = _ipopt(opti, f"the window at t={t}")
    return np.asarray(sol.value(U)).reshape(n_u, n_free).T, float(sol.value(total)), status


def _ipopt(opti, what: str):
    """Solve with strict bounds; anything but success raises ``SolveError``."""
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "sb": "yes", "tol": 1e-10,
                                                 "acceptable_tol": 1e-10, "bound_relax_factor": 0.0,
                                                 "honor_original_bounds": "yes", "max_iter": 3000})
    try:
        sol = opti.solve()
    except RuntimeError as err:
        status = opti.stats().get("return_status", "unknown")
        raise SolveError(RESULTS.reference_failed, f"IPOPT failed on {what}: {status}") from err
    status = sol.stats()["return_status"]
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        raise SolveError(RESULTS.reference_failed, f"IPOPT did not succeed on {what}: {status}")
    return sol, status


def window_optimum(problem, x, t: int, control_horizon: int, prediction_horizon: int | None = None,
                   initial=None):
    """The continuous-control optimum of one window (the objective ``solve`` searches),
    IPOPT started from ``initial`` (a plan ``(N_c, n_u)``) or from zero input.

    Returns ``(plan (N_c, n_u), window cost, status)``.
    """
    T = problem.horizon
    if not 0 <= t <= T - control_horizon:
        raise ValueError(f"t must be in [0, {T - control_horizon}] for control_horizon={control_horizon}, got {t}")
    end = T if prediction_horizon is None else min(t + prediction_horizon, T)
    return _solve_window(problem, x, t, control_horizon, end, initial)


def _rollout(problem, us):
    from quantgraph.model.problem import trajectory_cost
    from quantgraph.model.systems import rollout

    xs = rollout(problem.system, problem.x0, us)
    return np.asarray(xs), float(trajectory_cost(problem, xs, us))


def open_loop_optimum(problem, initial=None) -> Reference:
    """The full-horizon optimum with continuous controls on the discrete dynamics,
    IPOPT started from controls ``initial`` ``(T, n_u)`` or from zero input."""
    us, _, status = _solve_window(problem, problem.x0, 0, problem.horizon, problem.horizon, initial)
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
        plan, _, status = _solve_window(problem, x, t, n_c, end)
        statuses.append(status)
        steps = plan if t == T - n_c else plan[:1]
        for u in steps:
            applied.append(u)
            x = np.asarray(problem.system.step(x, u))
    us = np.stack(applied)
    xs, cost = _rollout(problem, us)
    worst = "Solve_Succeeded" if all(s == "Solve_Succeeded" for s in statuses) else "Solved_To_Acceptable_Level"
    return Reference(xs, us, cost, worst)


def continuous_dynamics(system, dt: float | None = None):
    """``ẋ = f(x, u)`` on CasADi symbols: the cart pole's ODE, or ``A_c x + B_c u`` of a
    ``LinearSystem`` recovered from its zero-order hold with step ``dt``:
    ``[[A_c, B_c], [0, 0]]·dt = log [[A, B], [0, I]]`` (principal logarithm)."""
    import casadi as ca

    if isinstance(system, CartPole):
        ops, params = _casadi_ops(), _cart_pole_params(system)
        return lambda x, u: system.derivative(x, u, ops, params)
    if not isinstance(system, LinearSystem):
        raise TypeError(f"reference optima support LinearSystem and CartPole, got {type(system).__name__}")
    if dt is None or not float(dt) > 0:
        raise ValueError(f"a LinearSystem needs its step dt > 0 to recover the ODE, got {dt!r}")
    import scipy.linalg

    A, B = np.asarray(system.A), np.asarray(system.B)
    n, m = B.shape
    block = np.block([[A, B], [np.zeros((m, n)), np.eye(m)]])
    log = scipy.linalg.logm(block) / float(dt)
    if np.max(np.abs(np.imag(log))) > 1e-9 or np.max(np.abs(log[n:])) > 1e-9:
        raise ValueError("this LinearSystem is not the zero-order hold of a real ODE with step dt "
                         "(its matrix logarithm is complex or has a non-zero input block); pass "
                         "dynamics=lambda x, u: ... instead")
    Ac, Bc = np.real(log[:n, :n]), np.real(log[:n, n:])
    return lambda x, u: ca.mtimes(Ac, x) + ca.mtimes(Bc, u)


def continuous_time_optimum(problem, dt: float | None = None, dynamics=None,
                            intervals_per_step: int = 4, initial: np.ndarray | None = None) -> Reference:
    """The continuous-time optimum by direct (Hermite–Simpson) collocation.

    Minimises ``(1/dt) ∫₀^{T·dt} ℓ_{⌊s/dt⌋}(x(s), u(s)) ds + φ(x(T·dt))`` (the
    discrete cost's sum, as a Riemann sum with step ``dt``, in the limit) subject
    to ``ẋ = f(x, u)``, the control box at every node and midpoint and the state
    box at every node, on ``T·K`` intervals (``K = intervals_per_step``), with ``u``
    continuous and piecewise linear between a node and its midpoint.

    Args:
      problem: a ``TrajectoryProblem`` on a ``LinearSystem`` or ``CartPole``.
      dt: the step; a ``CartPole`` knows its own, a ``LinearSystem`` needs it.
      dynamics: ``f(x, u)`` on CasADi symbols (default ``continuous_dynamics``).
      intervals_per_step: ``K``.
      initial: optional controls ``(T, n_u)`` to start IPOPT from (the state guess
        is their discrete rollout); the default starts from zero input.

    Returns:
      ``Reference`` with ``xs`` at ``s = k·dt`` (``(T+1, n_x)``), ``us`` the
      controls there (``(T, n_u)``), ``cost`` the collocated objective, the status.
    """
    import casadi as ca

    if isinstance(problem.system, CartPole):
        dt = float(np.asarray(problem.system.dt)) if dt is None else float(dt)
    if dt is None or not float(dt) > 0:
        raise ValueError(f"dt must be > 0 (the step of the discrete problem), got {dt!r}")
    check_int("intervals_per_step", intervals_per_step, 1)
    f = continuous_dynamics(problem.system, dt) if dynamics is None else dynamics
    T, K, n_x, n_u = problem.horizon, intervals_per_step, problem.n_states, problem.n_inputs
    N, h = T * K, float(dt) / intervals_per_step
    opti = ca.Opti()
    X, U, Um = opti.variable(n_x, N + 1), opti.variable(n_u, N + 1), opti.variable(n_u, N)
    Xm = opti.variable(n_x, N)
    opti.subject_to(X[:, 0] == np.asarray(problem.x0, dtype=float))
    total = 0
    for i in range(N):
        k = i // K
        x0, x1, xm, u0, u1, um = X[:, i], X[:, i + 1], Xm[:, i], U[:, i], U[:, i + 1], Um[:, i]
        f0, f1, fm = f(x0, u0), f(x1, u1), f(xm, um)
        opti.subject_to(xm == (x0 + x1) / 2 + h / 8 * (f0 - f1))
        opti.subject_to(x1 == x0 + h / 6 * (f0 + 4 * fm + f1))
        total += h / 6 * (_stage(problem.cost, x0, u0, k) + 4 * _stage(problem.cost, xm, um, k)
                          + _stage(problem.cost, x1, u1, k)) / float(dt)
    total += _terminal(problem.cost, X[:, N])
    lo, hi = np.asarray(problem.grid.u_min), np.asarray(problem.grid.u_max)
    for i in range(n_u):
        opti.subject_to(opti.bounded(lo[i], U[i, :], hi[i]))
        opti.subject_to(opti.bounded(lo[i], Um[i, :], hi[i]))
    if problem.state_bounds is not None:
        lower, upper = (np.asarray(b) for b in problem.state_bounds)
        for j in range(n_x):
            if np.isfinite(lower[j]) or np.isfinite(upper[j]):
                opti.subject_to(opti.bounded(lower[j], X[j, :], upper[j]))
    if initial is not None:
        us0 = np.asarray(initial, dtype=float).reshape(T, n_u)
        xs0 = np.asarray(_rollout(problem, us0)[0])
        fine = np.repeat(us0, K, axis=0)
        opti.set_initial(U, np.vstack([fine, fine[-1:]]).T)
        opti.set_initial(Um, fine.T)
        s = np.linspace(0, T, N + 1)
        opti.set_initial(X, np.stack([np.interp(s, np.arange(T + 1), xs0[:, j]) for j in range(n_x)]))
        opti.set_initial(Xm, np.stack([np.interp(s[:-1] + 0.5 / K, np.arange(T + 1), xs0[:, j])
                                       for j in range(n_x)]))
    opti.minimize(total)
    sol, status = _ipopt(opti, "the collocation problem")
    xs = np.asarray(sol.value(X)).reshape(n_x, N + 1).T[::K]
    us = np.asarray(sol.value(U)).reshape(n_u, N + 1).T[:-1:K]
    return Reference(xs, us, float(sol.value(total)), status)
