"""QuantGraph (paper Alg. 1): a local stage, then a receding-horizon global stage.

**Local stage.**  For ``k = 0 … T−1`` GroverMin over the ``2^(M_loc·n_u)``
one-step controls minimises ``ℓ_local,k = ℓ_k(x_k, u) + λ_{k+1}(f(x_k, u))``;
the dynamics step with the chosen input.  The lookahead ``λ`` is either
``"terminal"`` (the paper's text: ``λ = φ``, for a quadratic cost
``(x − x_T^ref)ᵀ P (x − x_T^ref)``) or ``"next-stage"`` (the authors' script:
the state part of the next stage's cost, ``(x − x_ref)ᵀ Q_{k+1} (x − x_ref)``,
and ``φ`` only at the last step ``k + 1 = T``).  Its trajectory's true
cost ``J_loc = Σ ℓ_k + φ(x_T)`` is the threshold ``τ₀``.

**Global stage.**  For ``t = 0 … T − N_c``: every string's window cost at the
current state (exact QUBO for LTI + quadratic without a state box, rollouts
otherwise: the same numbers; the window predicts to ``T``, or to
``min(t + N_p, T)`` with a prediction horizon, and charges ``φ`` at its end
unless ``window_terminal=False``, the scripts' running-costs-only window), GroverMin from a threshold set by the policy,
apply the first input to the true dynamics; the last window's whole plan is
applied, so exactly ``T`` controls result.  Threshold policies:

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

import dataclasses
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import (as_float_array, check_int, check_key, check_window_options, check_window_size,
                      format_bytes, memory_limit_bytes)
from .gas import GasConfig, grover_min_traced
from .grover import WHOLE_SORT_BITS
from .problem import TrajectoryProblem
from .qubo import all_costs_traced, window_qubo_traced
from .systems import rollout
from .windows import window_costs_traced

POLICIES = ("paper", "shifted", "cold")
LOOKAHEADS = ("terminal", "next-stage")
BYTES_PER_STRING = 48  # live bytes per window string and key: costs, table, sort (XLA's memory analysis: 24–42)
ROLLOUT_BATCH = 4096   # strings rolled out at once (window_costs' batch_size); ~16·(n_x + n_u + 2) bytes each
MAX_CHUNK = 1024       # keys per compiled call of solve_batch; more adds memory, not speed


@dataclasses.dataclass(frozen=True)
class QuantGraphConfig:
    """Static settings of the solver.

    Args:
      local_bits: ``M_loc`` bits per input of the local stage, or ``None`` (no local stage).
      global_bits: ``M`` of the global stage: one int, or one per window start
        ``t = 0 … T − N_c`` (a tuple).
      control_horizon: ``N_c``.
      policy: ``"paper"``, ``"shifted"`` or ``"cold"``.
      gas: ``GasConfig`` of every search (picks the engine).
      prediction_horizon: the paper's ``N_p``: ``None`` (every window predicts to
        ``T``, eq. MPC_objective) or ``N_p ≥ N_c``: window ``t`` predicts to
        ``min(t + N_p, T)`` and charges the terminal cost there.
      local_lookahead: what the local stage charges on ``x_{k+1}``:
        ``"terminal"`` (the text, ``φ``) or ``"next-stage"`` (the script, the
        state part of ``ℓ_{k+1}``; ``φ`` at the last step).
      window_terminal: whether a window charges ``φ`` at its end (the text,
        default) or only its running costs (``False``, the scripts).
    """

    local_bits: int | None = None
    global_bits: int | tuple[int, ...] = 6
    control_horizon: int = 2
    policy: str = "shifted"
    gas: GasConfig = GasConfig()
    prediction_horizon: int | None = None
    local_lookahead: str = "terminal"
    window_terminal: bool = True

    def __post_init__(self):
        if self.local_bits is not None:
            check_int("local_bits", self.local_bits, 1, 31)
        if isinstance(self.global_bits, (list, tuple)):
            object.__setattr__(self, "global_bits", tuple(
                check_int("global_bits entry", b, 1, 31) for b in self.global_bits))
            if not self.global_bits:
                raise ValueError("global_bits must not be empty")
        else:
            check_int("global_bits", self.global_bits, 1, 31)
        check_int("control_horizon", self.control_horizon, 1)
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {self.policy!r}")
        if not isinstance(self.gas, GasConfig):
            raise TypeError(f"gas must be a GasConfig, got {type(self.gas).__name__}")
        horizon, terminal = check_window_options(self.prediction_horizon, self.window_terminal,
                                                 self.control_horizon)
        object.__setattr__(self, "prediction_horizon", horizon)
        object.__setattr__(self, "window_terminal", terminal)
        if self.local_lookahead not in LOOKAHEADS:
            raise ValueError(f"local_lookahead must be one of {LOOKAHEADS}, got {self.local_lookahead!r}")
        if self.local_lookahead != "terminal" and self.local_bits is None:
            raise ValueError(f"local_lookahead={self.local_lookahead!r} needs a local stage, but local_bits is None "
                             "(set local_bits, or leave local_lookahead at 'terminal')")

    def bits_per_window(self, n_windows: int) -> tuple[int, ...]:
        if isinstance(self.global_bits, tuple):
            if len(self.global_bits) != n_windows:
                raise ValueError(f"global_bits has {len(self.global_bits)} entries; the horizon has "
                                 f"{n_windows} windows (t = 0 … T − N_c)")
            return self.global_bits
        return (self.global_bits,) * n_windows


class LocalResult(NamedTuple):
    """Local stage: states ``(T+1, n_x)``, controls ``(T, n_u)``, true cost ``J_loc``,
    per-step queries and rounds ``(T,)``."""

    xs: jax.Array
    us: jax.Array
    cost: jax.Array
    queries: jax.Array
    rounds: jax.Array


class Solution(NamedTuple):
    """Closed loop of the global stage (``W = T − N_c + 1`` windows).

    ``xs`` ``(T+1, n_x)``, ``us`` ``(T, n_u)``, ``cost`` the true closed-loop
    cost by rollout, ``feasible`` whether ``xs`` stays in the state box;
    per window ``(W,)``: ``queries``, ``rounds``, ``thresholds`` (start
    threshold), ``window_cost`` (chosen string's window cost),
    ``window_min`` (the window's exact optimum), ``window_optimal`` (a finite
    cost equal to ``window_min``: a window with no feasible string is never optimal),
    ``improved`` (GroverMin beat the start threshold), ``fallback``
    (nothing beat it: the incumbent (``shifted``) or the best measured string
    (``paper``) was kept); ``plans`` ``(W, N_c, n_u)``; ``local`` the
    ``LocalResult`` or ``None``.
    """

    xs: jax.Array
    us: jax.Array
    cost: jax.Array
    feasible: jax.Array
    queries: jax.Array
    rounds: jax.Array
    thresholds: jax.Array
    window_cost: jax.Array
    window_min: jax.Array
    window_optimal: jax.Array
    improved: jax.Array
    fallback: jax.Array
    plans: jax.Array
    local: LocalResult | None


def trajectory_cost(problem: TrajectoryProblem, xs: jax.Array, us: jax.Array) -> jax.Array:
    """``Σ_k ℓ_k(x_k, u_k) + φ(x_T)`` of a trajectory: ``xs`` ``(T+1, n_x)``, ``us`` ``(T, n_u)``."""
    xs, us = as_float_array("xs", xs, ndim=2), as_float_array("us", us, ndim=2)
    if xs.shape[0] != us.shape[0] + 1:
        raise ValueError(f"xs must have one row more than us (x_0 … x_T for u_0 … u_{{T-1}}), got "
                         f"{tuple(xs.shape)} and {tuple(us.shape)}")
    ks = jnp.arange(us.shape[0])
    stages = jax.vmap(problem.cost.stage)(xs[:-1], us, ks)
    return jnp.sum(stages) + problem.cost.terminal(xs[-1])


def trajectory_feasible(problem: TrajectoryProblem, xs: jax.Array) -> jax.Array:
    return jnp.all(jax.vmap(problem.inside)(xs))


# ------------------------------------------------------------------ local stage
def local_stage(problem: TrajectoryProblem, key, config: QuantGraphConfig) -> LocalResult:
    """One-step GroverMin per time step (any system). See the module docstring."""
    _check_config(problem, config)
    if config.local_bits is None:
        raise ValueError("config.local_bits is None: this configuration has no local stage")
    return _local_stage(problem, check_key(key), config)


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
        return jnp.where(problem.inside(nxt) & ~jnp.isnan(value), value, jnp.inf)

    return jax.vmap(one)(jnp.arange(2**n, dtype=jnp.int64))


def local_stage_traced(problem, key, config: QuantGraphConfig) -> LocalResult:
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


# ------------------------------------------------------------------ global stage
def global_window_costs(problem: TrajectoryProblem, x, t, n_c: int, steps: int | None = None,
                        prediction_horizon: int | None = None, terminal: bool = True) -> jax.Array:
    """Window costs by the exact QUBO where one exists, by rollouts otherwise
    (``steps``: the static rollout length, at least the steps predicted)."""
    if problem.is_lti_quadratic and problem.state_bounds is None:
        return all_costs_traced(window_qubo_traced(problem, x, t, n_c, prediction_horizon, terminal))
    return window_costs_traced(problem, x, t, n_c, ROLLOUT_BATCH, steps, prediction_horizon, terminal,
                               forward_only=True)


def solve(problem: TrajectoryProblem, key, config: QuantGraphConfig = QuantGraphConfig(),
          search: str = "gas", check: bool = True) -> Solution:
    """QuantGraph on ``problem``: optional local stage, then the receding-horizon global stage.

    Args:
      problem: a ``TrajectoryProblem`` (its grid's bounds are used; bits come from ``config``).
      key: a JAX PRNG key.
      config: ``QuantGraphConfig``.
      search: ``"gas"`` (GroverMin) or ``"exhaustive"`` (the exact optimum of every
        window: the classical receding-horizon baseline, ``2**n`` evaluations each).
      check: compare every window's choice with that window's exhaustive optimum
        (``window_min``, ``window_optimal``); ``False`` skips it (``window_min`` NaN,
        ``window_optimal`` False: unchecked).
    """
    _check_config(problem, config)
    _check_search(search, check)
    return _solve(problem, check_key(key), config, search, check)


def _check_search(search, check) -> None:
    if search not in ("gas", "exhaustive"):
        raise ValueError(f"search must be 'gas' or 'exhaustive', got {search!r}")
    if not isinstance(check, bool):
        raise TypeError(f"check must be True or False, got {check!r}")


@partial(jax.jit, static_argnums=(2, 3, 4))
def _solve(problem, key, config, search, check):
    return solve_traced(problem, key, config, search, check)


def solve_traced(problem, key, config: QuantGraphConfig, search: str = "gas",
                 check: bool = True) -> Solution:
    """``solve`` without checks, for ``jit``/``vmap``."""
    n_c = config.control_horizon
    horizon = problem.horizon
    n_windows = horizon - n_c + 1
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
        steps = horizon - start
        if config.prediction_horizon is not None:
            steps = min(steps, config.prediction_horizon)
        body = partial(_window_step, segment, n_c, config, search, check, steps)
        ts = jnp.arange(start, stop)
        carry, out = jax.lax.scan(body, carry, (ts, keys[start:stop]))
        outputs.append(out)
    out = jax.tree.map(lambda *parts: jnp.concatenate(parts), *outputs)
    plans = out["plan"]
    us = jnp.concatenate([plans[:-1, 0], plans[-1]])
    xs = rollout(problem.system, problem.x0, us)
    return Solution(
        xs=xs, us=us, cost=trajectory_cost(problem, xs, us),
        feasible=trajectory_feasible(problem, xs),
        queries=out["queries"], rounds=out["rounds"], thresholds=out["threshold"],
        window_cost=out["cost"], window_min=out["min"],
        window_optimal=jnp.isfinite(out["cost"]) & (out["cost"] <= out["min"]),
        improved=out["improved"], fallback=out["fallback"], plans=plans, local=local)


def _segments(bits: tuple[int, ...]):
    """Runs of equal bits: ``(bits, start, stop)``."""
    start = 0
    for i in range(1, len(bits) + 1):
        if i == len(bits) or bits[i] != bits[start]:
            yield bits[start], start, i
            start = i


def _window_step(problem, n_c, config, search, check, steps, carry, inputs):
    x, tau, incumbent, has_incumbent = carry
    t, key = inputs
    grid = problem.grid
    costs = global_window_costs(problem, x, t, n_c, steps, config.prediction_horizon, config.window_terminal)
    if check or search == "exhaustive":
        best = jnp.argmin(costs)
    window_min = costs[best] if check else jnp.float64(jnp.nan)

    incumbent_index = grid.index_from_levels(grid.nearest_levels(incumbent))
    incumbent_cost = jnp.where(has_incumbent, costs[incumbent_index], jnp.inf)
    if config.policy == "paper":
        start = tau
    elif config.policy == "shifted":
        start = incumbent_cost
    else:
        start = jnp.float64(jnp.inf)

    if search == "exhaustive":
        index, improved = best, costs[best] < start
        queries = rounds = jnp.int64(0)
    else:
        res = grover_min_traced(costs, key, start, config.gas)
        index, improved, queries, rounds = res.index, res.improved, res.queries, res.rounds
    fallback = ~improved
    if config.policy == "shifted":
        index = jnp.where(improved | ~has_incumbent, index, incumbent_index)
        fallback = fallback & has_incumbent
    chosen_cost = costs[index]
    plan = grid.controls_from_index(index, n_c)
    x_next = problem.system.step(x, plan[0])
    tau_next = jnp.minimum(tau, chosen_cost)
    next_incumbent = jnp.concatenate([plan[1:], plan[-1:]])  # shift one step, hold the last
    out = dict(plan=plan, cost=chosen_cost, min=window_min, queries=queries, rounds=rounds,
               threshold=start, improved=improved, fallback=fallback)
    return (x_next, tau_next, next_incumbent, jnp.bool_(True)), out


def _check_config(problem: TrajectoryProblem, config: QuantGraphConfig) -> None:
    if not isinstance(problem, TrajectoryProblem):
        raise TypeError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    if not isinstance(config, QuantGraphConfig):
        raise TypeError(f"config must be a QuantGraphConfig, got {type(config).__name__}")
    n_c = config.control_horizon
    if n_c > problem.horizon:
        raise ValueError(f"control_horizon must be <= the horizon T={problem.horizon}, got {n_c}")
    n_windows = problem.horizon - n_c + 1
    for bits in sorted(set(config.bits_per_window(n_windows))):
        check_window_size(bits * problem.n_inputs * n_c, BYTES_PER_STRING, f"global stage (M={bits}, N_c={n_c})")
    if config.local_bits is not None:
        check_window_size(config.local_bits * problem.n_inputs, BYTES_PER_STRING,
                          f"local stage (M={config.local_bits})", "Use fewer local bits")


def batch_bytes(problem: TrajectoryProblem, config: QuantGraphConfig, n_keys: int) -> int:
    """Bytes ``solve_batch`` over ``n_keys`` keys holds at once (an upper estimate,
    checked against XLA's memory analysis in the tests)."""
    n_windows = problem.horizon - config.control_horizon + 1
    widths = [b * problem.n_inputs * config.control_horizon for b in config.bits_per_window(n_windows)]
    if config.local_bits is not None:
        widths.append(config.local_bits * problem.n_inputs)
    n_x, n_u, T = problem.n_states, problem.n_inputs, problem.horizon
    rolled = not (problem.is_lti_quadratic and problem.state_bounds is None)
    search = max(BYTES_PER_STRING * 2**n + config.gas.history_bytes(2**n)
                 + (min(ROLLOUT_BATCH, 2**n) * 16 * (n_x + n_u + 2) if rolled else 0) for n in widths)
    outputs = 8 * (2 * (T + 1) * n_x + 2 * T * (n_u + 2) + n_windows * (10 + config.control_horizon * n_u))
    if max(widths) > WHOLE_SORT_BITS:  # searched one key after another
        return search + n_keys * outputs
    return n_keys * (search + outputs)


def solve_batch(problem: TrajectoryProblem, keys, config: QuantGraphConfig = QuantGraphConfig(),
                search: str = "gas", check: bool = True) -> Solution:
    """``vmap`` of ``solve`` over ``keys`` ``(B,)``; fields gain a leading axis ``B``.

    The keys run in chunks of at most ``MAX_CHUNK`` that fit the memory limit
    (``batch_bytes``; half the RAM or ``QUANTGRAPH_MAX_BYTES``), all of one
    compiled shape (the last chunk is padded); results do not depend on the chunking.
    With several devices a chunk's keys are sharded over them (``jax.sharding``).
    Windows over ``grover.WHOLE_SORT_BITS`` bits are searched one key after
    another (``lax.map``) inside the compiled program: under ``vmap`` their pivot
    tables' branches would both run every round.
    """
    _check_config(problem, config)
    _check_search(search, check)
    keys = check_key(keys, batch=True)
    n_keys = keys.shape[0]
    limit = memory_limit_bytes()
    if batch_bytes(problem, config, 1) > limit:
        raise ValueError(f"solve_batch: one key needs {format_bytes(batch_bytes(problem, config, 1))}, more than "
                         f"the limit of {format_bytes(limit)} (half the RAM, or QUANTGRAPH_MAX_BYTES)")
    chunk = min(n_keys, MAX_CHUNK)
    while chunk > 1 and batch_bytes(problem, config, chunk) > limit:
        chunk //= 2
    parts = []
    for start in range(0, n_keys, chunk):
        part = keys[start:start + chunk]
        filled = part.shape[0]
        if filled < chunk:  # pad with copies of the first key: one compiled shape
            part = jnp.concatenate([part, jnp.repeat(part[:1], chunk - filled, axis=0)])
        sol = _solve_batch(problem, _shard(part), config, search, check)
        parts.append(sol if filled == chunk else jax.tree.map(lambda a: a[:filled], sol))
    return parts[0] if len(parts) == 1 else jax.tree.map(lambda *a: jnp.concatenate(a), *parts)


def _shard(keys):
    """``keys`` sharded over the devices when there are several and they divide the batch."""
    devices = jax.devices()
    if len(devices) > 1 and keys.shape[0] % len(devices) == 0:
        from jax.sharding import Mesh, NamedSharding, PartitionSpec

        mesh = Mesh(np.array(devices), ("seeds",))
        return jax.device_put(keys, NamedSharding(mesh, PartitionSpec("seeds")))
    return keys


@partial(jax.jit, static_argnums=(2, 3, 4))
def _solve_batch(problem, keys, config, search, check):
    def one(key):
        return solve_traced(problem, key, config, search, check)

    n_windows = problem.horizon - config.control_horizon + 1
    widest = max(config.bits_per_window(n_windows)) * problem.n_inputs * config.control_horizon
    if search == "gas" and widest > WHOLE_SORT_BITS:
        return jax.lax.map(one, keys)
    return jax.vmap(one)(keys)
