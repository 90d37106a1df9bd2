"""Classical window searches in the receding-horizon loop: host calls, window by window.

``search="anneal"`` and ``search="miqp"`` run the loop of ``solver.receding`` with each window's
search replaced by a classical solver (``search.classical``), called on the host: simulated
annealing (``dwave-samplers``) on the window's QUBO, or on its table of rolled-out costs where it
has none (``anneal_table``), or SCIP's exact MIQP on the QUBO, with the state box as linear
constraints on the bits (``window.box``).  So the loop is a Python loop over windows and cannot
be ``jit``-ted, ``vmap``-ped or differentiated; everything else is the compiled loop's own: the
windows' costs (``window_source``), the threshold policy and its incumbent (``window_opening``,
``window_decision``), so a window's record means what it means for GroverMin.  In particular a
string's window cost is read from the same table (or stream) as the window's minimum, so
``window_optimal`` is an exact comparison.  Per window the ``Solution`` records ``work``
(annealing: ``sweeps·n·reads`` spin updates or cost lookups; SCIP: its branch-and-bound nodes)
and ``seconds`` (the search's wall time); ``queries`` and ``rounds`` are 0.  A window whose MIQP
stopped at its time limit has status ``RESULTS.time_limit``.  The keys: the same split as
``solve`` (local stage, then one key per window); annealing's seed comes from the window's key,
so a key fixes the run, and SCIP is deterministic.  A plant and process or measurement noise work
as in the compiled loop (``solver.feedback``): the same draws, the same true states.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.model.problem import trajectory_cost
from quantgraph.search import classical
from quantgraph.search.engines.counting import CostTable
from quantgraph.search.engines.streaming import QuboStream
from quantgraph.search.results import RESULTS
from quantgraph.solver.config import QuantGraphConfig, qubo_windows
from quantgraph.solver.local import local_stage_traced
from quantgraph.solver.receding import (_segments, closed_loop_feasible, closed_loop_states, loop_noise, plant_step,
                                        window_decision, window_opening, window_source)
from quantgraph.solver.results import Solution, excess_costs
from quantgraph.window.box import box_constraints
from quantgraph.window.qubo import Qubo, window_qubo_traced

MIQP_STATUS = {"optimal": RESULTS.successful, "gap-limit": RESULTS.successful, "infeasible": RESULTS.infeasible,
               "rechecks-spent": RESULTS.search_failed}


def solve_host(problem, key, config: QuantGraphConfig, search: str, check: bool = True,
               memory_limit: int | None = None, plant=None, process_noise=None, measurement_noise=None) -> Solution:
    """The closed loop with ``search`` ``"anneal"`` or ``"miqp"`` (module docstring); ``problem``,
    ``key``, ``config``, ``plant`` and the noises already checked by ``solve``."""
    window = config.window
    horizon = problem.horizon
    n_windows = len(window.starts(horizon))
    key_local, key_global = jax.random.split(key)
    local = _local_stage(problem, key_local, config) if config.local_bits is not None else None
    n_c, n_u = config.control_horizon, problem.n_inputs
    if local is not None:
        carry = (problem.x0, local.cost, local.us[:n_c], jnp.bool_(True))
    else:
        carry = (problem.x0, jnp.float64(jnp.inf), jnp.zeros((n_c, n_u)), jnp.bool_(False))
    keys = jax.random.split(key_global, n_windows)
    true_plant, process, measured = _loop_noise(problem, key, n_windows, plant, process_noise, measurement_noise)
    records = []
    for bits, first, stop in _segments(config.bits_per_window(n_windows)):
        segment = problem.with_bits(bits)
        steps = window.longest(horizon, first)
        for t in range(first, stop):
            truth = carry[0]
            x = truth if measured is None else _add(truth, measured[t])
            carry, record = _window(segment, config, search, check, steps, memory_limit, (x, *carry[1:]), t, keys[t])
            record.update(state=x, **({} if true_plant is None else {"true": truth}))
            if true_plant is not None:
                carry = _plant_step(true_plant, carry, truth, record["plan"], None if process is None else process[t])
            records.append(record)
    out = {name: jnp.stack([r[name] for r in records]) for name in records[0]}
    plans = out["plan"]
    xs, us, cost, feasible = _closed_loop(problem, true_plant, out, carry[0], process)
    zeros = jnp.zeros(n_windows, jnp.int64)
    return Solution(
        xs=xs, us=us, cost=cost, feasible=feasible,
        queries=zeros, rounds=zeros, thresholds=out["threshold"], window_cost=out["cost"], window_min=out["min"],
        window_optimal=jnp.isfinite(out["cost"]) & (out["cost"] == out["min"]),
        improved=out["improved"], fallback=out["fallback"], plans=plans, local=local, status=out["status"],
        streamed=out["streamed"], window_states=out["state"], window_excess=excess_costs(out["cost"], out["min"]),
        work=out["work"], seconds=out["seconds"])


def _window(problem, config, search, check, steps, memory_limit, carry, t, key):
    """One window: its costs and opening (compiled), the classical search (host), the decision (compiled)."""
    x, tau, incumbent, has_incumbent = carry
    costs, qubo, window_min, incumbent_index, start = _open(problem, config, steps, memory_limit, check, x,
                                                            jnp.int64(t), tau, incumbent, has_incumbent)
    found = _search(problem, config, search, costs, qubo, x, t, key)
    status = jnp.int32(int(MIQP_STATUS.get(found.status, RESULTS.time_limit) if search == "miqp"
                           else RESULTS.successful))
    carry, out = _decide(problem, config, costs, qubo, x, tau, jnp.int64(found.index), start, status,
                         incumbent_index, has_incumbent)
    if check and not np.isfinite(float(out["cost"])) and np.isfinite(float(window_min)):
        out["status"] = jnp.int32(int(RESULTS.search_failed))   # not "infeasible": the window has a string
    out.update(min=window_min, threshold=start, streamed=jnp.bool_(costs is None),
               work=jnp.float64(found.work), seconds=jnp.float64(found.seconds))
    return carry, out


def _search(problem, config, search, costs, qubo, x, t, key) -> classical.ClassicalResult:
    if search == "miqp":
        constraints, accept = None, None
        if problem.state_bounds is not None:   # the box as rows; the window's table has the last word
            constraints = box_constraints(problem, x, t, config.window)
            table = None if costs is None else np.asarray(costs)
            accept = None if table is None else (lambda bits: bool(np.isfinite(table[classical.index_of(bits)])))
        return classical.miqp(qubo, config.miqp.time_limit, config.miqp.gap, constraints, accept)
    settings = config.anneal
    if qubo_windows(problem):
        return classical.anneal(qubo, key, settings.reads, settings.sweeps, settings.beta_range,
                                settings.beta_schedule, settings.time_budget)
    return classical.anneal_table(costs, key, settings.reads, settings.sweeps, settings.beta_range,
                                  settings.beta_schedule, settings.time_budget)


@partial(jax.jit, static_argnums=(1, 2, 3, 4))
def _open(problem, config, steps, memory_limit, check, x, t, tau, incumbent, has_incumbent):
    """The window's cost table (``None`` when it streams), its QUBO (``None`` without one),
    its minimum (NaN unless ``check``), the incumbent's index and the start threshold."""
    source, costs, _ = window_source(problem, config, x, t, steps, memory_limit, "gas")
    qubo = window_qubo_traced(problem, x, t, config.window) if problem.is_lti_quadratic else None
    window_min = source.argmin()[1] if check else jnp.float64(jnp.nan)
    incumbent_index, start = window_opening(problem, config, source, tau, incumbent, has_incumbent)
    return costs, qubo, window_min, incumbent_index, start


@partial(jax.jit, static_argnums=(1,))
def _decide(problem, config, costs, qubo: Qubo | None, x, tau, index, start, status, incumbent_index,
            has_incumbent):
    """``window_decision`` for the string the classical search found; whether it beat the start
    threshold is judged on the window's own cost of it (the table or stream every other record reads),
    not on the solver's recomputed cost, which may round differently."""
    source = QuboStream.of(qubo) if costs is None else CostTable(costs)
    improved = source.costs_at(index) < start
    return window_decision(problem, config, source, x, tau, index, improved, status, incumbent_index,
                           has_incumbent)


@jax.jit
def _closed_loop(problem, plant, out, x_last, process):
    """Every window's first input, the last window's whole plan: the trajectory (``closed_loop_states``:
    the model's rollout, or the plant's true states), its cost, feasibility."""
    plans = out["plan"]
    us = jnp.concatenate([plans[:-1, 0], plans[-1]])
    xs = closed_loop_states(problem, plant, {"plan": plans, "true": out.get("true")}, x_last, process)
    cost = trajectory_cost(problem, xs, us)
    return xs, us, cost, closed_loop_feasible(problem, xs, cost)


@partial(jax.jit, static_argnums=(2,))
def _loop_noise(problem, key, n_windows, plant, process_noise, measurement_noise):
    return loop_noise(problem, key, n_windows, plant, process_noise, measurement_noise)


_plant_step = jax.jit(plant_step)
_add = jax.jit(jnp.add)


@partial(jax.jit, static_argnums=(2,))
def _local_stage(problem, key, config):
    return local_stage_traced(problem, key, config)


def stack_solutions(solutions: list[Solution]) -> Solution:
    """A batch ``Solution`` (every field with a leading axis) from one per element."""
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *solutions)

