"""Classical window searches, run on the host: simulated annealing and an exact MIQP (issue 29).

Both minimise one window's QUBO ``L(b) = bᵀQb + qᵀb + c`` (``window.qubo``) and return a
``ClassicalResult``; its ``cost`` is recomputed from ``(Q, q, c)`` in float64 with numpy, so it
agrees with ``all_costs`` to rounding (``|Δ| ≤ (n + 3)·2⁻⁵³·(|c| + Σ|q| + Σ|Q|)``, first order).

* ``anneal``: ``dwave.samplers.SimulatedAnnealingSampler`` on the BQM of ``(Q, q, c)``:
  linear ``q_i + Q_ii`` (``b_i² = b_i``), quadratic ``Q_ij + Q_ji`` for ``i < j``, offset ``c``.
  Work: ``sweeps·n·reads`` single-flip cost updates.
* ``anneal_table``: the same Metropolis schedule on a table of costs (a window with no QUBO:
  nonlinear dynamics or a state box), each flip one table lookup; ``+inf`` strings are never
  entered from a finite one.  Work: ``sweeps·n·reads`` lookups.
* ``miqp``: SCIP (``pyscipopt``) on the binary program, linearised exactly for binaries
  (``y_ij = b_i b_j`` through ``y ≤ b_i``, ``y ≤ b_j``, ``y ≥ b_i + b_j − 1``, ``0 ≤ y ≤ 1``;
  only the side the coefficient's sign needs), so SCIP solves a MILP.  Scaling: the paper's
  windows have terms ~1e9 that cancel to a minimum ~1e7 (terminal weight 1e8), and SCIP's
  tolerances are relative (``ε = 1e-9``), so costs are never rescaled; instead the bits are
  flipped about an incumbent ``b⁰`` (a 1-flip descent): ``b = b⁰ ⊕ z`` and SCIP minimises
  ``L(b⁰ ⊕ z) − L(b⁰)``, a QUBO in ``z`` whose value is 0 at ``z = 0`` and whose optimum is the
  (small) improvement, so that relative tolerances act on small numbers.  Work: SCIP's nodes.
* ``*_work_to_target``: the work to find the window optimum with probability ``≥ p``.
"""

from __future__ import annotations

import dataclasses
import math
import statistics
import time
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_int, check_key, check_number, format_bytes, memory_limit_bytes
from quantgraph._extras import require
from quantgraph.search import budgets
from quantgraph.search.engines.base import DEFAULT_TIME_BUDGET
from quantgraph.search.results import TimeBudgetExceeded
from quantgraph.window.qubo import Qubo, make_qubo

BETA_SCHEDULES = ("geometric", "linear")


class ClassicalResult(NamedTuple):
    """One classical window search.

    ``index``/``bits``/``cost``: the best string (``bits[j] = (index >> j) & 1``), its cost
    recomputed exactly in float64; ``work``/``work_unit``: the effort (``"spin updates"``:
    ``sweeps·n·reads``; ``"nodes"``: SCIP's branch-and-bound nodes); ``seconds``: wall time;
    ``status``: ``"best-of-reads"`` (annealing proves nothing), or SCIP's ``"optimal"`` (proved
    within its tolerances), ``"gap-limit"``, ``"time-limit"``, ...; extras, ``None`` where they do
    not apply: ``gap`` (SCIP's relative gap), ``nodes``, ``dual_bound`` (a lower bound on ``L``),
    ``reads``, ``sweeps``, ``beta_range``, ``read_costs`` (every read's cost, float64).
    """

    index: int
    bits: np.ndarray
    cost: float
    work: float
    work_unit: str
    seconds: float
    status: str
    gap: float | None = None
    nodes: int | None = None
    dual_bound: float | None = None
    reads: int | None = None
    sweeps: int | None = None
    beta_range: tuple[float, float] | None = None
    read_costs: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class AnnealConfig:
    """Simulated annealing of every window (``search="anneal"``): ``reads`` independent runs of
    ``sweeps`` sweeps (a sweep tries one flip of every bit), ``β`` from ``beta_range[0]`` (hot) to
    ``beta_range[1]`` (cold) on a ``beta_schedule`` (``"geometric"`` or ``"linear"``); ``None``:
    the default from the window's couplings (``anneal``) or cost differences (``anneal_table``);
    ``time_budget``: seconds one window's annealing may take (``None``: no limit; ``anneal``)."""

    reads: int = 100
    sweeps: int = 1000
    beta_range: tuple[float, float] | None = None
    beta_schedule: str = "geometric"
    time_budget: float | None = DEFAULT_TIME_BUDGET

    def __post_init__(self):
        object.__setattr__(self, "time_budget", budgets.check_budget(self.time_budget))
        object.__setattr__(self, "reads", check_int("AnnealConfig.reads", self.reads, 1))
        object.__setattr__(self, "sweeps", check_int("AnnealConfig.sweeps", self.sweeps, 1))
        if self.beta_range is not None:
            object.__setattr__(self, "beta_range", _check_beta_range(self.beta_range))
        if self.beta_schedule not in BETA_SCHEDULES:
            raise ValueError(f"AnnealConfig.beta_schedule must be one of {BETA_SCHEDULES}, got {self.beta_schedule!r}")


@dataclasses.dataclass(frozen=True)
class MiqpConfig:
    """The exact MIQP of every window (``search="miqp"``): SCIP's ``time_limit`` in seconds
    (``> 0``) and relative ``gap`` limit (``≥ 0``; 0 proves the optimum) per window."""

    time_limit: float = 60.0
    gap: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "time_limit", check_number("MiqpConfig.time_limit", self.time_limit, 0,
                                                            low_open=True))
        object.__setattr__(self, "gap", check_number("MiqpConfig.gap", self.gap, 0))


class WorkToTarget(NamedTuple):
    """Work to find the optimum with probability ``≥ p``: ``work`` in ``work_unit`` (``inf``: no
    run succeeded); ``success_rate``/``success_lower``: per-run success, observed and its lower
    confidence bound (1 for a deterministic search); ``runs``: the runs it was measured over."""

    work: float
    work_unit: str
    success_rate: float
    success_lower: float
    runs: int


def cost_of(qubo: Qubo, bits) -> np.ndarray:
    """``L(b)`` in float64 (numpy) for bits ``(..., n)``."""
    Q, q, c = _parts(qubo)
    b = np.asarray(bits, dtype=np.float64)
    return np.einsum("...i,ij,...j->...", b, Q, b) + b @ q + c


def anneal(qubo, key, reads: int = 100, sweeps: int = 1000, beta_range=None,
           beta_schedule_type: str = "geometric", time_budget: float | None = DEFAULT_TIME_BUDGET) -> ClassicalResult:
    """Simulated annealing (``dwave.samplers``) on a window's QUBO; the best of ``reads`` reads.

    Args:
      qubo: a ``Qubo`` (a cost table is refused: see the module docstring).
      key: a JAX PRNG key; the sampler's seed is ``jax.random.bits(key) >> 1`` (uint32; it takes
        seeds below 2³¹).
      reads: independent runs, a positive integer.
      sweeps: sweeps per run (each tries one flip of every bit), a positive integer.
      beta_range: ``(β_hot, β_cold)``, ``0 < β_hot ≤ β_cold``; ``None``: the sampler's default from
        the couplings (reported in ``ClassicalResult.beta_range``).
      beta_schedule_type: ``"geometric"`` or ``"linear"``.
      time_budget: seconds the reads may take (``None``: no limit): refused before any work when
        ``sweeps·n·reads`` spin updates are expected to take longer (``check_work``), and stopped
        between reads (``TimeBudgetExceeded``) when they do.

    Examples:
        >>> import jax
        >>> import quantgraph as qg
        >>> from quantgraph.search.classical import anneal
        >>> qubo = qg.make_qubo(Q=[[0.0, 3.0], [0.0, 0.0]], q=[-1.0, -2.0], c=0.5)   # minimum −1.5 at s = 2
        >>> result = anneal(qubo, jax.random.key(0), reads=10, sweeps=100)
        >>> result.index, result.bits.tolist(), result.cost, result.status
        (2, [0, 1], -1.5, 'best-of-reads')
        >>> result.work, result.work_unit   # sweeps·n·reads
        (2000.0, 'spin updates')
    """
    qubo = _check_qubo(qubo, "anneal", "annealing needs its couplings (Q, q, c); a table of costs already "
                       "gives the exact minimum as its argmin")
    key = check_key(key)
    reads, sweeps = check_int("reads", reads, 1), check_int("sweeps", sweeps, 1)
    if beta_schedule_type not in BETA_SCHEDULES:
        raise ValueError(f"beta_schedule_type must be one of {BETA_SCHEDULES}, got {beta_schedule_type!r}")
    if beta_range is not None:
        beta_range = _check_beta_range(beta_range)
    time_budget = budgets.check_budget(time_budget)
    samplers = require("dwave.samplers", "classical", "anneal")
    dimod = require("dimod", "classical", "anneal")
    Q, q, c = _parts(qubo)
    n = q.shape[0]
    check_work("anneal", n, reads, sweeps, time_budget, reads * (9 * n + 32))
    upper = np.triu(Q + Q.T, 1)
    quadratic = {(i, j): upper[i, j] for i, j in zip(*np.nonzero(upper))}
    bqm = dimod.BinaryQuadraticModel({i: q[i] + Q[i, i] for i in range(n)}, quadratic, float(c), "BINARY")
    seed = int(jax.random.bits(key, (), jnp.uint32)) >> 1    # the sampler takes seeds below 2³¹
    start = time.perf_counter()
    late = (lambda: False) if time_budget is None else (lambda: time.perf_counter() - start > time_budget)
    samples = samplers.SimulatedAnnealingSampler().sample(
        bqm, num_reads=reads, num_sweeps=sweeps, beta_range=beta_range,
        beta_schedule_type=beta_schedule_type, seed=seed, interrupt_function=late)
    seconds = time.perf_counter() - start
    if len(samples) < reads:
        raise TimeBudgetExceeded(f"anneal: {len(samples)} of {reads} reads ({sweeps} sweeps of {n} bits) took "
                                 f"{seconds:.3g} s, past time_budget={time_budget:g} s; use fewer reads or "
                                 "sweeps, or a larger time_budget")
    table = samples.record.sample[:, [samples.variables.index(i) for i in range(n)]].astype(np.int64)
    read_costs = cost_of(qubo, table)
    best = int(np.argmin(read_costs))
    used = samples.info.get("beta_range", beta_range)
    return ClassicalResult(_index(table[best]), table[best].astype(np.int8), float(read_costs[best]),
                           float(sweeps) * n * reads, "spin updates", seconds, "best-of-reads",
                           reads=reads, sweeps=sweeps, beta_range=tuple(float(b) for b in used),
                           read_costs=read_costs)


def anneal_table(costs, key, reads: int = 100, sweeps: int = 1000, beta_range=None,
                 beta_schedule_type: str = "geometric", time_budget: float | None = DEFAULT_TIME_BUDGET
                 ) -> ClassicalResult:
    """Simulated annealing on a table of ``2ⁿ`` costs (``costs[s]`` the cost of string ``s``,
    ``+inf`` where infeasible): ``anneal``'s Metropolis schedule with each flip one lookup.

    Each of ``reads`` runs starts from a uniform random string; a sweep tries bits
    ``j = 0 … n − 1`` in turn, ``s → s ⊕ 2ʲ`` accepted with probability ``min(1, e^{−β Δ})``
    (from ``+inf`` any string is accepted, into ``+inf`` none from a finite one; a ``−inf`` string is
    always entered and never left); ``β`` runs from
    ``β_hot`` to ``β_cold`` over the sweeps (``numpy.geomspace``/``linspace``, as the sampler);
    the default is the sampler's rule on the table: ``β_hot = ln 2 / max|Δ|``,
    ``β_cold = ln 100 / min|Δ|`` over all single flips with finite ``Δ ≠ 0``.  The answer is the
    best final string of the reads; the key alone fixes the run.  ``time_budget`` as in
    ``anneal``, checked before any work only (the run is one compiled loop).
    """
    from quantgraph.search.grover import check_costs

    costs, _ = check_costs(costs, jnp.inf, power_of_two=True)
    key = check_key(key)
    reads, sweeps = check_int("reads", reads, 1), check_int("sweeps", sweeps, 1)
    if beta_schedule_type not in BETA_SCHEDULES:
        raise ValueError(f"beta_schedule_type must be one of {BETA_SCHEDULES}, got {beta_schedule_type!r}")
    time_budget = budgets.check_budget(time_budget)
    costs = costs.astype(jnp.float64)
    n = costs.shape[0].bit_length() - 1
    check_work("anneal_table", n, reads, sweeps, time_budget, reads * (8 * n + 24))
    if beta_range is None:
        largest, smallest = (float(v) for v in _flip_gaps(costs, n))
        if not math.isfinite(smallest):   # every finite flip is flat: any β does the same
            largest = smallest = 1.0
        beta_range = (math.log(2) / largest, math.log(100) / smallest)
    hot, cold = _check_beta_range(beta_range)
    betas = (np.geomspace if beta_schedule_type == "geometric" else np.linspace)(hot, cold, num=sweeps)
    start = time.perf_counter()
    final = np.asarray(_anneal_table(costs, key, jnp.asarray(betas), reads, n))
    seconds = time.perf_counter() - start
    read_costs = np.asarray(costs)[final]
    best = int(final[np.argmin(read_costs)])
    bits = ((best >> np.arange(n)) & 1).astype(np.int8)
    return ClassicalResult(best, bits, float(np.min(read_costs)), float(sweeps) * n * reads, "cost lookups",
                           seconds, "best-of-reads", reads=reads, sweeps=sweeps, beta_range=(hot, cold),
                           read_costs=read_costs)


def check_work(what: str, n: int, reads: int, sweeps: int, time_budget: float | None, read_bytes: int) -> None:
    """Refuse, before any work, annealing whose reads (``read_bytes`` for all of them) and β
    schedule (8 bytes a sweep) pass the memory limit, or whose ``sweeps·n·reads`` spin updates
    are expected to take more than ``time_budget`` seconds (the sampler's rate measured once per
    process, on 64 bits; accepted unmeasured under the budget at ``budgets.SLOW_RATE``)."""
    need, limit = read_bytes + 8 * sweeps, memory_limit_bytes()
    if need > limit:
        raise ValueError(f"{what}: {reads} reads of {n} bits and a schedule of {sweeps} sweeps hold about "
                         f"{format_bytes(need)}, more than the memory limit of {format_bytes(limit)}; use fewer "
                         "reads or sweeps")
    found = budgets.Estimate(float(sweeps) * n * reads, _anneal_rate, "spin updates",
                             f"{sweeps} sweeps × {n} bits × {reads} reads", "Use fewer reads or sweeps")
    budgets.check_estimate(found, time_budget, what, f"annealing a window of {n} bits", "time_budget=None")


def _anneal_rate() -> float:
    """Spin updates per second of ``dwave.samplers``' annealer here (64 dense bits, 20 reads × 200 sweeps)."""
    samplers = require("dwave.samplers", "classical", "anneal")
    dimod = require("dimod", "classical", "anneal")
    rng = np.random.default_rng(0)
    bqm = dimod.BinaryQuadraticModel({i: rng.normal() for i in range(64)},
                                     {(i, j): rng.normal() for i in range(64) for j in range(i + 1, 64)}, 0.0,
                                     "BINARY")
    run = lambda: samplers.SimulatedAnnealingSampler().sample(bqm, num_reads=20, num_sweeps=200, seed=1).record
    return budgets.measured_rate("anneal", lambda: run, 20 * 200 * 64)


@partial(jax.jit, static_argnums=(1,))
def _flip_gaps(costs, n):
    """``(max |Δ|, min |Δ|)`` over single flips with finite ``Δ ≠ 0`` (``(0, inf)`` if none)."""
    index = jnp.arange(costs.shape[0], dtype=jnp.int64)

    def one(j, gaps):
        delta = jnp.abs(costs[index ^ (jnp.int64(1) << j)] - costs)
        real = jnp.isfinite(delta) & (delta > 0)
        return (jnp.maximum(gaps[0], jnp.max(jnp.where(real, delta, 0.0))),
                jnp.minimum(gaps[1], jnp.min(jnp.where(real, delta, jnp.inf))))

    return jax.lax.fori_loop(0, n, one, (jnp.float64(0.0), jnp.float64(jnp.inf)))


@partial(jax.jit, static_argnums=(3, 4))
def _anneal_table(costs, key, betas, reads, n):
    """The final string of each read (``anneal_table``)."""
    start_key, flip_key = jax.random.split(key)
    mask = jnp.uint32(2**n - 1)
    state = (jax.random.bits(start_key, (reads,), jnp.uint32) & mask).astype(jnp.int64)

    def sweep(s, carry):
        uniforms = jax.random.uniform(jax.random.fold_in(flip_key, s), (n, reads))

        def flip(j, carry):
            state, cost = carry
            candidate = state ^ (jnp.int64(1) << j)
            new = costs[candidate]
            # ±inf: from +inf every string but +inf is better, from −inf every string but −inf worse
            same = new == cost
            delta = jnp.where(same, 0.0, jnp.where(jnp.isposinf(cost) | jnp.isneginf(new), -jnp.inf,
                                                   jnp.where(jnp.isneginf(cost) | jnp.isposinf(new), jnp.inf,
                                                             new - cost)))
            accept = (delta <= 0) | (uniforms[j] < jnp.exp(-betas[s] * delta))
            return jnp.where(accept, candidate, state), jnp.where(accept, new, cost)

        return jax.lax.fori_loop(0, n, flip, carry)

    state, _ = jax.lax.fori_loop(0, betas.shape[0], sweep, (state, costs[state]))
    return state


MAX_RECHECKS = 16   # SCIP solutions a miqp may reject (a constraint met only to tolerance, or accept's no)


def miqp(qubo, time_limit: float = 60.0, gap: float = 0.0, constraints=None, accept=None) -> ClassicalResult:
    """The window's minimum by SCIP (``pyscipopt``), linearised exactly and solved about an
    incumbent (module docstring).

    Args:
      qubo: a ``Qubo`` (a cost table is refused: the window then has no QUBO).
      time_limit: seconds, ``> 0``.
      gap: SCIP's relative gap limit ``limits/gap``, ``≥ 0`` (0: prove the optimum).
      constraints: ``None`` or ``(C, d)``: only strings with ``C b ≤ d`` (a window's state box,
        ``window.box.box_constraints``), held to SCIP's feasibility tolerance, set to ``1e-9``;
        ``status == "infeasible"`` when SCIP proves no string meets them.  Each row is scaled to
        ``max |C_i| = 1`` (SCIP's tolerances are absolute), and SCIP's answer is checked exactly in
        float64: one that meets a row only to tolerance is cut off (a no-good constraint) and SCIP
        solves again, up to ``MAX_RECHECKS`` times.
      accept: ``None`` or ``bits -> bool``: a further check of SCIP's answer, cut off the same way
        when it says no (the loop passes "the window's cost table has it finite": a string exactly
        on a state bound may be in the box by one rounding and out by the other).
    Returns:
      ``ClassicalResult``; ``status == "optimal"`` only when SCIP proves it; ``dual_bound`` is
      SCIP's lower bound on ``L``; ``gap`` is ``(cost − dual_bound)/max(|cost|, 1)``, measured
      on ``L`` itself, so SCIP's gap about the incumbent is not what it shows.

    Examples:
        The optimum, proved; then with the constraint ``b₁ ≤ 0`` (a row of ``C b ≤ d``):

        >>> import numpy as np
        >>> import quantgraph as qg
        >>> from quantgraph.search.classical import miqp
        >>> qubo = qg.make_qubo(Q=[[0.0, 3.0], [0.0, 0.0]], q=[-1.0, -2.0], c=0.5)
        >>> result = miqp(qubo)
        >>> result.index, result.cost, result.status, result.dual_bound
        (2, -1.5, 'optimal', -1.5)
        >>> result = miqp(qubo, constraints=(np.array([[0.0, 1.0]]), np.array([0.0])))
        >>> result.index, result.bits.tolist(), result.cost
        (1, [1, 0], -0.5)
    """
    qubo = _check_qubo(qubo, "miqp", "the window has no QUBO (nonlinear dynamics or a state box: "
                       "window_costs) and the MIQP needs one")
    time_limit = check_number("time_limit", time_limit, 0, low_open=True)
    gap = check_number("gap", gap, 0)
    C0, d0 = _check_constraints(constraints, qubo.n_bits)
    C, d = _scaled_rows(C0, d0)
    if accept is not None and not callable(accept):
        raise TypeError(f"accept must be a function bits -> bool or None, got {type(accept).__name__}")
    scip = require("pyscipopt", "classical", "miqp")
    start = time.perf_counter()
    b0 = _descend(qubo)
    if np.any(~np.any(C0 != 0, axis=1) & (d0 < 0)):   # a row 0 ≤ d_i < 0: no string meets it
        return ClassicalResult(_index(b0), b0.astype(np.int8), math.inf, 0.0, "nodes", time.perf_counter() - start,
                               "infeasible", nodes=0, dual_bound=math.inf)
    shift = _flipped(qubo, b0)          # L(b0 ⊕ z) − L(b0) as (W, w): zᵀ W z (upper) + wᵀ z
    model = scip.Model("window")
    model.hideOutput()
    model.setParam("limits/time", time_limit)
    model.setParam("limits/gap", gap)
    model.setParam("limits/absgap", 0.0)
    model.setParam("numerics/feastol", 1e-9)
    W, w = shift
    n = w.shape[0]
    z = [model.addVar(f"z{i}", vtype="B") for i in range(n)]
    sigma = 1 - 2 * b0.astype(np.float64)
    for row, bound in zip(C * sigma, d - C @ b0):    # C (b⁰ + σ∘z) ≤ d
        model.addCons(scip.quicksum(float(row[i]) * z[i] for i in np.flatnonzero(row)) <= float(bound))
    objective = [(w[i], z[i]) for i in range(n) if w[i] != 0]
    for i, j in zip(*np.nonzero(W)):
        y = model.addVar(f"y{i}_{j}", vtype="C", lb=0.0, ub=1.0)
        if W[i, j] < 0:   # minimising pushes y up: only the upper bounds bind
            model.addCons(y <= z[i])
            model.addCons(y <= z[j])
        else:             # pushes y down: only the lower bound binds
            model.addCons(y >= z[i] + z[j] - 1)
        objective.append((W[i, j], y))
    model.setObjective(scip.quicksum(coef * var for coef, var in objective), "minimize")
    if np.all(C @ b0 <= d):   # the incumbent b⁰ (z = 0) is a start solution where it meets the constraints
        start_solution = model.createSol()
        for var in z:
            model.setSolVal(start_solution, var, 0.0)
        model.addSol(start_solution)
    nodes = 0
    for _ in range(MAX_RECHECKS + 1):
        model.optimize()
        nodes += int(model.getNTotalNodes())
        if model.getStatus() == "infeasible" or model.getNSols() == 0:
            seconds = time.perf_counter() - start
            return ClassicalResult(_index(b0), b0.astype(np.int8), math.inf, float(nodes), "nodes", seconds,
                                   "infeasible", gap=None, nodes=nodes, dual_bound=math.inf)
        flips = np.array([round(model.getVal(var)) for var in z], dtype=np.int64)
        bits = (b0 ^ flips).astype(np.int8)
        if np.all(C0 @ bits <= d0) and (accept is None or bool(accept(bits))):   # exactly, as given
            break
        model.freeTransform()     # cut this string off: at least one z differs from its value
        model.addCons(scip.quicksum((1 - z[i]) if flips[i] else z[i] for i in range(n)) >= 1)
    else:
        seconds = time.perf_counter() - start
        return ClassicalResult(_index(bits), bits, math.inf, float(nodes), "nodes", seconds, "rechecks-spent",
                               gap=None, nodes=nodes, dual_bound=None)
    seconds = time.perf_counter() - start
    cost = float(cost_of(qubo, bits))
    base = float(cost_of(qubo, b0))
    dual = min(base + float(model.getDualbound()), cost)
    return ClassicalResult(_index(bits), bits, cost, float(nodes), "nodes", seconds,
                           _status(model.getStatus()), gap=(cost - dual) / max(abs(cost), 1.0),
                           nodes=nodes, dual_bound=dual)


def anneal_work_to_target(qubo, result: ClassicalResult, optimum: float | None = None, p: float = 0.99,
                          confidence: float = 0.95) -> WorkToTarget:
    """Spin updates to reach the window optimum with probability ``≥ p``, from an ``anneal`` result
    (``qubo`` its ``Qubo``) or an ``anneal_table`` one (``qubo`` the table of costs).

    ``optimum``: the minimum cost (e.g. ``all_costs(qubo).min()``); ``None``: by brute force in
    numpy (``n ≤ 20``), or the table's minimum.  A read succeeds when its cost is within
    ``rounding_bound(qubo)`` of it (a table's reads are its own entries: exactly equal);
    ``k`` of ``R`` reads succeed; ``s`` is the one-sided Wilson score lower bound on the per-read
    rate at ``confidence``; reads needed ``⌈log(1−p)/log(1−s)⌉``; work = reads·sweeps·n (``inf``
    when ``s = 0``).
    """
    if result.read_costs is None:
        raise ValueError("result must come from anneal or anneal_table (it carries read_costs)")
    width = len(result.bits)
    p = _check_probability("p", p)
    confidence = _check_probability("confidence", confidence)
    if isinstance(qubo, Qubo) or (isinstance(qubo, tuple) and len(qubo) == 3):
        qubo = make_qubo(*qubo)
        n, slack = qubo.n_bits, rounding_bound(qubo)
        if optimum is None:
            check_int("the window's bits (brute force; pass optimum= for more)", n, 1, 20)
            optimum = float(cost_of(qubo, _all_bits(n)).min())
    else:
        from quantgraph.search.grover import check_costs

        table, _ = check_costs(qubo, jnp.inf, power_of_two=True)
        n, slack = table.shape[0].bit_length() - 1, 0.0
        optimum = float(jnp.min(table)) if optimum is None else optimum
    if n != width:
        raise ValueError(f"the window has {n} bits but result's strings have {width}: pass the QUBO or table "
                         "the result was annealed on")
    optimum = check_number("optimum", optimum)
    runs = result.read_costs.shape[0]
    hits = int(np.sum(result.read_costs <= optimum + slack))
    rate = hits / runs
    lower = wilson_lower(hits, runs, confidence)
    if lower <= 0:
        return WorkToTarget(math.inf, "spin updates", rate, lower, runs)
    needed = math.ceil(math.log1p(-p) / math.log1p(-lower))
    return WorkToTarget(float(needed) * result.sweeps * n, "spin updates", rate, lower, runs)


def rounding_bound(qubo: Qubo) -> float:
    """``(n + 3)·2⁻⁵³·(|c| + Σ|q| + Σ|Q|)``: a bound on the float64 rounding of one cost (first order)."""
    Q, q, c = _parts(qubo)
    return (q.shape[0] + 3) * 2.0**-53 * float(abs(c) + np.abs(q).sum() + np.abs(Q).sum())


def grover_work_to_target(costs, key, p: float = 0.99, seeds: int = 200, config=None) -> WorkToTarget:
    """Grover iterations (oracle queries) to find ``min(costs)`` with probability ``≥ p``: the
    ``p``-quantile over ``seeds`` GroverMin runs (cold start) of their queries, a run that misses
    the minimum counting as ``+inf``; ``config``: a ``GasConfig`` (default: the analytic engine).

    Caveat: one oracle query acts on a superposition of all ``2ⁿ`` strings; it is not one
    classical cost evaluation, so queries and spin updates or nodes are different units.
    """
    from quantgraph.search.gas import GasConfig, grover_min
    from quantgraph.search.grover import check_costs

    config = GasConfig() if config is None else config
    if not isinstance(config, GasConfig):
        raise TypeError(f"config must be a GasConfig, got {type(config).__name__}")
    p = _check_probability("p", p)
    seeds = check_int("seeds", seeds, 1)
    key = check_key(key)
    if isinstance(costs, Qubo):
        from quantgraph.window.qubo import all_costs
        costs = all_costs(costs)
    costs, _ = check_costs(costs, jnp.inf, power_of_two=True, scan_device=False)
    runs = [grover_min(costs, k, config=config) for k in jax.random.split(key, seeds)]   # one compiled search
    runs = jax.tree.map(lambda *leaves: np.stack(leaves), *runs)
    best = float(jnp.min(costs))
    found = np.asarray(runs.cost) == best
    queries = np.where(found, np.asarray(runs.queries, dtype=np.float64), np.inf)
    rank = math.ceil(round(p * seeds, 9))      # the smallest k with k/seeds ≥ p (0.7·10 is 7.000…1)
    work = float(np.sort(queries)[rank - 1])
    rate = float(found.mean())
    return WorkToTarget(work, "oracle queries", rate, rate, seeds)


def miqp_work_to_target(result: ClassicalResult) -> WorkToTarget:
    """SCIP is deterministic: its nodes, if it proved the optimum (else ``inf``)."""
    if result.nodes is None:
        raise ValueError("result must come from miqp (it carries nodes)")
    proved = result.status == "optimal"
    return WorkToTarget(float(result.nodes) if proved else math.inf, "nodes", float(proved), float(proved), 1)


def _parts(qubo: Qubo) -> tuple[np.ndarray, np.ndarray, float]:
    Q, q, c = (np.asarray(part, dtype=np.float64) for part in qubo)
    return Q, q, float(c)


def _check_qubo(qubo, what: str, why: str) -> Qubo:
    """A ``Qubo`` (or a ``(Q, q, c)`` tuple), checked by ``make_qubo``; a table of costs is refused."""
    if not (isinstance(qubo, Qubo) or (isinstance(qubo, tuple) and len(qubo) == 3)):
        raise ValueError(f"{what} needs a Qubo (make_qubo / window_qubo), got {type(qubo).__name__}: {why}")
    return make_qubo(*qubo)


def _check_constraints(constraints, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``(C, d)`` as float64, ``C`` ``(m, n)`` and ``d`` ``(m,)``, finite (no rows: ``None``)."""
    if constraints is None:
        return np.zeros((0, n)), np.zeros(0)
    if not isinstance(constraints, (tuple, list)) or len(constraints) != 2:
        raise ValueError(f"constraints must be a pair (C, d) meaning C b <= d, got {type(constraints).__name__}")
    C, d = (np.asarray(part) for part in constraints)
    if C.dtype.kind not in "iuf" or d.dtype.kind not in "iuf":
        raise TypeError(f"constraints must be real numbers, got dtypes {C.dtype} and {d.dtype}")
    if C.ndim != 2 or C.shape[1] != n or d.shape != (C.shape[0],):
        raise ValueError(f"constraints (C, d) must have shapes (m, {n}) and (m,), got {C.shape} and {d.shape}")
    if not (np.all(np.isfinite(C)) and np.all(np.isfinite(d))):
        raise ValueError("constraints (C, d) must be finite (drop a row whose bound is infinite)")
    return C.astype(np.float64), d.astype(np.float64)


def _scaled_rows(C: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``C b ≤ d`` scaled to ``max |C_i| = 1``; a row without a coefficient is dropped (its
    ``0 ≤ d_i`` is checked on SCIP's answer with the rows as given, and makes every string fail)."""
    scale = np.max(np.abs(C), axis=1) if C.size else np.zeros(C.shape[0])
    keep = scale > 0
    return C[keep] / scale[keep, None], d[keep] / scale[keep]


def _check_beta_range(beta_range) -> tuple[float, float]:
    if not isinstance(beta_range, (tuple, list)) or len(beta_range) != 2:
        raise ValueError(f"beta_range must be a pair (beta_hot, beta_cold), got {beta_range!r}")
    hot = check_number("beta_range[0]", beta_range[0], 0, low_open=True)
    cold = check_number("beta_range[1]", beta_range[1], hot)
    return hot, cold


def _check_probability(name: str, value) -> float:
    value = check_number(name, value, 0, 1, low_open=True)
    if value >= 1:
        raise ValueError(f"{name} must lie in (0, 1), got {value!r}")
    return value


def index_of(bits) -> int:
    """The string index of ``bits`` (``bits[j]`` its bit ``j``, least significant first)."""
    return int(sum(int(b) << j for j, b in enumerate(bits)))


_index = index_of


def _all_bits(n: int) -> np.ndarray:
    """``(2**n, n)``: every string's bits, row ``s`` holding ``(s >> j) & 1``."""
    return (np.arange(2**n)[:, None] >> np.arange(n)) & 1


def wilson_lower(hits: int, runs: int, confidence: float) -> float:
    """One-sided Wilson score lower bound on a binomial rate from ``hits`` of ``runs`` (0 with no
    hit: the formula's value there is 0 up to rounding, e.g. 8.5e-22 at 300 000 runs)."""
    if hits == 0:
        return 0.0
    z = statistics.NormalDist().inv_cdf(confidence)
    rate = hits / runs
    centre = rate + z * z / (2 * runs)
    spread = z * math.sqrt(rate * (1 - rate) / runs + z * z / (4 * runs * runs))
    return max(0.0, (centre - spread) / (1 + z * z / runs))


def _descend(qubo: Qubo) -> np.ndarray:
    """A 1-flip local minimum of ``L`` by steepest descent from all zeros (the incumbent ``b⁰``)."""
    Q, q, _ = _parts(qubo)
    S = Q + Q.T
    d = q + np.diag(Q)
    b = np.zeros(q.shape[0], dtype=np.int64)
    for _ in range(10 * q.shape[0] + 10):
        # gain of flipping bit i: (1 − 2b_i)(d_i + Σ_{j≠i} S_ij b_j)
        delta = (1 - 2 * b) * (d + S @ b - np.diag(S) * b)
        i = int(np.argmin(delta))
        if delta[i] >= 0:
            break
        b[i] ^= 1
    return b


def _flipped(qubo: Qubo, b0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``L(b⁰ ⊕ z) − L(b⁰) = zᵀ W z + wᵀ z`` with ``W`` strictly upper triangular.

    With ``σ_i = 1 − 2b⁰_i``, ``b_i = b⁰_i + σ_i z_i``; the pair ``(i, j)`` carries
    ``S_ij σ_i σ_j`` (``S = Q + Qᵀ``), and ``z_i`` carries ``σ_i (d_i + Σ_{j≠i} S_ij b⁰_j)``."""
    Q, q, _ = _parts(qubo)
    S = Q + Q.T
    np.fill_diagonal(S, 0.0)
    sigma = 1 - 2 * b0.astype(np.float64)
    w = sigma * (q + np.diag(Q) + S @ b0)
    return np.triu(S * np.outer(sigma, sigma), 1), w


def _status(status: str) -> str:
    return {"optimal": "optimal", "timelimit": "time-limit", "gaplimit": "gap-limit",
            "nodelimit": "node-limit", "userinterrupt": "interrupted", "infeasible": "infeasible"}.get(status, status)
