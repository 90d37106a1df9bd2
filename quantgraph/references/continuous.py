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
``AngleCost`` and sums of them, evaluated by their own ``step``/``stage``/``terminal``
code on CasADi's ``model.ops`` (no second transcription); the windows are
``window.spec.Window``'s.  A solve that IPOPT does not report as
successful raises ``SolveError`` (``RESULTS.reference_failed``, a ``RuntimeError``);
nothing is returned as a number.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from quantgraph._checks import check_int
from quantgraph._extras import require
from quantgraph.model.costs import AngleCost, QuadraticCost, SumCost
from quantgraph.model.ops import MathOps, numeric_twin
from quantgraph.model.systems import CartPole, LinearSystem
from quantgraph.search.results import RESULTS, SolveError
from quantgraph.window.spec import Window, as_window

require("casadi", "reference", "quantgraph.references.continuous (the CasADi optima)")


class Reference(NamedTuple):
    """States ``(T+1, n_x)``, controls ``(T, n_u)``, true cost, IPOPT's return status."""

    xs: np.ndarray
    us: np.ndarray
    cost: float
    status: str


def _casadi_ops() -> MathOps:
    import casadi as ca

    return MathOps(ca.sin, ca.cos, lambda parts: ca.vertcat(*parts), ca.mtimes,
                   lambda d, W: ca.mtimes([d.T, W, d]), ca.exp, ca.tanh, ca.sqrt, ca.fabs, ca.atan2,
                   lambda x, low, high: ca.fmin(ca.fmax(x, low), high), ca.if_else)


class _Twin(NamedTuple):
    """The problem's system and cost with numpy leaves, and the CasADi ops to evaluate them on:
    the same ``step``/``stage``/``terminal`` code the JAX kernels run (``model.ops``)."""

    system: object
    cost: object
    ops: MathOps

    def step(self, x, u):
        return self.system.step(x, u, self.ops)

    def stage(self, x, u, k):
        return self.cost.stage(x, u, k, self.ops)

    def terminal(self, x):
        return self.cost.terminal(x, self.ops)


def _twin(problem, with_system: bool = True) -> _Twin:
    """The CasADi twin (``with_system=False``: the cost only, for user-given dynamics)."""
    system, cost = problem.system, problem.cost
    if with_system and not isinstance(system, (LinearSystem, CartPole)):
        _check_traceable(problem)
    for term in (cost.terms if isinstance(cost, SumCost) else (cost,)):
        if not isinstance(term, (QuadraticCost, AngleCost)):
            raise TypeError(f"reference optima support QuadraticCost and AngleCost terms, got {type(term).__name__}")
    return _Twin(numeric_twin(system) if with_system else None, numeric_twin(cost), _casadi_ops())


def _check_traceable(problem) -> None:
    """A system of one's own must be written on ``ops`` (``@quantgraph.system``) for CasADi to trace
    it: refused with the reason otherwise."""
    import casadi as ca

    system = problem.system
    try:
        nxt = numeric_twin(system).step(ca.MX.sym("x", problem.n_states), ca.MX.sym("u", problem.n_inputs),
                                        _casadi_ops())
        shape = nxt.shape
    except Exception as err:   # whatever the user's step raises on symbols
        raise TypeError(f"the reference optima trace {type(system).__name__}.step(x, u, ops) with CasADi symbols, "
                        f"and it failed ({type(err).__name__}: {err}); write step on ops (ops.sin, ops.cos, "
                        "ops.exp, ops.stack, ops.matvec, ...: quantgraph.MathOps), not on jax.numpy") from None
    if tuple(shape) != (problem.n_states, 1):
        raise TypeError(f"{type(system).__name__}.step returned shape {tuple(shape)} on CasADi symbols, expected "
                        f"({problem.n_states},)")


def _solve_window(problem, x0, t, window: Window, initial=None):
    """Optimise the ``N_c`` controls of ``window`` from ``x0`` at time ``t`` (``window.spec``)."""
    import casadi as ca

    twin = _twin(problem)
    n_x, n_u, n_free = problem.n_states, problem.n_inputs, window.control_horizon
    opti = ca.Opti()
    U = opti.variable(n_u, n_free)
    lo, hi = np.asarray(problem.grid.u_min), np.asarray(problem.grid.u_max)
    x = ca.DM(np.asarray(x0, dtype=float))
    total = 0
    for k in range(t, window.end(t, problem.horizon)):
        u = U[:, window.plan_row(k - t)]
        total += twin.stage(x, u, k)
        x = twin.step(x, u)
        if problem.state_bounds is not None:
            lower, upper = (np.asarray(b) for b in problem.state_bounds)
            for i in range(n_x):
                if np.isfinite(lower[i]):
                    opti.subject_to(x[i] >= lower[i])
                if np.isfinite(upper[i]):
                    opti.subject_to(x[i] <= upper[i])
    if window.terminal:
        total += twin.terminal(x)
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


def window_optimum(problem, x, t: int, control_horizon: int | Window, prediction_horizon: int | None = None,
                   initial=None, terminal: bool = True):
    """The continuous-control optimum of one window (the objective ``solve`` searches:
    ``window.spec``; ``control_horizon`` an ``N_c`` or a ``Window``), IPOPT started from
    ``initial`` (a plan ``(N_c, n_u)``) or from zero input.

    Returns ``(plan (N_c, n_u), window cost, status)``.
    """
    window = as_window(control_horizon, prediction_horizon, terminal)
    window.check(problem, t)
    return _solve_window(problem, x, int(t), window, initial)


def _rollout(problem, us):
    from quantgraph.model.problem import trajectory_cost
    from quantgraph.model.systems import rollout

    xs = rollout(problem.system, problem.x0, us)
    return np.asarray(xs), float(trajectory_cost(problem, xs, us))


def open_loop_optimum(problem, initial=None) -> Reference:
    """The full-horizon optimum with continuous controls on the discrete dynamics,
    IPOPT started from controls ``initial`` ``(T, n_u)`` or from zero input."""
    us, _, status = _solve_window(problem, problem.x0, 0, Window(problem.horizon), initial)
    xs, cost = _rollout(problem, us)
    return Reference(xs, us, cost, status)


def receding_horizon_optimum(problem, control_horizon: int | Window, prediction_horizon: int | None = None,
                             terminal: bool = True) -> Reference:
    """The continuous-control receding-horizon closed loop (the same windows as ``solve``)."""
    window = as_window(control_horizon, prediction_horizon, terminal)
    T = problem.horizon
    window.check(problem, 0)
    x = np.asarray(problem.x0, dtype=float)
    applied, statuses = [], []
    starts = window.starts(T)
    for t in starts:
        plan, _, status = _solve_window(problem, x, t, window)
        statuses.append(status)
        steps = plan if t == starts[-1] else plan[:1]
        for u in steps:
            applied.append(u)
            x = np.asarray(problem.system.step(x, u))
    us = np.stack(applied)
    xs, cost = _rollout(problem, us)
    worst = "Solve_Succeeded" if all(s == "Solve_Succeeded" for s in statuses) else "Solved_To_Acceptable_Level"
    return Reference(xs, us, cost, worst)


def _draws(name: str, draws, rows: int, n_x: int) -> np.ndarray:
    """Given noise draws ``(rows, n_x)`` (``None``: zeros), checked."""
    if draws is None:
        return np.zeros((rows, n_x))
    out = np.asarray(draws, dtype=float)
    if out.shape != (rows, n_x):
        raise ValueError(f"{name} must be draws of shape ({rows}, {n_x}) (one row per "
                         f"{'step' if name == 'process' else 'window'}), got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} draws must be finite (no NaN or inf)")
    return out


def receding_horizon_closed_loop(problem, control_horizon: int | Window, prediction_horizon: int | None = None,
                                 terminal: bool = True, plant=None, process=None, measured=None) -> Reference:
    """``receding_horizon_optimum`` run apart from its model, under given noise draws (the loop of
    ``solver.feedback`` with IPOPT's continuous windows): window ``t`` plans on ``problem.system``
    from the measured state ``y_t = x_t + v_t`` (``v_t = measured[t]``, ``(W, n_x)``), its first
    input (the last window's whole plan) drives ``plant`` (``None``: the model), and
    ``x_{k+1} = plant.step(x_k, u_k) + w_k`` (``w_k = process[k]``, ``(T, n_x)``); ``None`` draws
    are zeros.  Returns the true states, the applied inputs, their cost ``J(xs, us)`` and the
    worst IPOPT status; a window IPOPT fails on raises ``SolveError``."""
    from quantgraph.model.problem import trajectory_cost

    window = as_window(control_horizon, prediction_horizon, terminal)
    T, n_x = problem.horizon, problem.n_states
    window.check(problem, 0)
    starts = window.starts(T)
    plant = problem.system if plant is None else plant
    if (plant.n_states, plant.n_inputs) != (n_x, problem.n_inputs):
        raise ValueError(f"plant must have the model's sizes (n_states = {n_x}, n_inputs = {problem.n_inputs}), "
                         f"got n_states = {plant.n_states}, n_inputs = {plant.n_inputs}")
    w, v = _draws("process", process, T, n_x), _draws("measured", measured, len(starts), n_x)
    x = np.asarray(problem.x0, dtype=float)
    xs, applied, statuses = [x], [], []
    for i, t in enumerate(starts):
        plan, _, status = _solve_window(problem, x + v[i], t, window)
        statuses.append(status)
        for u in (plan if t == starts[-1] else plan[:1]):
            x = np.asarray(plant.step(x, u), dtype=float) + w[len(applied)]
            applied.append(u)
            xs.append(x)
    xs, us = np.stack(xs), np.stack(applied)
    worst = "Solve_Succeeded" if all(s == "Solve_Succeeded" for s in statuses) else "Solved_To_Acceptable_Level"
    return Reference(xs, us, float(trajectory_cost(problem, xs, us)), worst)


def continuous_dynamics(system, dt: float | None = None):
    """``ẋ = f(x, u)`` on CasADi symbols: the cart pole's ODE, or ``A_c x + B_c u`` of a
    ``LinearSystem`` recovered from its zero-order hold with step ``dt``:
    ``[[A_c, B_c], [0, 0]]·dt = log [[A, B], [0, I]]`` (principal logarithm)."""
    import casadi as ca

    if isinstance(system, CartPole):
        twin, ops = numeric_twin(system), _casadi_ops()
        return lambda x, u: twin.derivative(x, u, ops)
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
    twin = _twin(problem, with_system=dynamics is None)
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
        total += h / 6 * (twin.stage(x0, u0, k) + 4 * twin.stage(xm, um, k) + twin.stage(x1, u1, k)) / float(dt)
    total += twin.terminal(X[:, N])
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
