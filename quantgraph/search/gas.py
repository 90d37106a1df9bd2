"""GroverMin: Grover adaptive search for the minimum (paper Alg. 2).

Keep a threshold ``τ`` and a rotation bound ``m``; each round draws
``r ~ U{0, …, ⌈m⌉ − 1}``, applies ``r`` Grover iterations marking
``{s : L(s) < τ}`` to the uniform superposition, measures a candidate and
evaluates it classically.  On improvement ``τ ← L(cand)``, ``m ← 1``;
otherwise ``m ← min(λ m, √N)`` (paper ``λ = 2``; Boyer–Brassard–Høyer–Tapp
``6/5``; Dürr–Høyer ``8/7``; any ``search.schedules`` object).  The oracle
queries of a round are its ``r`` Grover iterations; the measurement is the
engine's (``search.engines``: one protocol, so the loop never names an engine).
Stopping rules:

* ``"stagnation"``: stop once ``patience·√N`` queries have been spent since
  the last improvement (the default);
* ``"cap_failures"``: stop after ``patience`` consecutive failures with ``m``
  at its cap ``√N`` (the paper's rule);
* ``"budget"``: run to the query budget.

Every rule also stops at ``max_queries`` (default Dürr–Høyer's
``22.5·√N + 1.4·lg²N``) and at ``max_rounds``.  The search is one
``lax.while_loop`` over a pure ``gas_step``; randomness is the explicit key.
"""

from __future__ import annotations

import dataclasses
import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_int, check_key, check_number, check_window_size, memory_limit_bytes
from quantgraph.model.encoding import bits_from_index
from quantgraph.search import budgets, grover
from quantgraph.search.chunked import CHUNK, chunked_fidelity, chunked_grover_min
from quantgraph.search.engines.noise import unwrap
from quantgraph.search.engines import ENGINES, Analytic, Counting, Depolarized, Engine, LazyTabulated, Streaming, Tabulated
from quantgraph.search.engines.counting import CostTable
from quantgraph.search.retiring import where_any, while_running
from quantgraph.search.engines.base import DEFAULT_TIME_BUDGET
from quantgraph.search.engines.streaming import QuboStream, check_stream, pass_rate
from quantgraph.search.results import RESULTS
from quantgraph.search.schedules import NAMED, STOP_OBJECTS, Geometric, is_schedule, is_stop_rule
from quantgraph.window.qubo import Qubo, all_costs, make_qubo
from quantgraph.window.stream import stream_min, stream_tables

STOP_RULES = tuple(STOP_OBJECTS)
GROWTH = NAMED

# Status codes of a finished search (``search.results.RESULTS``).
CONVERGED, BUDGET_SPENT, ROUNDS_SPENT = RESULTS.successful, RESULTS.budget_spent, RESULTS.rounds_spent

MIN_GROWTH = 1.01      # λ closer to 1 climbs to the cap √N too slowly to be a schedule
MAX_PATIENCE = 1e4     # in units of √N queries (stagnation) or failures at the cap
MAX_ROUNDS = 2**20     # measurements per search: the per-round history is 24 bytes each


@dataclasses.dataclass(frozen=True)
class GasConfig:
    """Static settings of GroverMin (hashable; fixes the compiled program).

    Args:
      engine: ``"analytic"``, ``"counting"`` (exact like ``"analytic"``, no sort: for batches),
        ``"statevector"``, ``"tabulated"`` or any ``search.engines.Engine`` instance (the protocol
        is in ``engines/base.py``; ``LazyTabulated(circuits.lazy_source(noise))``: gate level, only
        the visited ``(τ, r)`` simulated).  Each engine estimates its search and carries a
        ``time_budget`` (``search.budgets``): e.g. ``Statevector(time_budget=None)`` for no limit.
      growth: ``λ ≥ 1.01``, a number or one of ``"paper"`` (2), ``"bbht"`` (6/5),
        ``"durr_hoyer"`` (8/7), for ``m ← min(λ m, √N)``; or any schedule object
        (``search.schedules``: ``grow(m, cap)``, ``rounds_to_cap(cap)``).
      stop: ``"stagnation"``, ``"cap_failures"``, ``"budget"`` or any stopping-rule
        object (``search.schedules``: ``converged``, ``patience_rounds``).
      patience: for ``"stagnation"``, queries since the last improvement in
        units of ``√N``; for ``"cap_failures"``, consecutive failures at the cap
        (``0 < patience ≤ 10⁴``).
      max_queries: total-query cutoff; ``None`` is ``22.5·√N + 1.4·lg²N``.
      max_rounds: measurement cutoff, at most ``MAX_ROUNDS``; ``None`` picks a
        bound the other rules practically never reach (capped at ``MAX_ROUNDS``).
      fidelity: ``f`` of the global depolarizing model, ``0 < f ≤ 1`` (1: the ideal
        device); ``f < 1`` wraps the engine in ``engines.Depolarized``.

    Examples:
        >>> import quantgraph as qg
        >>> config = qg.GasConfig(growth="paper", patience=2.0)   # λ = 2
        >>> config.growth, config.stop, config.engine
        (2.0, 'stagnation', 'analytic')
        >>> config.query_budget(1024)   # max_queries=None: Dürr–Høyer's 22.5·√N + 1.4·lg²N
        860.0
        >>> qg.GasConfig(growth=0.5)
        Traceback (most recent call last):
        ...
        ValueError: growth must be a finite number >= 1.01, got 0.5
    """

    engine: str | Engine = "analytic"
    growth: float | str | object = 6.0 / 5.0
    stop: str | object = "stagnation"
    patience: float = 4.0
    max_queries: float | None = None
    max_rounds: int | None = None
    fidelity: float = 1.0

    def __post_init__(self):
        if isinstance(self.engine, str):
            if self.engine not in ENGINES:
                raise ValueError(f"engine must be one of {tuple(ENGINES)} or an Engine, got {self.engine!r}")
        elif not isinstance(self.engine, Engine):
            raise TypeError(f"engine must be one of {tuple(ENGINES)} or an Engine instance, got {self.engine!r}")
        if isinstance(self.growth, str) and self.growth not in GROWTH:
            raise ValueError(f"growth must be a number >= {MIN_GROWTH} or one of {tuple(GROWTH)}, got {self.growth!r}")
        growth = GROWTH.get(self.growth, self.growth) if isinstance(self.growth, str) else self.growth
        # (the bound less 1e-6, so that float32(1.01) passes)
        if not is_schedule(growth):
            object.__setattr__(self, "growth", check_number("growth", growth, MIN_GROWTH - 1e-6))
        object.__setattr__(self, "fidelity", check_number("fidelity", self.fidelity, 0, 1, low_open=True))
        if isinstance(self.base_engine, (Tabulated, LazyTabulated)) and self.fidelity != 1.0:
            raise ValueError(f"fidelity must be 1 with engine={self.base_engine.name!r}: the tabulated "
                             "distributions carry their own noise")
        if not (is_stop_rule(self.stop) or (isinstance(self.stop, str) and self.stop in STOP_RULES)):
            raise ValueError(f"stop must be one of {STOP_RULES} or a stopping rule (search.schedules), "
                             f"got {self.stop!r}")
        # past MAX_PATIENCE·√N queries without improvement the default budget (22.5·√N) has long run out
        object.__setattr__(self, "patience", check_number("patience", self.patience, 0, MAX_PATIENCE, low_open=True))
        if self.max_queries is not None:
            object.__setattr__(self, "max_queries", check_number("max_queries", self.max_queries, 0, low_open=True))
        if self.max_rounds is not None:
            # every round is recorded: the history holds max_rounds entries per search
            object.__setattr__(self, "max_rounds", check_int("max_rounds", self.max_rounds, 1, MAX_ROUNDS))

    @property
    def base_engine(self) -> Engine:
        """The engine object named or given by ``engine`` (``search.engines``)."""
        return ENGINES[self.engine] if isinstance(self.engine, str) else self.engine

    @property
    def search_engine(self) -> Engine:
        """The engine GroverMin runs: ``base_engine``, wrapped in ``Depolarized`` when ``fidelity < 1``."""
        return self.base_engine if self.fidelity == 1.0 else Depolarized(self.base_engine, self.fidelity)

    @property
    def stop_rule(self):
        """The stopping-rule object (``search.schedules``)."""
        return STOP_OBJECTS[self.stop] if isinstance(self.stop, str) else self.stop

    @property
    def schedule(self):
        """The growth schedule object (``search.schedules``)."""
        return self.growth if is_schedule(self.growth) else Geometric(self.growth)

    def query_budget(self, n_total: int) -> float:
        """``max_queries``, or Dürr–Høyer's ``22.5·√N + 1.4·lg²N``."""
        if self.max_queries is not None:
            return float(self.max_queries)
        return durr_hoyer_bound(n_total)

    def round_limit(self, n_total: int) -> int:
        """``max_rounds``, or a generous bound from the schedule and the patience."""
        if self.max_rounds is not None:
            return self.max_rounds
        climb = self.schedule.rounds_to_cap(math.sqrt(n_total))
        per_improvement = climb + self.stop_rule.patience_rounds(self.patience) + 8
        return min(int(math.ceil(per_improvement * (math.log2(n_total) + 4))), MAX_ROUNDS)

    def history_bytes(self, n_total: int) -> int:
        """Bytes of one search's per-round history (three arrays of ``round_limit`` entries; the
        chunked loop's padding of ``CHUNK`` and its table of rotation bounds included)."""
        limit = self.round_limit(n_total)
        return 24 * (limit + CHUNK) + 8 * (limit + 1)


class GasState(NamedTuple):
    """Loop state of GroverMin; per-round history is padded past ``rounds``.

    ``marked_count``: the engine's count ``t`` of the threshold (the counting engine keeps its
    ``MarkedSet`` there); ``m``: the rotation bound (the chunked loop, ``search.chunked``, keeps
    the rounds since the last improvement, which fix it); ``key``: the PRNG key (the chunked
    loop keeps ``threefry.CounterWords``).
    """

    key: jax.Array
    threshold: jax.Array
    marked_count: jax.Array
    m: jax.Array
    best_index: jax.Array
    best_cost: jax.Array
    queries: jax.Array
    since_improvement: jax.Array
    failures_at_cap: jax.Array
    rounds: jax.Array
    status: jax.Array
    done: jax.Array
    history_threshold: jax.Array
    history_rotations: jax.Array
    history_cost: jax.Array


class GasResult(NamedTuple):
    """Outcome of one GroverMin search.

    ``index``/``bits``/``cost``: the best string measured (``bits`` least
    significant first); ``queries``: Grover iterations ``Σ r``; ``rounds``:
    measurements; ``improved``: whether ``cost`` beat the start threshold;
    ``status``: a ``RESULTS`` code: 0 converged (stopping rule), 1 query budget spent, 2 round
    limit, 6 NaN among the costs; ``threshold_history``/``rotations``/``candidate_costs``: per round
    (``τ`` after the round, ``r``, the measured cost), padded with NaN / -1
    beyond ``rounds``; ``streamed``: the costs were recomputed from the QUBO pass by pass
    (the streaming engine, chosen or picked because the window did not fit), never held.
    """

    index: jax.Array
    bits: jax.Array
    cost: jax.Array
    queries: jax.Array
    rounds: jax.Array
    improved: jax.Array
    status: jax.Array
    threshold_history: jax.Array
    rotations: jax.Array
    candidate_costs: jax.Array
    streamed: jax.Array


def gas_init(key, threshold, data, n_total: int, config: GasConfig) -> GasState:
    """GroverMin's state before its first round: threshold ``τ``, ``m = 1``, no best string, no queries."""
    rounds = config.round_limit(n_total)
    threshold = jnp.asarray(threshold, jnp.float64)
    return GasState(
        key=key, threshold=threshold, marked_count=config.search_engine.count(data, threshold),
        m=jnp.float64(1.0),
        best_index=jnp.int64(0), best_cost=jnp.float64(jnp.inf), queries=jnp.int64(0),
        since_improvement=jnp.int64(0), failures_at_cap=jnp.int64(0), rounds=jnp.int64(0),
        status=jnp.int32(int(CONVERGED)), done=jnp.bool_(False),
        history_threshold=jnp.full(rounds, jnp.nan), history_rotations=jnp.full(rounds, -1, jnp.int64),
        history_cost=jnp.full(rounds, jnp.nan))


def gas_step(state: GasState, costs: jax.Array, data, config: GasConfig) -> GasState:
    """One round: draw ``r``, measure, evaluate, update ``τ`` and ``m``, test the stop."""
    n_total = costs.shape[0]
    cap = math.sqrt(n_total)
    key, k_rot, k_meas = jax.random.split(state.key, 3)
    r = jnp.floor(jax.random.uniform(k_rot) * jnp.ceil(state.m)).astype(jnp.int64)
    engine = config.search_engine
    index = engine.measure(data, k_meas, state.threshold, r, state.marked_count, n_total)
    cost = costs[index]
    success = cost < state.threshold
    better = cost < state.best_cost
    threshold = jnp.where(success, cost, state.threshold)
    m = jnp.where(success, 1.0, config.schedule.grow(state.m, cap))
    queries = state.queries + r
    since = jnp.where(success, 0, state.since_improvement + r)
    at_cap = (~success) & (state.m >= cap)
    failures_at_cap = jnp.where(at_cap, state.failures_at_cap + 1, 0)
    rounds = state.rounds + 1

    converged = config.stop_rule.converged(since, failures_at_cap, cap, config.patience)
    budget_spent = queries >= config.query_budget(n_total)
    rounds_spent = rounds >= state.history_threshold.shape[0]
    status = jnp.where(converged, int(CONVERGED), jnp.where(budget_spent, int(BUDGET_SPENT), int(ROUNDS_SPENT)))
    slot = state.rounds
    live = ~state.done  # a finished member of a batch is stepped too and must come back unchanged
    marked_count = where_any(success & live, lambda: engine.count(data, threshold), state.marked_count)
    kept = lambda old, new: jnp.where(live, new, old)
    record = lambda history, value, pad: history.at[slot].set(jnp.where(live, value, pad).astype(history.dtype))
    return GasState(
        key=kept(state.key, key), threshold=kept(state.threshold, threshold), marked_count=marked_count,
        m=kept(state.m, m),
        best_index=kept(state.best_index, jnp.where(better, index, state.best_index)),
        best_cost=kept(state.best_cost, jnp.where(better, cost, state.best_cost)),
        queries=kept(state.queries, queries), since_improvement=kept(state.since_improvement, since),
        failures_at_cap=kept(state.failures_at_cap, failures_at_cap),
        rounds=kept(state.rounds, rounds), status=kept(state.status, status.astype(jnp.int32)),
        done=state.done | converged | budget_spent | rounds_spent,
        history_threshold=record(state.history_threshold, threshold, jnp.nan),
        history_rotations=record(state.history_rotations, r, -1),
        history_cost=record(state.history_cost, cost, jnp.nan))


def grover_min(costs, key, threshold=jnp.inf, config: GasConfig = GasConfig(),
               tabulated: grover.Tabulated | None = None) -> GasResult:
    """Grover adaptive search for the minimum of ``costs``.

    Args:
      costs: ``(2**n,)`` every string's cost (``+inf`` = never marked); NaN is refused in a
        host table and, in a JAX array (not read back: no sync), never marked with the
        status ``RESULTS.nan_costs``.  Or a ``Qubo`` (``make_qubo``): its costs are then
        computed here, all at once (``all_costs``) if the window and the engine's tables fit
        in memory, else streamed (``engines.Streaming``, picked for the analytic and the
        counting engine, which it equals in distribution; ``GasResult.streamed`` says so);
        ``engine="streaming"`` always streams (given a cost vector, it runs the counting engine's
        process on it: the same strings for the same key).
      key: a JAX PRNG key.
      threshold: start threshold ``τ₀`` (``+inf``: a cold start).
      config: ``GasConfig``.
      tabulated: the distributions for ``engine="tabulated"`` (``circuits.tabulate``).
    Returns:
      ``GasResult`` (always the best string measured, even if it did not beat ``τ₀``).

    Sizes and time are checked first, from the table's shape (nothing is copied before): a window
    past the memory limit, or whose search the engine expects to take longer than its
    ``time_budget`` (``search.budgets``), is refused with ``ValueError``; a search that runs past
    its budget is stopped and raises ``search.results.TimeBudgetExceeded``.

    Examples:
        The minimum of 16 costs (a permutation of 0 … 15), from a cold start and from a
        threshold nothing beats:

        >>> import jax
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> costs = jnp.array([float((5 * s + 3) % 16) for s in range(16)])   # the minimum is at s = 9
        >>> result = qg.grover_min(costs, jax.random.key(0))
        >>> int(result.index), float(result.cost), result.bits.tolist()   # bits least significant first
        (9, 0.0, [1, 0, 0, 1])
        >>> bool(result.improved), int(result.status)   # beat τ₀ = +inf; 0: the stopping rule ended it
        (True, 0)
        >>> int(result.queries) <= qg.durr_hoyer_bound(16)   # Grover iterations, within the default budget
        True
        >>> bool(qg.grover_min(costs, jax.random.key(0), threshold=0.0).improved)   # nothing costs < 0
        False
    """
    if isinstance(threshold, GasConfig):
        raise TypeError("threshold must be a real number, got a GasConfig: the third positional argument of "
                        "grover_min(costs, key, threshold, config) is the start threshold; pass the settings as "
                        "config=GasConfig(...)")
    if not isinstance(config, GasConfig):
        raise TypeError(f"config must be a GasConfig, got {type(config).__name__}")
    key = check_key(key)
    engine = config.base_engine
    if isinstance(costs, Qubo):
        qubo = make_qubo(*costs)
        n_bits = qubo.n_bits
        if streams(n_bits, config):
            if tabulated is not None:
                raise ValueError("tabulated= goes with engine='tabulated', not with a streamed QUBO")
            config = streaming_config(config)
            threshold = grover.check_threshold(threshold)
            check_stream(n_bits, config.search_engine, "grover_min", config.history_bytes(2**n_bits), qubo)
            budgets.check_time(config.search_engine, n_bits, config, "grover_min")
            return budgets.run(lambda: _grover_min_streamed(qubo, key, threshold, config),
                               budgets.watched(config.search_engine, n_bits, config))
        check_window_size(n_bits, config.search_engine.bytes_per_string, "grover_min", "Use fewer bits")
        budgets.check_time(config.search_engine, n_bits, config, "grover_min")
        costs = all_costs(qubo)
    else:  # sized from the shape alone: a huge table (a broadcast view) is refused before it is copied
        n_bits = _table_bits(costs)
        if n_bits is not None:
            check_window_size(n_bits, config.search_engine.bytes_per_string, "grover_min",
                              "Use a smaller table of costs")
            budgets.check_time(config.search_engine, n_bits, config, "grover_min")
    costs, threshold = grover.check_costs(costs, threshold, power_of_two=True, scan_device=False,
                                          bytes_per_string=config.search_engine.bytes_per_string)
    n_bits = int(costs.shape[0]).bit_length() - 1
    if (isinstance(engine, Tabulated) and engine.source is None) != (tabulated is not None):
        raise ValueError("tabulated= goes with engine='tabulated' and only with it "
                         "(Tabulated(source=...) makes its own tables)")
    return budgets.run(lambda: _grover_min(costs, key, threshold, config, tabulated),
                       budgets.watched(config.search_engine, n_bits, config))


def _table_bits(costs) -> int | None:
    """``n`` of a 1-D table of ``2^n`` costs (``n ≥ 1``), read from its shape without converting
    it; ``None`` for anything else (``grover.check_costs`` says what is wrong)."""
    shape = np.shape(costs) if isinstance(costs, (np.ndarray, jax.Array)) else None
    if shape is None or len(shape) != 1 or shape[0] < 2 or shape[0] & (shape[0] - 1):
        return None
    return int(shape[0]).bit_length() - 1


def streams(n_bits: int, config: GasConfig, limit: int | None = None) -> bool:
    """Whether a QUBO window of ``n`` bits is streamed: ``engine="streaming"``, or an exact ideal
    engine (``"analytic"``/``"counting"``, depolarized or not) whose ``2^n`` costs and tables do
    not fit in ``limit`` bytes (``None``: ``_checks.memory_limit_bytes()``, read now)."""
    inner, _ = unwrap(config.search_engine)
    if isinstance(inner, Streaming):
        return True
    if not isinstance(inner, (Analytic, Counting)) or n_bits > 62:
        return False
    limit = memory_limit_bytes() if limit is None else limit
    return 2**n_bits * config.search_engine.bytes_per_string > limit


def streaming_config(config: GasConfig) -> GasConfig:
    """``config`` with its engine replaced by the streaming engine (its fidelity kept): picked by
    itself, it takes the replaced engine's ``time_budget`` (``AUTO_TIME_BUDGET`` by default; a
    chosen ``Streaming(time_budget=None)`` runs any window)."""
    inner, _ = unwrap(config.search_engine)
    if isinstance(inner, Streaming):
        return config
    if isinstance(config.engine, Depolarized):
        raise ValueError("a window that must stream takes its noise as GasConfig(fidelity=...), "
                         "not an engine wrapped in Depolarized by hand")
    return dataclasses.replace(config, engine=Streaming(time_budget=inner.time_budget))


@partial(jax.jit, static_argnums=(3,))
def _grover_min(costs, key, threshold, config, tabulated=None):
    return grover_min_traced(costs, key, threshold, config, tabulated)


@partial(jax.jit, static_argnums=(3,))
def _grover_min_streamed(qubo, key, threshold, config):
    return grover_min_stream_traced(qubo, key, threshold, config)


def grover_min_traced(costs, key, threshold, config: GasConfig, tabulated=None) -> GasResult:
    """``grover_min`` without checks, for use inside ``jit``/``vmap``/``scan``; NaN costs are
    never marked, and the result's status is then ``RESULTS.nan_costs``."""
    fidelity = chunked_fidelity(config.search_engine)
    n_total = costs.shape[0]
    nan = jnp.isnan(costs)
    costs = jnp.where(nan, jnp.inf, costs)
    if fidelity is not None:  # the counting engine: rounds simulated in chunks (search.chunked)
        return chunked_grover_min(CostTable(costs), key, threshold, config, fidelity, jnp.any(nan))
    data = config.search_engine.prepare(costs, tabulated)
    state = gas_init(key, threshold, data, n_total, config)
    watch = budgets.watch(config.search_engine, n_total.bit_length() - 1, config)
    state = while_running(lambda operands, s: gas_step(s, *operands, config), state, (costs, data), watch)
    return gas_result(state, threshold, jnp.any(nan), n_total)


def grover_min_stream_traced(qubo: Qubo, key, threshold, config: GasConfig) -> GasResult:
    """GroverMin on a QUBO window through the streaming engine (``config``'s engine must be it,
    bare or depolarized), for use inside ``jit``/``scan``."""
    return stream_search(QuboStream.of(qubo), key, threshold, config)


def stream_search(source: QuboStream, key, threshold, config: GasConfig) -> GasResult:
    """``grover_min_stream_traced`` on a prepared stream (its tables made once per window)."""
    fidelity = chunked_fidelity(config.search_engine)
    if fidelity is None or not isinstance(unwrap(config.search_engine)[0], Streaming):
        raise TypeError(f"a streamed window needs the streaming engine, got {config.search_engine.name}")
    result = chunked_grover_min(source, key, threshold, config, fidelity, source.any_nan())
    return result._replace(streamed=jnp.bool_(True))


def gas_result(state: GasState, threshold, any_nan, n_total: int, rounds: int | None = None) -> GasResult:
    """The ``GasResult`` of a finished loop (the history cut to ``rounds`` entries if given)."""
    cut = slice(None) if rounds is None else slice(rounds)
    return GasResult(
        index=state.best_index, bits=bits_from_index(state.best_index, n_total.bit_length() - 1),
        cost=state.best_cost, queries=state.queries, rounds=state.rounds,
        improved=state.best_cost < threshold,
        status=jnp.where(any_nan, int(RESULTS.nan_costs), state.status).astype(jnp.int32),
        threshold_history=state.history_threshold[cut], rotations=state.history_rotations[cut],
        candidate_costs=state.history_cost[cut], streamed=jnp.bool_(False))


class ExactMinimum(NamedTuple):
    """A QUBO's least cost and its first string by the kernel a ``GasResult`` was costed with;
    ``optimal``: the result's cost equals it exactly (``exact_minimum``)."""

    index: int
    cost: float
    optimal: bool


def exact_minimum(qubo, result: GasResult, time_budget=DEFAULT_TIME_BUDGET) -> ExactMinimum:
    """Every string of ``qubo`` enumerated by the kernel that costed ``result`` (``grover_min`` on
    that QUBO): the stream's fixed-order sums where ``result.streamed`` (``window.stream``), else
    ``all_costs``'s matrix product.  The two round differently (in the last digits), so comparing a
    streamed search's cost with ``all_costs``'s minimum can report ``optimal`` for two different
    numbers, or miss the optimum; here ``optimal`` is ``result.cost == cost`` exactly, one kernel on
    both sides, so ``optimal`` holds if and only if the two reported numbers are equal.  A pass over
    the ``2^n`` strings: memory checked as by ``all_costs`` where they are held, and a streamed
    pass refused past ``time_budget`` seconds (``None``: no limit) at this process's pass rate."""
    qubo = make_qubo(*qubo)
    if not isinstance(result, GasResult):
        raise TypeError(f"result must be a GasResult (grover_min's), got {type(result).__name__}")
    if int(np.shape(result.bits)[-1]) != qubo.n_bits or np.ndim(result.cost) != 0:
        raise ValueError(f"result must be one search of this QUBO's {qubo.n_bits} bits, got bits of shape "
                         f"{np.shape(result.bits)}")
    if bool(result.streamed):
        check_stream(qubo.n_bits, Streaming(), "exact_minimum", qubo=qubo)
        one_pass = budgets.Estimate(2.0**qubo.n_bits, pass_rate, "strings", f"one pass over 2**{qubo.n_bits} strings",
                                    "Use fewer bits")
        budgets.check_estimate(one_pass, budgets.check_budget(time_budget), "exact_minimum",
                               f"enumerating a streamed window of {qubo.n_bits} bits", "time_budget=None")
        index, cost = _stream_min(qubo)
    else:
        costs = all_costs(qubo)
        index = jnp.argmin(costs)
        cost = costs[index]
    cost = float(cost)
    return ExactMinimum(int(index), cost, float(result.cost) == cost)


@jax.jit
def _stream_min(qubo):
    return stream_min(stream_tables(qubo))


def durr_hoyer_bound(n_total: int) -> float:
    """Dürr–Høyer's expected-query bound ``22.5·√N + 1.4·lg²N`` for ``N = n_total ≥ 1`` strings (an int).

    Examples:
        >>> import quantgraph as qg
        >>> qg.durr_hoyer_bound(1024)   # 22.5·32 + 1.4·10²: GasConfig's default max_queries for 10 bits
        860.0
        >>> round(qg.durr_hoyer_bound(2**12), 1)
        1641.6
    """
    try:
        n_total = check_int("n_total", n_total, 1)
    except (TypeError, ValueError) as err:
        raise type(err)(f"durr_hoyer_bound: {err} (N, the number of strings: an integer >= 1)") from None
    return 22.5 * math.sqrt(n_total) + 1.4 * math.log2(n_total) ** 2
