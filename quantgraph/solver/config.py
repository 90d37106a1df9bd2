"""Static settings of QuantGraph (``QuantGraphConfig``) and their checks against a problem.

Threshold policies ``POLICIES`` and local-stage lookaheads ``LOOKAHEADS`` are
described in ``solver.receding`` and ``solver.local``.  Memory: a window of
``n`` bits holds the engine's ``bytes_per_string·2^n`` bytes per key (costs,
engine table) plus, on the rollout path, ``ROLLOUT_BATCH`` rolled-out strings
at a time; a QUBO window that does not fit (or any, with ``engine="streaming"``) is
streamed, in ``window.stream.stream_bytes(n)``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quantgraph._checks import MEMORY_VARIABLE, check_int, check_window_size, format_bytes, memory_limit_bytes
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.search import budgets
from quantgraph.search.classical import AnnealConfig, MiqpConfig
from quantgraph.search.engines import Streaming, Tabulated
from quantgraph.search.engines.counting import memory_pass_rate
from quantgraph.search.engines.streaming import check_stream
from quantgraph.search.gas import GasConfig, streaming_config, streams
from quantgraph.solver.policies import POLICY_OBJECTS, is_policy
from quantgraph.window.spec import Window

POLICIES = tuple(POLICY_OBJECTS)
LOOKAHEADS = ("terminal", "next-stage")
ROLLOUT_BATCH = 4096   # strings rolled out at once (window_costs' batch_size); ~16·(n_x + n_u + 2) bytes each
MAX_CHUNK = 1024       # keys per compiled call of solve_batch; more adds memory, not speed
LOOP_BUDGET = 3600.0   # seconds a whole solve may be expected to take (QuantGraphConfig.time_budget)
# the closed loop's work besides its searches, in strings of a counting pass (memory_pass_rate), measured
# on a loaded 2-core EPYC at 5.2e8 strings/s: a step of a window QUBO's scan over T (1.6-2.9 us), a step
# of a batch of rollouts (16-22 us at 64 strings) and each string's share of it (25-90 for the double
# integrator and the cart pole); and each search's fixed cost past its engine's estimate (the loop's step,
# setup and bookkeeping: 2-4 ms measured per search of 10-12 bits in the paper's double integrator)
SEARCH_STRINGS = 1e6
QUBO_STEP_STRINGS = 1500.0
ROLLOUT_STEP_STRINGS = 8192.0
STRING_STEP_STRINGS = 64.0


@dataclasses.dataclass(frozen=True)
class QuantGraphConfig:
    """Static settings of the solver.

    Args:
      local_bits: ``M_loc`` bits per input of the local stage, or ``None`` (no local stage).
      global_bits: ``M`` of the global stage: ``None`` (default: the problem grid's
        ``ControlGrid.bits``), one int (overrides the grid's bits: the windows are
        ``M·n_u·N_c`` bits over the grid's bounds), or one per window start
        ``t = 0 … T − N_c`` (a tuple).
      control_horizon: ``N_c``.
      policy: ``"paper"``, ``"shifted"``, ``"cold"`` or any policy object
        (``solver.policies``: ``start``, ``keeps_incumbent``).
      gas: ``GasConfig`` of every GroverMin search (picks the engine).
      anneal: ``AnnealConfig`` of the windows of ``search="anneal"`` (reads, sweeps, β schedule).
      miqp: ``MiqpConfig`` of the windows of ``search="miqp"`` (SCIP's time limit and gap).
      prediction_horizon: the paper's ``N_p``: ``None`` (every window predicts to
        ``T``, eq. MPC_objective) or ``N_p ≥ N_c``: window ``t`` predicts to
        ``min(t + N_p, T)`` and charges the terminal cost there.
      local_lookahead: what the local stage charges on ``x_{k+1}``:
        ``"terminal"`` (the text, ``φ``) or ``"next-stage"`` (the script, the
        state part of ``ℓ_{k+1}``; ``φ`` at the last step).
      window_terminal: whether a window charges ``φ`` at its end (the text,
        default) or only its running costs (``False``, the scripts).
      time_budget: seconds a whole solve (every window and the local stage; a batch: every
        element) may be expected to take, ``None``: no limit; checked before any work
        (``check_loop_time``; each search has its engine's own ``time_budget`` too).  Not part
        of the compiled program: configs that differ only in it compare equal.

    Examples:
        >>> import quantgraph as qg
        >>> config = qg.QuantGraphConfig(control_horizon=2, local_bits=3, gas=qg.GasConfig(growth="paper"))
        >>> config.policy, config.global_bits   # None: the problem grid's bits (config.for_problem)
        ('shifted', None)
        >>> config.window   # window t predicts to T and charges φ there
        Window(control_horizon=2, prediction_horizon=None, terminal=True)
        >>> qg.QuantGraphConfig(global_bits=(4, 4, 6)).bits_per_window(3)   # one M per window start t
        (4, 4, 6)
        >>> qg.QuantGraphConfig(time_budget=10.0) == qg.QuantGraphConfig()   # the budget is no compile key
        True
        >>> qg.QuantGraphConfig(local_lookahead="next-stage")
        Traceback (most recent call last):
        ...
        ValueError: local_lookahead='next-stage' needs a local stage, but local_bits is None (set local_bits, or leave local_lookahead at 'terminal')
    """

    local_bits: int | None = None
    global_bits: int | tuple[int, ...] | None = None
    control_horizon: int = 2
    policy: str | object = "shifted"
    gas: GasConfig = GasConfig()
    anneal: AnnealConfig = AnnealConfig()
    miqp: MiqpConfig = MiqpConfig()
    prediction_horizon: int | None = None
    local_lookahead: str = "terminal"
    window_terminal: bool = True
    time_budget: float | None = dataclasses.field(default=LOOP_BUDGET, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "time_budget", budgets.check_budget(self.time_budget))
        if self.local_bits is not None:
            check_int("local_bits", self.local_bits, 1, 31)
        if isinstance(self.global_bits, (list, tuple)):
            object.__setattr__(self, "global_bits", tuple(
                check_int("global_bits entry", b, 1, 31) for b in self.global_bits))
            if not self.global_bits:
                raise ValueError("global_bits must not be empty")
        elif self.global_bits is not None:
            check_int("global_bits", self.global_bits, 1, 31)
        if not (is_policy(self.policy) or (isinstance(self.policy, str) and self.policy in POLICIES)):
            raise ValueError(f"policy must be one of {POLICIES} or a policy object (solver.policies), "
                             f"got {self.policy!r}")
        for name, kind in (("gas", GasConfig), ("anneal", AnnealConfig), ("miqp", MiqpConfig)):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(f"{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
        window = Window(self.control_horizon, self.prediction_horizon, self.window_terminal)
        object.__setattr__(self, "control_horizon", window.control_horizon)
        object.__setattr__(self, "prediction_horizon", window.prediction_horizon)
        object.__setattr__(self, "window_terminal", window.terminal)
        if self.local_lookahead not in LOOKAHEADS:
            raise ValueError(f"local_lookahead must be one of {LOOKAHEADS}, got {self.local_lookahead!r}")
        if self.local_lookahead != "terminal" and self.local_bits is None:
            raise ValueError(f"local_lookahead={self.local_lookahead!r} needs a local stage, but local_bits is None "
                             "(set local_bits, or leave local_lookahead at 'terminal')")

    @property
    def window(self) -> Window:
        """The global stage's window (``window.spec``): ``N_c``, ``N_p``, whether ``φ`` is charged."""
        return Window(self.control_horizon, self.prediction_horizon, self.window_terminal)

    @property
    def threshold_policy(self):
        """The policy object (``solver.policies``)."""
        return POLICY_OBJECTS[self.policy] if isinstance(self.policy, str) else self.policy

    def for_problem(self, problem) -> "QuantGraphConfig":
        """This config with ``global_bits=None`` made the problem grid's bits (itself otherwise)."""
        if self.global_bits is not None:
            return self
        return dataclasses.replace(self, global_bits=problem.grid.bits)

    def bits_per_window(self, n_windows: int) -> tuple[int, ...]:
        """``M`` of each window start."""
        _check_resolved(self)
        if isinstance(self.global_bits, tuple):
            if len(self.global_bits) != n_windows:
                raise ValueError(f"global_bits has {len(self.global_bits)} entries; the horizon has "
                                 f"{n_windows} windows (t = 0 … T − N_c)")
            return self.global_bits
        return (self.global_bits,) * n_windows

    def distinct_bits(self, n_windows: int) -> list[int]:
        """The distinct ``M`` of ``bits_per_window(n_windows)``, sorted, without building it."""
        _check_resolved(self)
        if isinstance(self.global_bits, tuple):
            return sorted(set(self.bits_per_window(n_windows)))
        return [self.global_bits]


def _check_resolved(config: QuantGraphConfig) -> None:
    if config.global_bits is None:
        raise ValueError("global_bits=None stands for the problem grid's bits: use config.for_problem(problem) "
                         "(solve, solve_batch and the checks do)")


def check_config(problem: TrajectoryProblem, config: QuantGraphConfig, search: str = "gas",
                 check: bool = False) -> None:
    """Refuse, before any work, a ``config`` that ``problem`` cannot run: a window that does not fit
    (in memory, or streamed), or whose search (``search``; ``check``: plus the exhaustive check, one
    pass per window) is expected to take more than its engine's ``time_budget`` (``search.budgets``:
    per search; the closed loop runs one per window)."""
    if not isinstance(problem, TrajectoryProblem):
        raise TypeError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    if not isinstance(config, QuantGraphConfig):
        raise TypeError(f"config must be a QuantGraphConfig, got {type(config).__name__}")
    config = config.for_problem(problem)
    if np.ndim(problem.x0) != 1:
        raise ValueError(f"problem is a batch (its x0 has shape {np.shape(problem.x0)}: built under jax.vmap, every "
                         "leaf leads with a batch axis); solve it with quantgraph.solve_batch(problem, keys, ...), "
                         "or pass one element")
    n_c = config.control_horizon
    if n_c > problem.horizon:
        raise ValueError(f"control_horizon must be <= the horizon T={problem.horizon}, got {n_c}")
    check_solve_size(problem, config)  # first: a huge horizon is refused before anything is sized by it
    engine = config.gas.base_engine
    if isinstance(engine, Tabulated) and engine.source is None:
        raise ValueError("engine='tabulated' samples one given table, but every window of the closed loop has "
                         "its own costs: use search.engines.Tabulated(source=...), which tabulates each window "
                         "(e.g. circuits.table_source(noise_model))")
    for n_bits, searcher, what, streamed in window_searches(problem, config):
        if streamed:
            if not qubo_windows(problem):
                if isinstance(engine, Streaming):
                    raise ValueError(f"{what}: engine='streaming' streams QUBO windows only (an LTI system with "
                                     "quadratic costs and no state box); this problem's windows are rolled out: "
                                     "use engine='counting' (the same strings) or 'analytic'")
                raise ValueError(f"{what}: a window of {n_bits} bits does not fit in memory and only QUBO windows "
                                 "stream (an LTI system with quadratic costs and no state box); this problem's "
                                 "windows are rolled out: use fewer bits")
            check_stream(n_bits, searcher, what, config.gas.history_bytes(2**n_bits))
        else:
            local = what.startswith("local")
            per_string = searcher.bytes_per_string
            if search in ("soft", "straight-through") and not local:  # soft: every string's plan, weight and cost at once
                per_string = max(per_string, 8 * (n_c * problem.n_inputs + 4))
            check_window_size(n_bits, per_string, what,
                              "Use fewer local bits" if local else "Use fewer bits or a shorter control horizon")
        if what.startswith("local") or search == "gas":
            budgets.check_time(searcher, n_bits, config.gas, what, passes=1.0 if check else 0.0)
        elif search == "exhaustive":
            budgets.check_time(searcher, n_bits, config.gas, what, passes=1.0, search=False)


def loop_work(problem: TrajectoryProblem, config: QuantGraphConfig, search: str = "gas",
              check: bool = True) -> list[budgets.Estimate]:
    """The work of one solve, one ``search.budgets.Estimate`` per kind: each global window's search
    (the engine's ``estimate``, as ``check_config`` times it, plus the exhaustive check's pass) times
    the windows of its width; their costs: a QUBO's scan over the ``T`` steps and one pass over the
    strings, or every string rolled out over the steps its window predicts; and the local stage's
    ``T`` one-step searches and costs."""
    config = config.for_problem(problem)
    T, window = problem.horizon, config.window
    n_windows = len(window.starts(T))
    qubo = qubo_windows(problem)
    work = []
    for n_bits, searcher, what, streamed in window_searches(problem, config):
        local = what.startswith("local")
        strings = 2.0**n_bits
        if local:
            count, steps = T, float(T)
            costs = steps * (ROLLOUT_STEP_STRINGS + strings * STRING_STEP_STRINGS)
        else:
            starts = (window.starts(T) if not isinstance(config.global_bits, tuple) else
                      [t for t, b in enumerate(config.bits_per_window(n_windows))
                       if b * problem.n_inputs * config.control_horizon == n_bits])
            count, steps = len(starts), _predicted_steps(window, T, starts)
            costs = (count * (T * QUBO_STEP_STRINGS + (0.0 if streamed else strings)) if qubo else
                     steps * (-(-strings // ROLLOUT_BATCH) * ROLLOUT_STEP_STRINGS + strings * STRING_STEP_STRINGS))
        work.append(budgets.Estimate(costs + count * SEARCH_STRINGS, memory_pass_rate, "strings",
                                     f"the costs and loop steps of {count} windows of {n_bits} bits ({what})", ""))
        found = budgets.estimate(searcher, n_bits, config.gas)
        if found is not None and (local or search != "soft" and search != "straight-through"):
            if not local and search != "gas":  # exhaustive (or the soft searches): one pass, no GroverMin
                found = found._replace(strings=strings)
            elif not local and check:
                found = found.plus(strings)
            work.append(found._replace(strings=count * found.strings, work=f"{count} searches: {found.work}"))
    return work


def _predicted_steps(window: Window, T: int, starts) -> float:
    """``Σ_t (e_t − t)`` over the window ``starts`` (a ``range``: in closed form, with
    ``e_t − t = min(N_p, T − t)``)."""
    if not isinstance(starts, range):
        return float(sum(window.end(t, T) - t for t in starts))
    a, b, n_p = starts.start, starts.stop, window.prediction_horizon
    cut = a if n_p is None else min(max(T - n_p + 1, a), b)   # t < cut predicts N_p steps, later ones T − t
    return float((cut - a) * (n_p or 0)) + (b - cut) * T - (cut + b - 1) * (b - cut) / 2


def check_loop_time(problem: TrajectoryProblem, config: QuantGraphConfig, search: str = "gas", check: bool = True,
                    elements: int = 1, what: str = "solve") -> None:
    """Refuse, before any work, a solve (``elements`` of them: a batch) whose ``loop_work`` is
    expected to take more than ``config.time_budget`` seconds (accepted without measuring a rate
    where it fits the budget even at ``search.budgets.SLOW_RATE``)."""
    budget = config.time_budget
    work = loop_work(problem, config, search, check) if budget is not None else []
    if not work or elements * sum(w.strings for w in work) / budgets.SLOW_RATE <= budget:
        return
    seconds = elements * sum(w.seconds() for w in work)
    if seconds > budget:
        n_windows = len(config.window.starts(problem.horizon))
        batch = f" for a batch of {elements} elements" if elements > 1 else ""
        raise ValueError(
            f"{what}: the closed loop over T={problem.horizon} steps ({n_windows} windows"
            f"{', a local stage' if config.local_bits is not None else ''}){batch} is expected to take about "
            f"{seconds:.3g} s here, compilation excluded ({'; '.join(w.work for w in work)}), more than "
            f"QuantGraphConfig.time_budget={budget:g} s. Use a shorter horizon or fewer bits, a larger "
            "time_budget, or QuantGraphConfig(..., time_budget=None) to run it anyway")


def window_searches(problem: TrajectoryProblem, config: QuantGraphConfig, limit: int | None = None):
    """``(bits, engine, what, streamed)`` of every distinct window a solve searches: the global
    stage's widths (streamed under the memory ``limit``, ``search.gas.streams``: then with the
    streaming engine picked), then the local stage's."""
    config = config.for_problem(problem)
    n_c = config.control_horizon
    n_windows = len(config.window.starts(problem.horizon))
    out = []
    for bits in config.distinct_bits(n_windows):
        n_bits = bits * problem.n_inputs * n_c
        streamed = streams(n_bits, config.gas, limit)
        searcher = streaming_config(config.gas).search_engine if streamed else config.gas.search_engine
        out.append((n_bits, searcher, f"global stage (M={bits}, N_c={n_c})", streamed))
    if config.local_bits is not None:
        out.append((config.local_bits * problem.n_inputs, config.gas.search_engine,
                    f"local stage (M={config.local_bits})", False))
    return out


def watched(problem: TrajectoryProblem, config: QuantGraphConfig, search: str, limit: int | None = None) -> bool:
    """Whether a solve's searches compile a watch of their time budget (``search.budgets.watched``)."""
    return any(budgets.watched(searcher, n_bits, config.gas) for n_bits, searcher, what, _ in
               window_searches(problem, config, limit) if search == "gas" or what.startswith("local"))


def solve_bytes(problem: TrajectoryProblem, config: QuantGraphConfig) -> int:
    """Bytes of one solve's results and per-window records (``T + 1`` states, ``T`` controls, the
    ``W`` windows' plans, records (their states and excess costs included) and keys): what grows
    with the horizon, not with the bits."""
    n_windows = len(config.window.starts(problem.horizon))
    n_x, n_u, T = problem.n_states, problem.n_inputs, problem.horizon
    return 8 * (2 * (T + 1) * n_x + 2 * T * (n_u + 2)
                + n_windows * (12 + config.control_horizon * n_u + n_x + 1))


def check_solve_size(problem: TrajectoryProblem, config: QuantGraphConfig) -> None:
    """Refuse a horizon whose records alone (``solve_bytes``) pass the memory limit."""
    need, limit = solve_bytes(problem, config), memory_limit_bytes()
    if need > limit:
        raise ValueError(f"a solve over the horizon T={problem.horizon} holds {format_bytes(need)} of states, "
                         f"controls and per-window records, more than the memory limit of {format_bytes(limit)} "
                         f"(half the RAM, or {MEMORY_VARIABLE}); use a shorter horizon")


def qubo_windows(problem: TrajectoryProblem) -> bool:
    """Whether ``problem``'s windows are exact QUBOs (LTI, quadratic costs, no state box)."""
    return problem.is_lti_quadratic and problem.state_bounds is None


def streams_window(problem: TrajectoryProblem, config: QuantGraphConfig, n_bits: int,
                   limit: int | None = None) -> bool:
    """Whether a global window of ``n`` bits is streamed (``search.gas.streams`` under the memory
    ``limit``; QUBO windows only)."""
    return qubo_windows(problem) and streams(n_bits, config.gas, limit)


SEARCHES = ("gas", "exhaustive", "soft", "straight-through", "anneal", "miqp")
CLASSICAL_SEARCHES = ("anneal", "miqp")   # host calls, window by window (solver.host)


def check_search(search, check, throw=False, config: QuantGraphConfig | None = None,
                 problem: TrajectoryProblem | None = None) -> None:
    """``search`` one of ``SEARCHES`` and the flags bools; a soft search refuses the settings
    that belong to GroverMin (``config.local_bits``, ``policy``, ``gas``), which it cannot honour;
    ``"miqp"`` refuses a ``problem`` whose windows are not quadratic programs (nonlinear dynamics or
    costs; a state box is fine: its constraints are linear in the bits)."""
    if search not in SEARCHES:
        raise ValueError(f"search must be one of {SEARCHES}, got {search!r}")
    if config is not None and search in ("soft", "straight-through"):
        default = QuantGraphConfig()
        for name, why in (("local_bits", "the local stage is a GroverMin search that sets the threshold"),
                          ("policy", "a threshold policy steers GroverMin"),
                          ("gas", "GasConfig configures GroverMin")):
            if getattr(config, name) != getattr(default, name):
                raise ValueError(f"search={search!r} replaces the window search by a tempered expectation, so "
                                 f"config.{name}={getattr(config, name)!r} cannot be honoured ({why}); leave it "
                                 f"at its default {getattr(default, name)!r}")
    if search == "miqp" and problem is not None and not problem.is_lti_quadratic:
        raise ValueError(f"search='miqp' needs windows that are quadratic programs (a LinearSystem and a single "
                         f"QuadraticCost); {type(problem.system).__name__} with {type(problem.cost).__name__} "
                         "has nonlinear windows: use search='anneal' (on the rolled-out costs) or 'gas'")
    for name, flag in (("check", check), ("throw", throw)):
        if not isinstance(flag, bool):
            raise TypeError(f"{name} must be True or False, got {flag!r}")
