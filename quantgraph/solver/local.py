"""The local stage (paper Alg. 1, first part): one-step GroverMin searches.

For ``k = 0 … T−1`` GroverMin over the ``2^(M_loc·n_u)`` one-step controls
minimises ``ℓ_local,k = ℓ_k(x_k, u) + λ_{k+1}(f(x_k, u))``; the dynamics step
with the chosen input.  The lookahead ``λ`` is either ``"terminal"`` (the
paper's text: ``λ = φ``, for a quadratic cost ``(x − x_T^ref)ᵀ P (x − x_T^ref)``)
or ``"next-stage"`` (the authors' script: the state part of the next stage's
cost, ``(x − x_ref)ᵀ Q_{k+1} (x − x_ref)``, and ``φ`` only at the last step
``k + 1 = T``).  Its trajectory's true cost ``J_loc = Σ ℓ_k + φ(x_T)`` is the
global stage's threshold ``τ₀``.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from quantgraph._checks import check_key
from quantgraph.model.problem import TrajectoryProblem, trajectory_cost
from quantgraph.model.systems import rollout
from quantgraph.search import budgets
from quantgraph.search.engines.counting import memory_pass_rate
from quantgraph.search.gas import grover_min_traced
from quantgraph.solver.config import (LOOKAHEADS, ROLLOUT_STEP_STRINGS, SEARCH_STRINGS, STRING_STEP_STRINGS,
                                      QuantGraphConfig, check_config)
from quantgraph.solver.results import LocalResult
from quantgraph.window.spec import masked


def local_stage(problem: TrajectoryProblem, key, config: QuantGraphConfig) -> LocalResult:
    """One-step GroverMin per time step (any system). See the module docstring.  Refused before any
    work where it is expected to take more than ``config.time_budget`` (``check_local_time``), as
    ``solve`` refuses a closed loop."""
    check_config(problem, config)
    if config.local_bits is None:
        raise ValueError("config.local_bits is None: this configuration has no local stage")
    key = check_key(key)
    check_local_time(problem, config)
    n_bits = config.local_bits * problem.n_inputs
    return budgets.run(lambda: _local_stage(problem, key, config),
                       budgets.watched(config.gas.search_engine, n_bits, config.gas))


def local_work(problem: TrajectoryProblem, config: QuantGraphConfig) -> list[budgets.Estimate]:
    """The local stage's work, as ``config.loop_work`` counts it within a solve: its ``T`` one-step
    cost tables (a rollout step and ``STRING_STEP_STRINGS`` per string, each step) with each
    search's fixed cost, and the ``T`` searches (the engine's ``estimate``; none for an engine that
    makes none)."""
    T, n_bits = problem.horizon, config.local_bits * problem.n_inputs
    searcher, what = config.gas.search_engine, f"local stage (M={config.local_bits})"
    costs = T * (ROLLOUT_STEP_STRINGS + 2.0**n_bits * STRING_STEP_STRINGS) + T * SEARCH_STRINGS
    work = [budgets.Estimate(costs, memory_pass_rate, "strings",
                             f"the costs and loop steps of {T} windows of {n_bits} bits ({what})", "")]
    found = budgets.estimate(searcher, n_bits, config.gas)
    if found is not None:
        work.append(found._replace(strings=T * found.strings, work=f"{T} searches: {found.work}"))
    return work


def check_local_time(problem: TrajectoryProblem, config: QuantGraphConfig) -> None:
    """Refuse, before any work, a local stage whose ``local_work`` is expected to take more than
    ``config.time_budget`` seconds (accepted without measuring a rate where it fits the budget even
    at ``search.budgets.SLOW_RATE``), as ``config.check_loop_time`` refuses a whole solve."""
    budget = config.time_budget
    if budget is None:
        return
    work = local_work(problem, config)
    if sum(w.strings for w in work) / budgets.SLOW_RATE <= budget:
        return
    seconds = sum(w.seconds() for w in work)
    if seconds > budget:
        raise ValueError(
            f"local_stage: the local stage over T={problem.horizon} steps ({problem.horizon} one-step searches of "
            f"{config.local_bits * problem.n_inputs} bits) is expected to take about {seconds:.3g} s here, "
            f"compilation excluded ({'; '.join(w.work for w in work)}), more than QuantGraphConfig.time_budget="
            f"{budget:g} s. Use a shorter horizon or fewer local bits, a larger time_budget, or "
            "QuantGraphConfig(..., time_budget=None) to run it anyway")


@partial(jax.jit, static_argnums=(2,))
def _local_stage(problem, key, config):
    return local_stage_traced(problem, key, config)


def local_costs_traced(problem: TrajectoryProblem, x, k, lookahead: str = "terminal") -> jax.Array:
    """``ℓ_local,k`` of every one-step control string (``+inf`` if ``f(x, u)`` leaves the box);
    ``lookahead`` as in ``QuantGraphConfig.local_lookahead``."""
    grid = problem.grid
    n = grid.window_bits(1)
    cost = problem.cost

    if lookahead not in LOOKAHEADS:
        raise ValueError(f"lookahead must be one of {LOOKAHEADS}, got {lookahead!r}")

    def ahead(nxt):
        if lookahead == "terminal":
            return cost.terminal(nxt)
        nxt_stage = jnp.minimum(k + 1, problem.horizon - 1)
        return jnp.where(k + 1 < problem.horizon, cost.state_cost(nxt, nxt_stage), cost.terminal(nxt))

    def one(index):
        u = grid.controls_from_index(index, 1)[0]
        nxt = problem.system.step(x, u)
        value = cost.stage(x, u, k) + ahead(nxt)
        return masked(value, problem.inside(nxt))

    return jax.vmap(one)(jnp.arange(2**n, dtype=jnp.int64))


def local_stage_traced(problem, key, config: QuantGraphConfig) -> LocalResult:
    """``local_stage`` without checks, for use inside ``jit`` (the solver's and the host loop's)."""
    local = problem.with_bits(config.local_bits)

    def step(x, inputs):
        k, key_k = inputs
        costs = local_costs_traced(local, x, k, config.local_lookahead)
        res = grover_min_traced(costs, key_k, jnp.inf, config.gas)
        u = local.grid.controls_from_index(res.index, 1)[0]
        return problem.system.step(x, u), (u, res.queries, res.rounds)

    keys = jax.random.split(key, problem.horizon)
    _, (us, queries, rounds) = jax.lax.scan(step, problem.x0, (jnp.arange(problem.horizon), keys))
    xs = rollout(problem.system, problem.x0, us)
    return LocalResult(xs, us, trajectory_cost(problem, xs, us), queries, rounds)

