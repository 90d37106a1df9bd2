"""Receding-horizon window costs by rollout (any system, any cost).

The window at time ``t`` optimises ``u_t … u_{t+N_c−1}``; beyond it the tail
policy holds ``u_{t+N_c−1}`` until ``T``, and the cost runs over the whole
predictive horizon plus the terminal cost (paper eq. MPC_objective)::

    J_t(u) = Σ_{k=t}^{T−1} ℓ_k(x_k, u_{min(k, t+N_c−1)}) + φ(x_T),   x_t = x.

A prediction horizon ``N_p`` ends the window at ``min(t + N_p, T)`` instead;
``terminal=False`` drops ``φ`` (the authors' scripts charge running costs only).

A string whose predicted states ``x_{t+1} … x_T`` leave the state box, or
whose cost is not a number, costs ``+inf``: it is never marked.  The rollout
is a fixed-length ``lax.scan`` over ``T`` steps, masked for ``k ≥ T``, so the
window start ``t`` may be traced (no recompilation per window); the solver's
``forward_only`` loop runs just the predicted steps instead (same numbers, no
reverse mode).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import (as_float_array, check_int, check_shape, check_window_options, check_window_size,
                      is_concrete)
from quantgraph.model.problem import TrajectoryProblem


def plan_cost(problem: TrajectoryProblem, x: jax.Array, t, plan: jax.Array,
              steps: int | None = None, prediction_horizon: int | None = None,
              terminal: bool = True, forward_only: bool = False) -> jax.Array:
    """Window cost ``J_t`` of one plan ``(N_c, n_u)`` from state ``x`` (``+inf`` if infeasible).

    ``steps``: static length of the masked rollout, at least the steps the
    window predicts (default ``T``); a caller that knows ``t ≥ t₀`` passes
    ``T − t₀``.  ``prediction_horizon``: ``H``, or ``None`` for the paper's
    window to ``T``; with ``H`` the window ends at ``min(t + H, T)`` and ``φ``
    is charged there (the paper's ``N_p``).  ``terminal=False`` leaves ``φ`` out:
    the window charges its running costs only (the authors' scripts' reading).
    Pure and differentiable in the problem's arrays, ``x`` and ``plan``.
    ``forward_only=True`` runs exactly the ``end − t`` steps the window predicts
    (a ``while_loop``; the same numbers, no reverse-mode derivative), where the
    masked scan over ``steps`` would pay for all of them.
    """
    for name, flag in (("terminal", terminal), ("forward_only", forward_only)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {flag!r}")
    if is_concrete(plan) or is_concrete(x):
        plan, x = _check_plan(problem, x, t, plan)
    return _plan_cost(problem, x, jnp.asarray(t), plan, steps, prediction_horizon, bool(terminal), bool(forward_only))


@partial(jax.jit, static_argnums=(4, 5, 6, 7))
def _plan_cost(problem, x, t, plan, steps, prediction_horizon, terminal, forward_only):
    return plan_cost_traced(problem, x, t, plan, steps, prediction_horizon, terminal, forward_only)


def plan_cost_traced(problem, x, t, plan, steps=None, prediction_horizon=None, terminal=True,
                     forward_only=False) -> jax.Array:
    """``plan_cost`` without checks, for use inside ``jit``/``vmap``; a traced ``t`` outside
    ``[0, T − N_c]`` costs ``+inf`` (no window starts there)."""
    n_c = plan.shape[0]
    horizon = problem.horizon
    steps = horizon if steps is None else steps
    end = horizon if prediction_horizon is None else jnp.minimum(t + prediction_horizon, horizon)
    system, cost = problem.system, problem.cost

    def advance(carry, j):
        state, total, feasible = carry
        k = t + j
        active = k < end
        u = plan[jnp.minimum(j, n_c - 1)]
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
    if terminal:
        total = total + cost.terminal(x_final)
    in_range = (t >= 0) & (t <= horizon - n_c)
    return jnp.where(feasible & in_range & ~jnp.isnan(total), total, jnp.inf)


def _check_plan(problem, x, t, plan):
    """``(plan, x)`` of a direct ``plan_cost`` call, checked against the problem."""
    if not isinstance(problem, TrajectoryProblem):
        raise TypeError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    plan = as_float_array("plan", plan, ndim=2)
    if plan.shape[0] < 1 or plan.shape[1] != problem.n_inputs:
        raise ValueError(f"plan must have shape (N_c, {problem.n_inputs}) with N_c >= 1 (one row per window "
                         f"step, one column per input), got {tuple(plan.shape)}")
    problem.check_window(t, plan.shape[0])
    x = as_float_array("x", x, ndim=1)
    check_shape("x", x, ((problem.n_states,),))
    return plan, x


def window_costs(problem: TrajectoryProblem, x, t, control_horizon: int,
                 batch_size: int = 4096, prediction_horizon: int | None = None,
                 terminal: bool = True) -> jax.Array:
    """Every string's window cost by vmapped rollouts; shape ``(2**n,)``, ``n = M·n_u·N_c``.

    Args:
      problem: any ``TrajectoryProblem`` (nonlinear systems and costs allowed).
      x: ``(n_x,)`` the state at time ``t``.
      t: window start, ``0 ≤ t ≤ T − N_c``.
      control_horizon: ``N_c``.
      batch_size: strings rolled out at once (bounds the working memory).
      prediction_horizon, terminal: as in ``plan_cost``.
    Returns:
      float64 costs indexed by string index; ``+inf`` where infeasible.
    """
    n_c = problem.check_window(t, control_horizon)
    x = as_float_array("x", x, ndim=1)
    check_shape("x", x, ((problem.n_states,),))
    n = problem.window_bits(n_c)
    check_window_size(n, 8, "window_costs")
    prediction_horizon, terminal = check_window_options(prediction_horizon, terminal, n_c)
    batch_size = check_int("batch_size", batch_size, 1)
    return _window_costs(problem, x, jnp.asarray(t), n_c, batch_size, prediction_horizon, terminal)


@partial(jax.jit, static_argnums=(3, 4, 5, 6))
def _window_costs(problem, x, t, n_c, batch_size, prediction_horizon, terminal):
    return window_costs_traced(problem, x, t, n_c, batch_size, prediction_horizon=prediction_horizon,
                               terminal=terminal)


def window_costs_traced(problem, x, t, n_c: int, batch_size: int = 4096,
                        steps: int | None = None, prediction_horizon: int | None = None,
                        terminal: bool = True, forward_only: bool = False) -> jax.Array:
    """``window_costs`` without checks, for use inside ``jit``/``scan`` (``t`` may be traced;
    ``steps``, ``prediction_horizon``, ``terminal`` and ``forward_only`` as in ``plan_cost``;
    the solver passes ``forward_only=True``, which cannot be reverse-differentiated)."""
    n = problem.window_bits(n_c)
    grid = problem.grid

    def one(index):
        return plan_cost_traced(problem, x, t, grid.controls_from_index(index, n_c), steps, prediction_horizon,
                                terminal, forward_only)

    indices = jnp.arange(2**n, dtype=jnp.int64)
    return jax.lax.map(one, indices, batch_size=min(batch_size, 2**n))
