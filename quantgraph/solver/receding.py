"""The global stage (paper Alg. 1): a receding-horizon loop of GroverMin window searches.

For ``t = 0 … T − N_c``: every string's window cost at the current state
(exact QUBO for LTI + quadratic without a state box, rollouts otherwise: the
same numbers; the window predicts to ``T``, or to ``min(t + N_p, T)`` with a
prediction horizon, and charges ``φ`` at its end unless
``window_terminal=False``, the scripts' running-costs-only window), GroverMin
from a threshold set by the policy, apply the first input to the true
dynamics; the last window's whole plan is applied, so exactly ``T`` controls
result.  Threshold policies:

* ``"paper"``: Alg. 1 as written: ``τ`` starts at ``τ₀`` and is carried,
  ``τ ← min(τ, ℓ_min)``; a window where nothing beats ``τ`` keeps the best
  string it measured (recorded in ``Solution.fallback``).  Costs of different
  windows are compared, so ``τ`` can exclude a window's optimum.
* ``"shifted"`` (default): the previous plan shifted by one step, its last
  input held, is an incumbent string of the new window; its cost there is
  ``τ``, and if GroverMin finds nothing better the incumbent is kept.  At
  ``t = 0`` the incumbent is the local stage's first ``N_c`` inputs (if any).
* ``"cold"``: ``τ = +∞`` every window.

The loop over windows is one ``lax.scan`` per run of windows with equal bits.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from quantgraph._checks import check_key, memory_limit_bytes
from quantgraph.model.problem import TrajectoryProblem, trajectory_cost, trajectory_feasible
from quantgraph.model.systems import check_linear_loop, rollout
from quantgraph.search.engines.counting import CostTable
from quantgraph.search.engines.streaming import QuboStream
from quantgraph.search.gas import grover_min_traced, stream_search, streaming_config
from quantgraph.search.results import RESULTS
from quantgraph.search import budgets
from quantgraph.solver.config import (CLASSICAL_SEARCHES, ROLLOUT_BATCH, QuantGraphConfig, check_config, check_loop_time, check_search,
                                      qubo_windows, streams_window, watched)
from quantgraph.solver.local import local_stage_traced
from quantgraph.solver.soft import SOFT_SEARCHES, check_temperature, soft_decision
from quantgraph.solver.results import Solution, raise_on_failure
from quantgraph.window.qubo import all_costs_traced, window_qubo_traced
from quantgraph.window.rollout import window_costs_traced
from quantgraph.window.spec import Window


def global_window_costs(problem: TrajectoryProblem, x, t, window: Window, steps: int | None = None,
                        differentiable: bool = False) -> jax.Array:
    """Window costs by the exact QUBO where one exists, by rollouts otherwise
    (``steps``: the static rollout length, at least the steps predicted).
    ``differentiable``: rollouts by the masked scan, each string rematerialised in the
    backward pass (memory ``O(2^n)``, not ``O(steps·2^n)``), instead of the exact-length loop."""
    if problem.is_lti_quadratic and problem.state_bounds is None:
        return all_costs_traced(window_qubo_traced(problem, x, t, window))
    return window_costs_traced(problem, x, t, window, ROLLOUT_BATCH, steps, forward_only=not differentiable,
                               remat=differentiable)


def solve(problem: TrajectoryProblem, key, config: QuantGraphConfig = QuantGraphConfig(),
          search: str = "gas", check: bool = True, throw: bool = False, temperature=None) -> Solution:
    """QuantGraph on ``problem``: optional local stage, then the receding-horizon global stage.

    Args:
      problem: a ``TrajectoryProblem`` (its grid's bounds are used; bits come from ``config``).
      key: a JAX PRNG key.
      config: ``QuantGraphConfig``.
      search: ``"gas"`` (GroverMin), ``"exhaustive"`` (the exact optimum of every
        window: the classical receding-horizon baseline, ``2**n`` evaluations each),
        ``"soft"`` (every window's decision the softmin expectation at ``temperature``:
        ``xs``, ``us`` and ``cost`` are differentiable, see ``solver.soft``) or
        ``"straight-through"`` (the exhaustive choice, with the soft derivative).
        The soft searches take no local stage, policy or ``GasConfig`` (they replace
        GroverMin); ``key`` is then unused.  ``"anneal"`` (simulated annealing, ``config.anneal``)
        and ``"miqp"`` (SCIP's exact MIQP, ``config.miqp``; LTI windows with quadratic costs)
        are host calls, window by window, that cannot be ``jit``-ted or differentiated
        (``solver.host``; the ``classical`` extra).
      check: compare every window's choice with that window's exhaustive optimum
        (``window_min``, ``window_optimal``: the chosen cost equals it exactly, both from the
        window's one cost kernel, the table in memory or the stream); ``False`` skips it
        (``window_min`` NaN, ``window_optimal`` False: unchecked).
      throw: raise ``SolveError`` if a window's search did not succeed
        (``Solution.status``; a spent budget counts only without ``stop="budget"``).
        ``False`` (default) returns the solution with its codes.
      temperature: ``T > 0`` of the soft searches, in cost units (strings within
        about ``T`` of a window's optimum share its decision); ``None`` otherwise.

    Each window's search is refused before any work if it is expected to take more than its
    engine's ``time_budget``, and stopped (``search.results.TimeBudgetExceeded``) if it runs past
    it (``search.budgets``); the whole closed loop is refused before any work if it is expected to
    take more than ``config.time_budget`` (``config.check_loop_time``).  A system of one's own with
    ``is_linear`` (its windows the QUBO of ``A``, ``B``) is checked after the loop: ``step`` must be
    ``A x + B u`` at every applied transition and along every window's chosen plan
    (``systems.check_linear_loop``), or the solve is refused.
    """
    check_config(problem, config, search, check)
    check_search(search, check, throw, config, problem)
    check_loop_time(problem, config, search, check)
    temperature = check_temperature(search, temperature)
    key, limit = check_key(key), memory_limit_bytes()
    if search in CLASSICAL_SEARCHES:
        from quantgraph.solver.host import solve_host   # host imports this module
        solution = solve_host(problem, key, config, search, check, limit)
    else:
        solution = budgets.run(lambda: _solve(problem, key, config, search, check, temperature, limit),
                               watched(problem, config, search, limit))
    if qubo_windows(problem):  # solved through A and B: step must have been A x + B u where the loop went
        check_linear_loop(problem.system, solution.xs, solution.us, solution.plans)
    if throw:
        raise_on_failure(solution, config.gas.stop)
    return solution


@partial(jax.jit, static_argnums=(2, 3, 4, 6))
def _solve(problem, key, config, search, check, temperature, memory_limit):
    return solve_traced(problem, key, config, search, check, temperature, memory_limit)


def solve_traced(problem, key, config: QuantGraphConfig, search: str = "gas",
                 check: bool = True, temperature=None, memory_limit: int | None = None) -> Solution:
    """``solve`` without checks, for ``jit``/``vmap``/``grad`` (a soft search's windows are
    rematerialised in the backward pass: memory grows with the windows' states, not ``W·2^n``).
    ``memory_limit``: the bytes above which a window streams (``search.gas.streams``); ``None``
    reads ``_checks.memory_limit_bytes()`` when traced, so a caller under ``jit`` whose limit
    may change should pass it as a static argument."""
    window = config.window
    n_c = window.control_horizon
    horizon = problem.horizon
    n_windows = len(window.starts(horizon))
    key_local, key_global = jax.random.split(key)
    local = local_stage_traced(problem, key_local, config) if config.local_bits is not None else None

    n_u = problem.n_inputs
    if local is not None:
        incumbent = local.us[:n_c]
        has_incumbent = jnp.bool_(True)
        tau = local.cost
    else:
        incumbent = jnp.zeros((n_c, n_u))
        has_incumbent = jnp.bool_(False)
        tau = jnp.float64(jnp.inf)

    carry = (problem.x0, tau, incumbent, has_incumbent)  # incumbent: a plan for the next window
    keys = jax.random.split(key_global, n_windows)
    outputs = []
    for bits, start, stop in _segments(config.bits_per_window(n_windows)):
        segment = problem.with_bits(bits)
        body = partial(_window_step, segment, config, search, check, window.longest(horizon, start), temperature,
                       memory_limit)
        if search in SOFT_SEARCHES:
            body = jax.checkpoint(body)
        ts = jnp.arange(start, stop)
        carry, out = jax.lax.scan(body, carry, (ts, keys[start:stop]))
        outputs.append(out)
    out = jax.tree.map(lambda *parts: jnp.concatenate(parts), *outputs)
    plans = out["plan"]
    us = jnp.concatenate([plans[:-1, 0], plans[-1]])
    xs = rollout(problem.system, problem.x0, us)
    cost = trajectory_cost(problem, xs, us)
    return Solution(
        xs=xs, us=us, cost=cost,
        feasible=closed_loop_feasible(problem, xs, cost),
        queries=out["queries"], rounds=out["rounds"], thresholds=out["threshold"],
        window_cost=out["cost"], window_min=out["min"],
        window_optimal=jnp.isfinite(out["cost"]) & (out["cost"] == out["min"]),  # one kernel: exact
        improved=out["improved"], fallback=out["fallback"], plans=plans, local=local, status=out["status"],
        streamed=out["streamed"])


def closed_loop_feasible(problem, xs: jax.Array, cost: jax.Array) -> jax.Array:
    """Whether the closed loop is usable: every state finite and in the state box, and its cost finite
    (a NaN or overflowing trajectory is never feasible, box or not)."""
    return trajectory_feasible(problem, xs) & jnp.all(jnp.isfinite(xs)) & jnp.isfinite(cost)


def _segments(bits: tuple[int, ...]):
    """Runs of equal bits: ``(bits, start, stop)``."""
    start = 0
    for i in range(1, len(bits) + 1):
        if i == len(bits) or bits[i] != bits[start]:
            yield bits[start], start, i
            start = i


def window_source(problem, config: QuantGraphConfig, x, t, steps: int, memory_limit: int | None, search: str):
    """The window's costs at ``(x, t)`` as a search source: ``(source, costs, streamed)``, a
    ``CostTable`` of every string (``costs``), or, for a QUBO window that streams
    (``streams_window``), a ``QuboStream`` recomputing them pass by pass (``costs`` ``None``)."""
    n_bits = config.window.bits(problem.grid)
    streamed = streams_window(problem, config, n_bits, memory_limit)
    if streamed and search in SOFT_SEARCHES:
        raise ValueError(f"search={search!r} weighs every string of a window at once, and a window of "
                         f"{n_bits} bits is streamed (it does not fit, or engine='streaming'): "
                         "use fewer bits or search='gas'")
    if streamed:  # the window's costs recomputed from its QUBO pass by pass (engines.streaming)
        return QuboStream.of(window_qubo_traced(problem, x, t, config.window)), None, True
    costs = global_window_costs(problem, x, t, config.window, steps, differentiable=search in SOFT_SEARCHES)
    return CostTable(costs), costs, False


def _window_step(problem, config, search, check, steps, temperature, memory_limit, carry, inputs):
    x, tau, incumbent, has_incumbent = carry
    t, key = inputs
    n_c = config.control_horizon
    soft = search in SOFT_SEARCHES
    source, costs, streamed = window_source(problem, config, x, t, steps, memory_limit, search)
    if check or search == "exhaustive":
        best, least = source.argmin()
    window_min = least if check else jnp.float64(jnp.nan)
    if soft:
        return _soft_window_step(problem, n_c, search, temperature, costs, window_min, carry)

    incumbent_index, start = window_opening(problem, config, source, tau, incumbent, has_incumbent)

    if search == "exhaustive":
        index, improved = best, least < start
        queries = rounds = jnp.int64(0)
        status = jnp.int32(int(RESULTS.successful))
    elif streamed:
        res = stream_search(source, key, start, streaming_config(config.gas))
        index, improved, queries, rounds, status = res.index, res.improved, res.queries, res.rounds, res.status
    else:
        res = grover_min_traced(costs, key, start, config.gas)
        index, improved, queries, rounds, status = res.index, res.improved, res.queries, res.rounds, res.status
    carry, out = window_decision(problem, config, source, x, tau, index, improved, status, incumbent_index,
                                 has_incumbent)
    out.update(min=window_min, queries=queries, rounds=rounds, threshold=start, streamed=jnp.bool_(streamed))
    return carry, out


def window_opening(problem, config: QuantGraphConfig, source, tau, incumbent, has_incumbent):
    """The incumbent's index and cost in this window, and the search's start threshold (the policy's)."""
    grid = problem.grid
    incumbent_index = grid.index_from_levels(grid.nearest_levels(incumbent))
    incumbent_cost = jnp.where(has_incumbent, source.costs_at(incumbent_index), jnp.inf)
    return incumbent_index, config.threshold_policy.start(tau, incumbent_cost)


def window_decision(problem, config: QuantGraphConfig, source, x, tau, index, improved, status, incumbent_index,
                    has_incumbent):
    """The window's choice after its search found ``index`` (``improved``: it beat the start
    threshold): the policy keeps the incumbent where nothing beat it; the plan's first input
    drives the dynamics.  Returns the next carry and the window's record."""
    fallback = ~improved
    if config.threshold_policy.keeps_incumbent:
        index = jnp.where(improved | ~has_incumbent, index, incumbent_index)
        fallback = fallback & has_incumbent
    chosen_cost = source.costs_at(index)
    plan = problem.grid.controls_from_index(index, config.control_horizon)
    x_next = problem.system.step(x, plan[0])
    next_incumbent = jnp.concatenate([plan[1:], plan[-1:]])  # shift one step, hold the last
    status = jnp.where(jnp.isfinite(chosen_cost), status, int(RESULTS.infeasible)).astype(jnp.int32)
    out = dict(plan=plan, cost=chosen_cost, improved=improved, fallback=fallback, status=status)
    return (x_next, jnp.minimum(tau, chosen_cost), next_incumbent, jnp.bool_(True)), out



def _soft_window_step(problem, n_c, search, temperature, costs, window_min, carry):
    """One window of a soft search (``solver.soft``): the tempered plan's first input drives the
    true dynamics; no queries, no threshold, never ``improved``."""
    x, tau, incumbent, has_incumbent = carry
    plans = problem.grid.controls_from_index(jnp.arange(costs.shape[0], dtype=jnp.int64), n_c)
    plan, cost = soft_decision(costs, plans, temperature, search == "straight-through")
    # no feasible string: keep the incumbent (string 0 at the start), as the exhaustive search does
    plan = jnp.where(jnp.isfinite(cost), plan, jnp.where(has_incumbent, incumbent, plans[0]))
    status = jnp.where(jnp.isfinite(cost), int(RESULTS.successful), int(RESULTS.infeasible)).astype(jnp.int32)
    zero = jnp.int64(0)
    out = dict(plan=plan, cost=cost, min=window_min, queries=zero, rounds=zero, threshold=jnp.float64(jnp.nan),
               improved=jnp.bool_(False), fallback=jnp.bool_(False), status=status, streamed=jnp.bool_(False))
    next_incumbent = jnp.concatenate([plan[1:], plan[-1:]])  # shift one step, hold the last
    return (problem.system.step(x, plan[0]), tau, next_incumbent, jnp.bool_(True)), out
