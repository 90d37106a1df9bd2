"""Receding-horizon window costs by rollout (any system, any cost).

The window rules (held tail, end ``min(t + N_p, T)``, optional ``φ``, box and
NaN masking) are ``window.spec.Window``'s; here they are rolled out::

    J_t(u) = Σ_{k=t}^{e_t−1} ℓ_k(x_k, u_{t+min(k−t, N_c−1)}) + [terminal] φ(x_{e_t}),   x_t = x.

The rollout is a fixed-length ``lax.scan`` over ``steps`` (default ``T``),
masked for ``k ≥ e_t``, so the window start ``t`` may be traced (no
recompilation per window); the solver's ``forward_only`` loop runs just the
predicted steps instead (same numbers, no reverse mode).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import (MEMORY_VARIABLE, as_float_array, check_int, check_window_size, format_bytes,
                                is_concrete, memory_limit_bytes)
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.window.spec import Window, as_window, check_state, masked

ROLLOUT_BYTES = 16   # bytes per string and per state, input or cost entry of a batch of rollouts


def plan_cost(problem: TrajectoryProblem, x: jax.Array, t, plan: jax.Array,
              steps: int | None = None, prediction_horizon: int | None = None,
              terminal: bool = True, forward_only: bool = False) -> jax.Array:
    """Window cost ``J_t`` of one plan ``(N_c, n_u)`` from state ``x`` (``+inf`` if infeasible).

    ``steps``: static length of the masked rollout, at least the steps the
    window predicts (default ``T``); a caller that knows ``t ≥ t₀`` passes
    ``T − t₀``.  ``prediction_horizon`` (``N_p``) and ``terminal``: the window's
    (``window.spec.Window``; default: to ``T``, ``φ`` charged).
    Pure and differentiable in the problem's arrays, ``x`` and ``plan``.
    ``forward_only=True`` runs exactly the ``e_t − t`` steps the window predicts
    (a ``while_loop``; the same numbers, no reverse-mode derivative), where the
    masked scan over ``steps`` would pay for all of them.

    Examples:
        A plan that drives the velocity out of the state box ``|v| ≤ 0.1`` costs ``+inf``:

        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> problem = qg.TrajectoryProblem(
        ...     qg.double_integrator(0.1), qg.QuadraticCost(Q=jnp.eye(2), R=0.1, x_ref=[1.0, 0.0]),
        ...     qg.ControlGrid(-1.0, 1.0, bits=2), horizon=2, x0=[0.0, 0.0],
        ...     state_bounds=([-jnp.inf, -0.1], [jnp.inf, 0.1]))
        >>> print(f"{float(qg.plan_cost(problem, problem.x0, 0, jnp.array([[1 / 3]]))):.6f}")   # u = 1/3, held
        2.020003
        >>> float(qg.plan_cost(problem, problem.x0, 0, jnp.array([[1.0]])))   # v reaches 0.2
        inf
    """
    if not isinstance(forward_only, (bool, np.bool_)):
        raise TypeError(f"forward_only must be True or False, got {forward_only!r}")
    if is_concrete(plan) or is_concrete(x):
        plan, x = _check_plan(problem, x, t, plan)
    window = Window(jnp.shape(plan)[0], prediction_horizon, terminal)
    if steps is not None:
        steps = check_int("steps", steps, 1)
        if is_concrete(t) and steps < window.end(int(t), problem.horizon) - int(t):
            raise ValueError(f"steps={steps} is shorter than the {window.end(int(t), problem.horizon) - int(t)} "
                             f"steps the window at t={int(t)} predicts (leave steps at None for T)")
    return _plan_cost(problem, x, jnp.asarray(t), plan, window, steps, bool(forward_only))


@partial(jax.jit, static_argnums=(4, 5, 6))
def _plan_cost(problem, x, t, plan, window, steps, forward_only):
    return plan_cost_traced(problem, x, t, plan, window, steps, forward_only)


def plan_cost_traced(problem, x, t, plan, window: Window | int | None = None, steps: int | None = None,
                     forward_only: bool = False) -> jax.Array:
    """``plan_cost`` without value checks, for use inside ``jit``/``vmap`` (``window`` a
    ``Window`` or ``N_c``, default ``N_c`` = the plan's rows); a traced ``t`` that starts no
    window costs ``+inf``."""
    n_c = plan.shape[0]
    window = as_window(n_c if window is None else window)
    if window.control_horizon != n_c:
        raise ValueError(f"the plan has {n_c} rows but the window's control_horizon is {window.control_horizon}")
    if not isinstance(forward_only, (bool, np.bool_)):
        raise TypeError(f"forward_only must be True or False, got {forward_only!r}")
    horizon = problem.horizon
    steps = horizon if steps is None else steps
    end = window.end(t, horizon)
    system, cost = problem.system, problem.cost

    def advance(carry, j):
        state, total, feasible = carry
        k = t + j
        active = k < end
        u = plan[window.plan_row(j)]
        stage = cost.stage(state, u, jnp.minimum(k, horizon - 1))
        nxt = system.step(state, u)
        total = total + jnp.where(active, stage, 0.0)
        feasible = feasible & jnp.where(active, problem.inside(nxt), True)
        state = jnp.where(active, nxt, state)
        return (state, total, feasible), None

    init = (x, jnp.zeros((), dtype=x.dtype), jnp.bool_(True))
    if forward_only:
        n_steps = jnp.minimum(end - t, steps)
        x_final, total, feasible = jax.lax.fori_loop(0, n_steps, lambda j, c: advance(c, j)[0], init)
    else:
        (x_final, total, feasible), _ = jax.lax.scan(advance, init, jnp.arange(steps))
    if window.terminal:
        total = total + cost.terminal(x_final)
    return masked(total, feasible & window.valid_start(t, horizon))


def _check_plan(problem, x, t, plan):
    """``(plan, x)`` of a direct ``plan_cost`` call, checked against the problem."""
    if not isinstance(problem, TrajectoryProblem):
        raise TypeError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    plan = as_float_array("plan", plan, ndim=2)
    if plan.shape[0] < 1 or plan.shape[1] != problem.n_inputs:
        raise ValueError(f"plan must have shape (N_c, {problem.n_inputs}) with N_c >= 1 (one row per window "
                         f"step, one column per input), got {tuple(plan.shape)}")
    Window(plan.shape[0]).check(problem, t)
    return plan, check_state(problem, x)


def window_costs(problem: TrajectoryProblem, x, t, control_horizon: int | Window,
                 batch_size: int = 4096, prediction_horizon: int | None = None,
                 terminal: bool = True) -> jax.Array:
    """Every string's window cost by vmapped rollouts; shape ``(2**n,)``, ``n = M·n_u·N_c``.

    Args:
      problem: any ``TrajectoryProblem`` (nonlinear systems and costs allowed).
      x: ``(n_x,)`` the state at time ``t``.
      t: window start, ``0 ≤ t ≤ T − N_c``.
      control_horizon: ``N_c``, or a ``Window`` (then no ``prediction_horizon``/``terminal``).
      batch_size: strings rolled out at once (bounds the working memory: ``ROLLOUT_BYTES·(n_x + n_u + 2)``
        bytes each, checked against the memory limit).
      prediction_horizon: as in ``plan_cost``.
      terminal: as in ``plan_cost``.
    Returns:
      float64 costs indexed by string index; ``+inf`` where infeasible.

    Examples:
        A state box (which no QUBO holds) on the double integrator: one-step windows of 2 bits,
        ``u ∈ {−1, −1/3, 1/3, 1}``, and the strings that leave ``|v| ≤ 0.1`` cost ``+inf``:

        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> problem = qg.TrajectoryProblem(
        ...     qg.double_integrator(0.1), qg.QuadraticCost(Q=jnp.eye(2), R=0.1, x_ref=[1.0, 0.0]),
        ...     qg.ControlGrid(-1.0, 1.0, bits=2), horizon=2, x0=[0.0, 0.0],
        ...     state_bounds=([-jnp.inf, -0.1], [jnp.inf, 0.1]))
        >>> costs = qg.window_costs(problem, problem.x0, t=0, control_horizon=1)
        >>> [round(float(c), 6) for c in costs]
        [inf, 2.026669, 2.020003, inf]
    """
    window = as_window(control_horizon, prediction_horizon, terminal)
    window.check(problem, t)
    x = check_state(problem, x)
    n_bits = window.bits(problem.grid)
    check_window_size(n_bits, 8, "window_costs")
    batch_size = check_int("batch_size", batch_size, 1)
    per_string = ROLLOUT_BYTES * (problem.n_states + problem.n_inputs + 2)
    need, limit = 8 * 2**n_bits + min(batch_size, 2**n_bits) * per_string, memory_limit_bytes()
    if need > limit:
        fit = max((limit - 8 * 2**n_bits) // per_string, 0)
        raise ValueError(f"window_costs: batch_size={batch_size} rolls out {min(batch_size, 2**n_bits)} strings at once "
                         f"({per_string} bytes each) beside the {format_bytes(8 * 2**n_bits)} of costs: "
                         f"{format_bytes(need)}, more than the memory limit of {format_bytes(limit)} (half the RAM, "
                         f"or {MEMORY_VARIABLE}); use batch_size <= {fit}")
    return _window_costs(problem, x, jnp.asarray(t), window, batch_size)


@partial(jax.jit, static_argnums=(3, 4))
def _window_costs(problem, x, t, window, batch_size):
    return window_costs_traced(problem, x, t, window, batch_size)


def window_costs_traced(problem, x, t, window: Window | int, batch_size: int = 4096,
                        steps: int | None = None, forward_only: bool = False, remat: bool = False) -> jax.Array:
    """``window_costs`` without checks, for use inside ``jit``/``scan`` (``t`` may be traced;
    ``window`` a ``Window`` or ``N_c``; ``steps`` and ``forward_only`` as in ``plan_cost``;
    the solver passes ``forward_only=True``, which cannot be reverse-differentiated).
    ``remat``: recompute each string's rollout in the backward pass (``jax.checkpoint``),
    so reverse mode holds ``O(2^n)`` residuals, not ``O(steps·2^n)``."""
    window = as_window(window)
    n_c = window.control_horizon
    grid = problem.grid

    def one(index):
        return plan_cost_traced(problem, x, t, grid.controls_from_index(index, n_c), window, steps, forward_only)

    if remat:
        one = jax.checkpoint(one)

    n_strings = 2 ** window.bits(grid)
    indices = jnp.arange(n_strings, dtype=jnp.int64)
    return jax.lax.map(one, indices, batch_size=min(batch_size, n_strings))
