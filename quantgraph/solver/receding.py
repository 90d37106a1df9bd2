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

Feedback under imperfection (``solver.feedback``): with a ``plant`` or a process or measurement
noise, every window plans on ``problem.system`` from its measured state ``y_t = x_t + v_t``
(``Solution.window_states``) and its first input drives the plant, ``x_{t+1} =
plant.step(x_t, u_t) + w_t``; ``xs`` are then the loop's true states and ``cost`` their cost.
Without any of the three the loop is bit for bit what it was (``xs`` the rollout of ``us`` on
the model), and the noise never draws from the searches' keys.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from quantgraph._checks import check_key, is_concrete, memory_limit_bytes
from quantgraph.model.problem import TrajectoryProblem, trajectory_cost, trajectory_feasible
from quantgraph.model.systems import check_linear_loop, rollout
from quantgraph.search.engines.counting import CostTable
from quantgraph.search.engines.streaming import QuboStream
from quantgraph.search.gas import grover_min_traced, stream_search, streaming_config
from quantgraph.search.results import RESULTS
from quantgraph.search import budgets
from quantgraph.solver.config import (CLASSICAL_SEARCHES, ROLLOUT_BATCH, QuantGraphConfig, check_config, check_loop_time, check_search,
                                      qubo_windows, streams_window, watched)
from quantgraph.solver.feedback import (advance, applies_feedback, as_noise, check_noise, check_plant,
                                        noise_streams)
from quantgraph.solver.local import local_stage_traced
from quantgraph.solver.soft import SOFT_SEARCHES, check_temperature, soft_decision
from quantgraph.solver.results import Solution, excess_costs, raise_on_failure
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
          search: str = "gas", check: bool = True, throw: bool = False, temperature=None, plant=None,
          process_noise=None, measurement_noise=None) -> Solution:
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
      plant: the system the inputs drive (``None``: ``problem.system``, the model every window
        plans on); the model's ``n_states`` and ``n_inputs``; stepped by its ``step`` even when
        ``is_linear``.
      process_noise: ``None``, a covariance ``(n_x, n_x)`` (symmetric positive semidefinite) or a
        function ``(key, t) -> (n_x,)``: ``w_k`` added to the plant's state after step ``k < T``;
        drawn from ``key``'s noise streams (``solver.feedback``), apart from the searches' keys.
      measurement_noise: as ``process_noise``: ``v_t`` added to the state window ``t`` plans from
        (the true state stays unmeasured).  With a plant or a noise, ``xs`` and ``cost`` are the
        true closed loop and each window's prediction is the model's rollout of its plan from
        ``window_states``.

    Each window's search is refused before any work if it is expected to take more than its
    engine's ``time_budget``, and stopped (``search.results.TimeBudgetExceeded``) if it runs past
    it (``search.budgets``); the whole closed loop is refused before any work if it is expected to
    take more than ``config.time_budget`` (``config.check_loop_time``).  A system of one's own with
    ``is_linear`` (its windows the QUBO of ``A``, ``B``) is checked after the loop: ``step`` must be
    ``A x + B u`` at every applied transition and along every window's chosen plan
    (``systems.check_linear_loop``), or the solve is refused; with a plant or a noise the model's
    ``step`` is checked along the windows' predictions from their measured states instead
    (``check_model_loop``; the plant is never solved through ``A`` and ``B``, so it is not).

    Examples:
        Four steps of the double integrator towards ``x = (1, 0)``: ``W = T − N_c + 1 = 3``
        windows of 4 bits, each searched by GroverMin and checked against its exhaustive optimum:

        >>> import jax
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> problem = qg.TrajectoryProblem(
        ...     qg.double_integrator(0.1), qg.QuadraticCost(Q=jnp.eye(2), R=0.1, P=10 * jnp.eye(2), x_ref=[1.0, 0.0]),
        ...     qg.ControlGrid(-1.0, 1.0, bits=2), horizon=4, x0=[0.0, 0.0])
        >>> solution = qg.solve(problem, jax.random.key(0), qg.QuantGraphConfig(control_horizon=2))
        >>> [round(float(u), 4) for u in solution.us[:, 0]]   # T = 4 controls
        [1.0, 1.0, 0.3333, -1.0]
        >>> print(f"{float(solution.cost):.4f}")   # the closed loop's true cost
        13.2982
        >>> solution.window_optimal.tolist(), bool(solution.feasible)
        ([True, True, True], True)
    """
    plant = check_plant(plant, problem.system, problem.x0, problem.grid.u_min)
    process_noise = check_noise("process_noise", process_noise, problem.n_states)
    measurement_noise = check_noise("measurement_noise", measurement_noise, problem.n_states)
    feedback = (plant, process_noise, measurement_noise)
    check_config(problem, config, search, check)
    config = config.for_problem(problem)   # global_bits=None: the grid's bits
    check_search(search, check, throw, config, problem)
    check_loop_time(problem, config, search, check)
    temperature = check_temperature(search, temperature)
    key, limit = check_key(key), memory_limit_bytes()
    if search in CLASSICAL_SEARCHES:
        if not all(is_concrete(leaf) for leaf in jax.tree.leaves((problem, key))):
            raise TypeError(f"search={search!r} calls its solver on the host window by window, so solve cannot be "
                            "jit-ted, vmap-ped or differentiated with it: call solve outside the transformation")
        from quantgraph.solver.host import solve_host   # host imports this module
        solution = solve_host(problem, key, config, search, check, limit, *feedback)
    else:
        solution = budgets.run(lambda: _solve(problem, key, config, search, check, temperature, limit, *feedback),
                               watched(problem, config, search, limit))
    if qubo_windows(problem):  # solved through A and B: step must have been A x + B u where the loop went
        check_model_loop(problem.system, solution, applies_feedback(*feedback))
    if throw:
        raise_on_failure(solution, config.gas.stop)
    return solution


def check_model_loop(system, solution: Solution, feedback: bool, batched: bool = False) -> None:
    """``systems.check_linear_loop`` on the model of a loop solved through its ``A`` and ``B``:
    without feedback at the applied transitions and along each window's plan from ``xs``, as
    always; with a plant or a noise (``feedback``) the windows predicted from their measured
    states, so those start the predictions (``window_states`` for ``xs[:W]``; the transitions
    checked are then each window's first predicted step, and the last window's inputs at the
    true states it met, where the model's ``A x + B u`` claim holds as anywhere)."""
    xs = solution.xs
    if feedback:
        n_windows = solution.plans.shape[-3]
        xs = jnp.concatenate([solution.window_states, xs[..., n_windows:, :]], axis=-2)
    check_linear_loop(system, xs, solution.us, solution.plans, batched=batched)


@partial(jax.jit, static_argnums=(2, 3, 4, 6))
def _solve(problem, key, config, search, check, temperature, memory_limit, plant, process_noise, measurement_noise):
    return solve_traced(problem, key, config, search, check, temperature, memory_limit, plant, process_noise,
                        measurement_noise)


def solve_traced(problem, key, config: QuantGraphConfig, search: str = "gas",
                 check: bool = True, temperature=None, memory_limit: int | None = None, plant=None,
                 process_noise=None, measurement_noise=None) -> Solution:
    """``solve`` without checks, for ``jit``/``vmap``/``grad`` (a soft search's windows are
    rematerialised in the backward pass: memory grows with the windows' states, not ``W·2^n``).
    ``memory_limit``: the bytes above which a window streams (``search.gas.streams``); ``None``
    reads ``_checks.memory_limit_bytes()`` when traced, so a caller under ``jit`` whose limit
    may change should pass it as a static argument.  ``plant`` and the noises as in ``solve``
    (a noise given as an array is factored here, unchecked; ``feedback.check_noise`` checks it)."""
    if search in CLASSICAL_SEARCHES:
        raise ValueError(f"search={search!r} is a host call window by window (solver.host) and cannot run traced: "
                         "use solve, outside jit/vmap/grad")
    config = config.for_problem(problem)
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
    true_plant, process, measured = loop_noise(problem, key, n_windows, plant, process_noise, measurement_noise)
    outputs = []
    for bits, start, stop in _segments(config.bits_per_window(n_windows)):
        segment = problem.with_bits(bits)
        body = partial(_window_step, segment, config, search, check, window.longest(horizon, start), temperature,
                       memory_limit, true_plant)
        if search in SOFT_SEARCHES:
            body = jax.checkpoint(body)
        ts = jnp.arange(start, stop)
        noise = tuple(None if a is None else a[start:stop] for a in (measured, process))
        carry, out = jax.lax.scan(body, carry, (ts, keys[start:stop], *noise))
        outputs.append(out)
    out = jax.tree.map(lambda *parts: jnp.concatenate(parts), *outputs)
    plans = out["plan"]
    us = jnp.concatenate([plans[:-1, 0], plans[-1]])
    xs = closed_loop_states(problem, true_plant, out, carry[0], process)
    cost = trajectory_cost(problem, xs, us)
    return Solution(
        xs=xs, us=us, cost=cost,
        feasible=closed_loop_feasible(problem, xs, cost),
        queries=out["queries"], rounds=out["rounds"], thresholds=out["threshold"],
        window_cost=out["cost"], window_min=out["min"],
        window_optimal=jnp.isfinite(out["cost"]) & (out["cost"] == out["min"]),  # one kernel: exact
        improved=out["improved"], fallback=out["fallback"], plans=plans, local=local, status=out["status"],
        streamed=out["streamed"], window_states=out["state"], window_excess=excess_costs(out["cost"], out["min"]))


def loop_noise(problem, key, n_windows: int, plant, process_noise, measurement_noise):
    """The loop's plant (``None`` when nothing departs from the model: the loop as it always was,
    else the plant or the model) and its draws: process ``(T, n_x)`` and measurement ``(W, n_x)``
    (``None`` where that noise is absent), from ``key``'s noise streams (``feedback.noise_streams``)."""
    if not applies_feedback(plant, process_noise, measurement_noise):
        return None, None, None
    process_noise, measurement_noise = as_noise(process_noise), as_noise(measurement_noise)
    process_stream, measurement_stream = noise_streams(key)
    process = None if process_noise is None else process_noise.draws(process_stream, problem.horizon)
    measured = None if measurement_noise is None else measurement_noise.draws(measurement_stream, n_windows)
    return problem.system if plant is None else plant, process, measured


def closed_loop_states(problem, plant, out, x_last, process) -> jax.Array:
    """``xs`` ``(T+1, n_x)``: without feedback (``plant`` ``None``) the rollout of the applied
    inputs on the model, as always; with it the true states the windows started from, the state
    after the last window's first input (``x_last``) and the rest of its plan applied to the plant,
    with process noise."""
    plans = out["plan"]
    if plant is None:
        return rollout(problem.system, problem.x0, jnp.concatenate([plans[:-1, 0], plans[-1]]))
    n_windows = plans.shape[0]
    tail = advance(plant, x_last, plans[-1, 1:], None if process is None else process[n_windows:])
    return jnp.concatenate([out["true"], x_last[None], tail])


def plant_step(plant, carry, x, plan, noise):
    """``carry`` with its state the plant's next true state ``plant.step(x, u₀) + w`` (``plant``
    ``None``: the carry as ``window_decision`` made it, the model's step)."""
    if plant is None:
        return carry
    x_next = plant.step(x, plan[0])
    return (x_next if noise is None else x_next + noise, *carry[1:])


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


def _window_step(problem, config, search, check, steps, temperature, memory_limit, plant, carry, inputs):
    """One window from the true state ``carry[0]``: planned from the measured state, its first input
    applied to the plant (``plant_step``)."""
    t, key, measurement, process = inputs
    truth = carry[0]
    x = truth if measurement is None else truth + measurement
    carry, out = window_choice(problem, config, search, check, steps, temperature, memory_limit,
                                (x, *carry[1:]), t, key)
    out.update(state=x, **({} if plant is None else {"true": truth}))
    return plant_step(plant, carry, truth, out["plan"], process), out


def window_choice(problem, config, search, check, steps, temperature, memory_limit, carry, t, key):
    """Window ``t``'s search and decision from the state ``carry[0]`` (whatever state the caller
    plans from: the measured one in the loop, a nominal one in an open-loop comparison): the
    next carry (its state the model's step) and the window's record."""
    x, tau, incumbent, has_incumbent = carry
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
