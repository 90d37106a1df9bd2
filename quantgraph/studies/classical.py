"""Study ``classical``: GroverMin against simulated annealing, SCIP's exact MIQP and exhaustive search,
on the same windows and in the same closed loops (issue 29).  Needs the ``classical`` extra.

**Instances** (one cell each):

* the paper's double-integrator windows (``double_integrator_problem(bits=M)``, ``window_qubo``)
  for ``M = 4…8``, ``N_c = 2, 3`` (``n = M·N_c ≤ 24``) at ``t ∈ DI_STARTS``, from the states of
  the exhaustive closed loop with the same ``M`` and ``N_c`` (the windows that loop meets);
* cart-pole windows enumerated by rollouts (``cart_pole_problem(bits=M)`` with its state box,
  ``window_costs``; ``n ≤ 16``) at ``t ∈ CP_STARTS``, from the states of the exhaustive closed
  loop of the cart-pole loop below (``LOOP_CART_POLE``); no QUBO, so no MIQP;
* random dense integer QUBOs: every ``U_ij`` (``i < j``) and ``q_i`` uniform in ``−5…5``
  (``rng = default_rng([n, instance])``), ``L(b) = Σ_{i<j} U_ij b_i b_j + Σ q_i b_i``.

**Per instance**, the work to find the window's exhaustive optimum with probability ``≥ 99 %``
(``search.classical.*_work_to_target``), each in its own unit:

* GroverMin: the 99 % quantile over ``GROVER_SEEDS`` cold-start runs of the analytic engine
  (``grover_work_to_target``) in **oracle queries** (``GROVER_LARGE_SEEDS`` runs from
  ``GROVER_LARGE_BITS`` bits on, where the quantile is their largest; none past ``GROVER_MAX_BITS``:
  the study's 20 minutes do not hold them); its wall time is the JAX simulation's (per run), not a
  quantum device's;
* annealing (``anneal`` on the QUBO, ``anneal_table`` on a table), in **spin updates** (QUBO) or
  **cost lookups** (table), ``reads·sweeps·n`` per run.  The schedule is the best of ``schedules()``:
  ``β`` ∈ {the sampler's default; its cold end 10× and 100× colder; a window-scaled range
  ``β_hot = ln 2 / median|Δ|`` over single flips at ``SCALE_STRINGS`` random strings,
  ``β_cold = ln 100 / min Δ > 0`` over the single flips out of the optimum (tuned with the answer:
  a best case for annealing)} × ``sweeps ∈ SWEEPS``.  A pilot of ``PILOT_READS[sweeps]`` reads per
  schedule picks the one of least estimated work (``(k + ½)/(R + 1)`` reads succeeding); a fresh
  main run of that schedule, with reads enough for about ``TARGET_HITS`` successes (at most
  ``ANNEAL_CAP`` work), gives the work: ``⌈log 0.01 / log(1 − s)⌉·sweeps·n`` with ``s`` the 95 %
  Wilson lower bound on its success rate (``inf`` when no read succeeded; then
  ``anneal_work_lower`` is the bound its zero successes give).  Its wall time to 99 % is the main
  run's seconds scaled to the reads needed;
* SCIP (``miqp``, no time limit reached unless ``MIQP_TIME_LIMIT``): **branch-and-bound nodes** and
  seconds to a proven optimum;
* exhaustive: ``2ⁿ`` **cost evaluations**; seconds of ``all_costs`` + argmin (the cost pass of
  ``window.stream`` past ``ALL_COSTS_MAX_BITS``; rollouts + argmin for a table), compiled beforehand.

One oracle query acts on a superposition of all ``2ⁿ`` strings: it is not one classical cost
evaluation, so the four units are not the same and "least work" compares counts, not costs.

**Closed loops** (``solve``/``solve_batch`` with ``search`` each of ``LOOP_SEARCHES``): the paper's
double integrator (``paper.double_integrator_setup()``: local stage 10 bits, ``M = 6``, ``N_c = 2``)
and the paper's cart pole with fewer bits (``paper.cart_pole_setup(coarse=4, fine=5)``: windows of
8 and 10 bits; no MIQP: its windows are no QPs); annealing with the default ``AnnealConfig``.
Per seed: cost, final state, the fraction of windows whose choice is the window's optimum, the
mean work per window in the search's unit (``Solution.queries``, ``Solution.work``, ``2ⁿ``) and the
wall time of the solve after a warm-up solve (compilation excluded; a batch's time is split evenly).
The quick grid (``QUICK``): 8-bit windows and a 6-bit random QUBO, ``QUICK_SWEEPS``, 20 GroverMin
seeds, one seed per loop: the double integrator at ``M = 4`` without a local stage, and the cart
pole's exhaustive loop only (``QUICK_CP_LOOP``).

**Summary**: per family and solver the least-squares fit of ``log work`` against ``log N``
(``work ∝ N^k``, with ``R²``; infinite work left out and counted), the same for wall time, and per
family and ``n`` the solver of least (median) work in its own unit and the classical solver of
least wall time.
"""

from __future__ import annotations

import functools
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._extras import require
from quantgraph.studies.common import Study, fit_line, markdown_table, seed_keys, window_bytes

FAMILIES = ("double integrator", "cart pole", "random dense")
SOLVERS = ("grover", "anneal", "miqp", "exhaustive")
SOLVER_NAMES = {"grover": "GroverMin", "anneal": "annealing", "miqp": "SCIP", "exhaustive": "exhaustive"}
UNITS = {"grover": "oracle queries", "anneal": "spin updates (QUBO) / cost lookups (table)", "miqp": "nodes",
         "exhaustive": "cost evaluations"}
CAVEAT = ("one oracle query acts on a superposition of all 2ⁿ strings: it is not one classical cost evaluation, "
          "so queries, spin updates, nodes and evaluations are different units")

P_TARGET = 0.99
GROVER_SEEDS = 100
GROVER_LARGE_BITS = 22           # from here on GroverMin runs GROVER_LARGE_SEEDS seeds (1-3 s a run on 2 cores)
GROVER_LARGE_SEEDS = 25
BETAS = ("default", "cold×10", "cold×100", "window")
SWEEPS = (3, 10, 100, 1000)
QUICK_SWEEPS = (10, 100)         # the quick grid's (fewer compiled annealers on tables)
PILOT_READS = {3: 3000, 10: 1000, 100: 300, 1000: 100}
TARGET_HITS = 30
ANNEAL_CAP = 5e7                 # work of the main run at most (spin updates or lookups)
READ_LADDER = tuple(int(m * 10**e) for e in range(2, 8) for m in (1, 3))   # main-run reads (fewer compiles)
SCALE_STRINGS = 1000
MIQP_TIME_LIMIT = 120.0
ALL_COSTS_MAX_BITS = 24          # exhaustive in memory up to here, the streamed cost pass beyond
GROVER_MAX_BITS = 24             # GroverMin's analytic engine past 24 bits does not fit the study's time

DI_STARTS = (0, 3, 6, 9)
CP_STARTS = (0, 15, 30, 45)
LOOP_CART_POLE = {"coarse": 4, "fine": 5}
LOOP_SEARCHES = {"double integrator": ("gas", "anneal", "miqp", "exhaustive"),
                 "cart pole": ("gas", "anneal", "exhaustive")}
LOOP_SEEDS = {"gas": range(5), "anneal": range(3), "miqp": range(1), "exhaustive": range(1)}

FULL = {"di": [(M, n_c) for n_c in (2, 3) for M in range(4, 9)], "di_starts": DI_STARTS,
        "cp": [(M, 2) for M in range(4, 9)] + [(4, 3), (5, 3)], "cp_starts": CP_STARTS,
        "random": {8: 3, 12: 3, 16: 3, 20: 3, 24: 1, 28: 2}, "grover_seeds": GROVER_SEEDS, "loops": True}
# quick: every window of 8 bits but one random QUBO of 6 (two sizes to fit), loops of one seed each
QUICK = {"di": [(4, 2)], "di_starts": (0, 3), "cp": [(4, 2)], "cp_starts": (0,),
         "random": {6: 1, 8: 1}, "grover_seeds": 20, "loops": False}
QUICK_DI_LOOP = 4                # the quick double-integrator loop: M = 4, N_c = 2, no local stage (T = 12)
QUICK_CP_LOOP = {"coarse": 3, "fine": 3, "horizon": 8}


def schedules(quick: bool) -> tuple[tuple[str, int], ...]:
    """Annealing's pilot grid: ``(β, sweeps)`` for ``β ∈ BETAS``, ``sweeps ∈ SWEEPS`` (quick: ``QUICK_SWEEPS``)."""
    return tuple((beta, sweeps) for beta in BETAS for sweeps in (QUICK_SWEEPS if quick else SWEEPS))


def _grid(quick: bool) -> list[dict]:
    g = QUICK if quick else FULL

    def seeds(n):
        return g["grover_seeds"] if n < GROVER_LARGE_BITS else min(g["grover_seeds"], GROVER_LARGE_SEEDS)

    cells = []
    for M, n_c in g["di"]:
        cells += [{"part": "window", "family": "double integrator", "M": M, "N_c": n_c, "t": t, "quick": quick,
                   "grover_seeds": seeds(M * n_c), "seed": 0} for t in g["di_starts"]]
    for M, n_c in g["cp"]:
        cells += [{"part": "window", "family": "cart pole", "M": M, "N_c": n_c, "t": t, "quick": quick,
                   "grover_seeds": seeds(M * n_c), "seed": 0} for t in g["cp_starts"]]
    for n, count in g["random"].items():
        cells += [{"part": "window", "family": "random dense", "n": n, "instance": k, "quick": quick,
                   "grover_seeds": seeds(n), "seed": 0} for k in range(count)]
    for problem, searches in LOOP_SEARCHES.items():
        for search in searches:
            if quick and problem == "cart pole" and search != "exhaustive":   # compiled rollout loops: 5-15 s each
                continue
            cells += [{"part": "loop", "problem": problem, "search": search, "quick": quick, "seed": s}
                      for s in (LOOP_SEEDS[search] if g["loops"] else range(1))]
    return cells


# --- instances ------------------------------------------------------------------------------------

def _setup(problem: str, quick: bool):
    """``(problem, config)`` of a closed loop (module docstring; ``quick``: ``QUICK_DI_LOOP``, ``QUICK_CP_LOOP``)."""
    from quantgraph.model.examples import double_integrator_problem
    from quantgraph.solver.config import QuantGraphConfig
    from quantgraph.studies.paper import cart_pole_setup, double_integrator_setup

    if problem == "double integrator":
        if quick:
            return double_integrator_problem(bits=QUICK_DI_LOOP), QuantGraphConfig(global_bits=QUICK_DI_LOOP)
        return double_integrator_setup()
    return cart_pole_setup(**(QUICK_CP_LOOP if quick else LOOP_CART_POLE))


def _exhaustive_states(problem, config) -> np.ndarray:
    """The states of the exhaustive closed loop (``solve_batch`` of one key: the program the loop cells run)."""
    from quantgraph.solver.batch import solve_batch

    return np.asarray(solve_batch(problem, seed_keys([0]), config, "exhaustive").xs[0])


@functools.lru_cache(maxsize=None)
def _di_states(M: int, n_c: int) -> np.ndarray:
    """States of the exhaustive closed loop of the double integrator at ``M`` bits and ``N_c`` (no local stage)."""
    from quantgraph.model.examples import double_integrator_problem
    from quantgraph.solver.config import QuantGraphConfig

    return _exhaustive_states(double_integrator_problem(bits=M), QuantGraphConfig(global_bits=M, control_horizon=n_c))


@functools.lru_cache(maxsize=None)
def _cp_states(quick: bool) -> np.ndarray:
    """States of the exhaustive closed loop of the study's cart pole (``_setup``)."""
    return _exhaustive_states(*_setup("cart pole", quick))


def random_qubo(n: int, instance: int):
    """The random dense integer QUBO ``instance`` of ``n`` bits (module docstring)."""
    from quantgraph.window.qubo import make_qubo

    rng = np.random.default_rng([n, instance])
    U = np.triu(rng.integers(-5, 6, size=(n, n)), 1).astype(np.float64)
    q = rng.integers(-5, 6, size=n).astype(np.float64)
    return make_qubo(U, q, 0.0)


def instance(cell: dict):
    """``(qubo, table)`` of a window cell: its ``Qubo`` (``None`` for a cart-pole window) and its
    table of ``2ⁿ`` costs (``None`` for a QUBO past ``ALL_COSTS_MAX_BITS``)."""
    from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
    from quantgraph.window.qubo import all_costs, window_qubo
    from quantgraph.window.rollout import window_costs

    if cell["family"] == "random dense":
        qubo = random_qubo(cell["n"], cell["instance"])
    elif cell["family"] == "double integrator":
        p = double_integrator_problem(bits=cell["M"])
        qubo = window_qubo(p, _di_states(cell["M"], cell["N_c"])[cell["t"]], cell["t"], cell["N_c"])
    else:
        p = cart_pole_problem(bits=cell["M"])
        x = _cp_states(cell["quick"])[cell["t"]]
        return None, window_costs(p, x, cell["t"], cell["N_c"])
    return qubo, (all_costs(qubo) if qubo.n_bits <= ALL_COSTS_MAX_BITS else None)


# --- the solvers on one window --------------------------------------------------------------------

def _exhaustive(cell: dict, qubo) -> tuple[int, float, float]:
    """``(index, optimum, seconds)``: every string's cost and the argmin, compiled before it is timed."""
    from quantgraph.window import stream
    from quantgraph.window.qubo import all_costs_traced

    if qubo is None:
        from quantgraph.model.examples import cart_pole_problem
        from quantgraph.window.rollout import window_costs_traced

        p = cart_pole_problem(bits=cell["M"])
        x = jnp.asarray(_cp_states(cell["quick"])[cell["t"]])
        fn = jax.jit(lambda x, t: _argmin(window_costs_traced(p, x, t, cell["N_c"])))
        args = (x, jnp.int64(cell["t"]))
    elif qubo.n_bits <= ALL_COSTS_MAX_BITS:
        fn, args = jax.jit(lambda qb: _argmin(all_costs_traced(qb))), (qubo,)
    else:
        fn, args = jax.jit(lambda qb: stream.stream_min(stream.stream_tables(qb))), (qubo,)
    compiled = fn.lower(*args).compile()
    start = time.perf_counter()
    index, cost = jax.block_until_ready(compiled(*args))
    return int(index), float(cost), time.perf_counter() - start


def _argmin(costs):
    index = jnp.argmin(costs)
    return index, costs[index]


def _grover(table, key, seeds: int) -> dict:
    from quantgraph.search.classical import grover_work_to_target
    from quantgraph.search.gas import grover_min

    jax.block_until_ready(grover_min(table, jax.random.fold_in(key, seeds)))   # compiled before it is timed
    start = time.perf_counter()
    w = grover_work_to_target(table, key, P_TARGET, seeds)
    return {"grover_work": w.work, "grover_success": w.success_rate, "grover_seeds": seeds,
            "grover_seconds": (time.perf_counter() - start) / seeds}


def _flip_gaps_qubo(qubo, optimum_bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(|Δ| at SCALE_STRINGS random strings, Δ of the flips out of the optimum)`` of a QUBO."""
    Q, q, _ = (np.asarray(part, np.float64) for part in qubo)
    S = Q + Q.T
    np.fill_diagonal(S, 0.0)
    d = q + np.diag(Q)
    rng = np.random.default_rng(0)
    B = rng.integers(0, 2, size=(SCALE_STRINGS, q.shape[0]))
    random_gaps = np.abs((1 - 2 * B) * (d + B @ S))
    b = optimum_bits.astype(np.float64)
    return random_gaps.ravel(), (1 - 2 * b) * (d + S @ b)


def _flip_gaps_table(costs: np.ndarray, index: int) -> tuple[np.ndarray, np.ndarray]:
    n = costs.shape[0].bit_length() - 1
    rng = np.random.default_rng(0)
    S = rng.integers(0, costs.shape[0], size=SCALE_STRINGS)
    flips = np.int64(1) << np.arange(n)
    random_gaps = np.abs(costs[S[:, None] ^ flips] - costs[S][:, None]).ravel()
    return random_gaps[np.isfinite(random_gaps)], costs[index ^ flips] - costs[index]


def window_beta_range(random_gaps, optimum_gaps) -> tuple[float, float] | None:
    """``(ln 2 / median|Δ|, ln 100 / min Δ > 0)`` (module docstring); ``None`` where no flip costs anything."""
    random_gaps = random_gaps[random_gaps > 0]
    optimum_gaps = optimum_gaps[np.isfinite(optimum_gaps) & (optimum_gaps > 0)]
    if random_gaps.size == 0 or optimum_gaps.size == 0:
        return None
    cold = math.log(100) / float(optimum_gaps.min())
    return min(math.log(2) / float(np.median(random_gaps)), cold), cold


def _beta_range(beta: str, default, window):
    if beta == "default":
        return None
    if beta == "window":
        return window
    hot, cold = default
    return hot, cold * (10.0 if beta == "cold×10" else 100.0)


_TABLE_SHAPES: set = set()   # (n, reads, sweeps) of the table annealer compiled in this process


def _anneal_table_warm(table, key, reads, sweeps, beta_range):
    """``anneal_table``, run once untimed first for a shape not yet compiled (so ``seconds`` is the run's)."""
    from quantgraph.search.classical import anneal_table

    shape = (int(table.shape[0]), reads, sweeps)
    if shape not in _TABLE_SHAPES:
        anneal_table(table, jax.random.fold_in(key, 1), reads, sweeps, beta_range)
        _TABLE_SHAPES.add(shape)
    return anneal_table(table, key, reads, sweeps, beta_range)


def _work_to_target(result, optimum: float, slack: float, n: int) -> tuple[float, float, float, int]:
    """``(work, success rate, Wilson lower bound, hits)`` of an annealing run (``anneal_work_to_target``'s
    rule, for a QUBO or a table)."""
    from quantgraph.search.classical import wilson_lower

    runs = result.read_costs.shape[0]
    hits = int(np.sum(result.read_costs <= optimum + slack))
    lower = wilson_lower(hits, runs, 0.95)
    if lower <= 0:
        return math.inf, hits / runs, lower, hits
    needed = math.ceil(math.log1p(-P_TARGET) / math.log1p(-lower))
    return float(needed) * result.sweeps * n, hits / runs, lower, hits


def _anneal(qubo, table, optimum: float, index: int, key, grid) -> dict:
    """Pilot over ``grid`` (``schedules``), then the main run of the best (module docstring)."""
    from quantgraph.search.classical import anneal, rounding_bound

    if qubo is not None:
        n, slack = qubo.n_bits, rounding_bound(qubo)
        run = functools.partial(anneal, qubo)
        gaps = _flip_gaps_qubo(qubo, (index >> np.arange(n)) & 1)
    else:
        costs = np.asarray(table)
        n, slack = costs.shape[0].bit_length() - 1, 0.0
        run = functools.partial(_anneal_table_warm, table)
        with np.errstate(invalid="ignore"):   # inf − inf between strings outside the state box
            gaps = _flip_gaps_table(costs, index)
    window = window_beta_range(*gaps)
    default = None
    pilot_rate, pilot_work, pilot_hits, estimates = [], [], [], []
    for i, (beta, sweeps) in enumerate(grid):
        beta_range = _beta_range(beta, default, window)
        if beta == "window" and window is None:   # every flip is flat: the default does the same
            beta_range = None
        result = run(jax.random.fold_in(key, 1 + i), PILOT_READS[sweeps], sweeps, beta_range)
        if beta == "default" and default is None:
            default = result.beta_range
        work, rate, _, hits = _work_to_target(result, optimum, slack, n)
        pilot_rate.append(rate)
        pilot_work.append(work)
        pilot_hits.append(hits)
        shrunk = (hits + 0.5) / (PILOT_READS[sweeps] + 1)
        estimates.append(math.ceil(math.log1p(-P_TARGET) / math.log1p(-shrunk)) * sweeps * n)
    best = int(np.argmin(estimates))
    beta, sweeps = grid[best]
    shrunk = (pilot_hits[best] + 0.5) / (PILOT_READS[sweeps] + 1)
    most = max(int(ANNEAL_CAP // (sweeps * n)), 1)
    wanted = min(max(math.ceil(TARGET_HITS / shrunk), 100), most)
    reads = min(next((r for r in READ_LADDER if r >= wanted), wanted), most)
    beta_range = _beta_range(beta, default, window) if not (beta == "window" and window is None) else None
    result = run(jax.random.fold_in(key, 1000), reads, sweeps, beta_range)
    work, rate, lower, hits = _work_to_target(result, optimum, slack, n)
    needed = math.inf if lower <= 0 else math.ceil(math.log1p(-P_TARGET) / math.log1p(-lower))
    # zero successes in R reads: the rate is below 1 − 0.05^(1/R) at 95 %, so the work is above
    zero_upper = 1 - 0.05 ** (1 / reads)
    lower_work = math.ceil(math.log1p(-P_TARGET) / math.log1p(-zero_upper)) * sweeps * n
    return {"anneal_work": work, "anneal_success": rate, "anneal_lower": lower, "anneal_hits": hits,
            "anneal_reads": reads, "anneal_sweeps": sweeps, "anneal_beta": beta,
            "anneal_beta_range": list(result.beta_range), "anneal_best_cost": float(result.cost),
            "anneal_run_work": float(result.work), "anneal_unit": result.work_unit,
            "anneal_seconds": result.seconds * needed / reads if math.isfinite(needed) else math.inf,
            "anneal_work_lower": float(lower_work) if hits == 0 else work,
            "anneal_pilot_rate": pilot_rate, "anneal_pilot_work": pilot_work}


def _miqp(qubo, optimum: float) -> dict:
    from quantgraph.search.classical import miqp, rounding_bound

    r = miqp(qubo, time_limit=MIQP_TIME_LIMIT)
    proved = r.status == "optimal"
    return {"miqp_work": float(r.nodes) if proved else math.inf, "miqp_nodes": r.nodes, "miqp_status": r.status,
            "miqp_seconds": r.seconds, "miqp_cost": r.cost, "miqp_gap": r.gap,
            "miqp_found": bool(r.cost <= optimum + rounding_bound(qubo))}


def _window(cell: dict) -> dict:
    qubo, table = instance(cell)
    n = qubo.n_bits if qubo is not None else int(table.shape[0]).bit_length() - 1
    index, optimum, seconds = _exhaustive(cell, qubo)
    if table is not None:   # the very costs GroverMin and annealing are scored on
        first = int(jnp.argmin(table))
        if (first, float(table[first])) != (index, optimum):
            raise RuntimeError(f"classical study, {cell}: the timed exhaustive pass found string {index} at "
                               f"{optimum!r}, the window's table {first} at {float(table[first])!r}")
    key = jax.random.key(cell["seed"])
    out = {"n": n, "optimum": optimum, "optimum_index": index, "exhaustive_work": float(2**n),
           "exhaustive_seconds": seconds}
    if table is not None and n <= GROVER_MAX_BITS:
        out.update(_grover(table, jax.random.fold_in(key, 0), cell["grover_seeds"]))
    else:
        out.update(grover_work=None, grover_success=None, grover_seeds=0, grover_seconds=None)
    out.update(_anneal(qubo, table, optimum, index, key, schedules(cell["quick"])))
    if qubo is not None:
        out.update(_miqp(qubo, optimum))
    else:
        out.update(miqp_work=None, miqp_nodes=None, miqp_status="no QUBO (nonlinear dynamics, state box)",
                   miqp_seconds=None, miqp_cost=None, miqp_gap=None, miqp_found=False)
    return out


# --- closed loops ---------------------------------------------------------------------------------

def _loop(config: dict, seeds: list) -> list[dict]:
    from quantgraph.solver.batch import solve_batch
    from quantgraph.solver.receding import solve

    problem, cfg = _setup(config["problem"], config["quick"])
    search = config["search"]
    bits = np.asarray(cfg.bits_per_window(len(cfg.window.starts(problem.horizon))))
    n_c = cfg.control_horizon * problem.n_inputs
    keys = seed_keys(seeds)
    if search in ("gas", "exhaustive"):
        jax.block_until_ready(solve_batch(problem, keys, cfg, search))   # compile
        start = time.perf_counter()
        batch = jax.block_until_ready(solve_batch(problem, keys, cfg, search))
        per = (time.perf_counter() - start) / len(seeds)
        sols = [(jax.tree.map(lambda a, i=i: a[i], batch), per) for i in range(len(seeds))]
    else:
        solve(problem, keys[0], cfg, search)   # compile
        sols = []
        for key in keys:
            start = time.perf_counter()
            sol = jax.block_until_ready(solve(problem, key, cfg, search))
            sols.append((sol, time.perf_counter() - start))
    out = []
    for sol, seconds in sols:
        if search == "gas":
            work, unit = np.asarray(sol.queries, float), "oracle queries"
        elif search == "exhaustive":
            work, unit = 2.0 ** (bits * n_c), "cost evaluations"
        else:
            work = np.asarray(sol.work, float)
            unit = "nodes" if search == "miqp" else ("spin updates" if problem.is_lti_quadratic else "cost lookups")
        out.append({"cost": float(sol.cost), "final_state": np.asarray(sol.xs[-1]).tolist(),
                    "window_optimal": float(np.mean(sol.window_optimal)), "feasible": bool(sol.feasible),
                    "work_per_window": float(np.mean(work)), "work_unit": unit, "windows": int(bits.size),
                    "seconds": seconds,
                    "search_seconds": None if sol.seconds is None else float(np.sum(sol.seconds))})
    return out


def _evaluate(config: dict, seeds: list) -> list[dict]:
    require("dwave.samplers", "classical", "the classical study")
    require("pyscipopt", "classical", "the classical study")
    if config["part"] == "loop":
        return _loop(config, seeds)
    return [_window({**config, "seed": s}) for s in seeds]


def _memory(config: dict, n: int) -> int:
    if config["part"] == "loop":
        return window_bytes(12, n)
    bits = config.get("n") or config["M"] * config["N_c"]
    if bits > ALL_COSTS_MAX_BITS:
        from quantgraph.window.stream import stream_bytes

        return stream_bytes(bits)
    return window_bytes(bits, 1) + 8 * 2**bits


WINDOW_FIELDS = {"n": "int", "optimum": "number", "optimum_index": "int", "exhaustive_work": "number",
                 "exhaustive_seconds": "number", "grover_work": "number", "grover_success": "number",
                 "grover_seeds": "int", "grover_seconds": "number", "anneal_work": "number",
                 "anneal_success": "number", "anneal_lower": "number", "anneal_hits": "int", "anneal_reads": "int",
                 "anneal_sweeps": "int", "anneal_beta": "text", "anneal_beta_range": "numbers",
                 "anneal_best_cost": "number", "anneal_run_work": "number", "anneal_unit": "text",
                 "anneal_seconds": "number", "anneal_work_lower": "number", "anneal_pilot_rate": "numbers",
                 "anneal_pilot_work": "numbers", "miqp_work": "number", "miqp_nodes": "number", "miqp_status": "text",
                 "miqp_seconds": "number", "miqp_cost": "number", "miqp_gap": "number", "miqp_found": "bool"}
LOOP_FIELDS = {"cost": "number", "final_state": "numbers", "window_optimal": "number", "feasible": "bool",
               "work_per_window": "number", "work_unit": "text", "windows": "int", "seconds": "number",
               "search_seconds": "number"}


def _fields(cell: dict) -> dict:
    return LOOP_FIELDS if cell["part"] == "loop" else WINDOW_FIELDS


# --- summary --------------------------------------------------------------------------------------

def _finite(v) -> bool:
    return v is not None and math.isfinite(v)


def _median(values) -> float | None:
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _window_rows(rows: list) -> list[dict]:
    """The window cells, their work and seconds ``inf`` where the solver ran and missed (``null`` in the
    file: no annealing read hit, SCIP at its time limit, GroverMin under 99 %) and ``None`` where it did
    not run (GroverMin past ``GROVER_MAX_BITS``, SCIP on a table)."""
    out = []
    for cell, r in rows:
        if cell["part"] != "window":
            continue
        size = (f"n={cell['n']} #{cell['instance']}" if cell["family"] == "random dense"
                else f"M={cell['M']}, N_c={cell['N_c']}, t={cell['t']}")
        w = {"family": cell["family"], "window": size, **r}
        ran = {"grover": r["grover_seeds"] > 0, "anneal": True, "miqp": r["miqp_nodes"] is not None}
        for solver, did in ran.items():
            for what in ("work", "seconds"):
                if did and w[f"{solver}_{what}"] is None:
                    w[f"{solver}_{what}"] = math.inf
        out.append(w)
    return out


def _fits(windows: list) -> list[dict]:
    out = []
    for family in FAMILIES:
        sel = [w for w in windows if w["family"] == family]
        if not sel:
            continue
        for solver in SOLVERS:
            for what in ("work", "seconds"):
                pairs = [(w["n"], w[f"{solver}_{what}"]) for w in sel if w[f"{solver}_{what}"] is not None]
                if not pairs:
                    continue
                good = [(n, v) for n, v in pairs if math.isfinite(v) and v > 0]
                fit = (fit_line([n * math.log10(2) for n, _ in good], [math.log10(v) for _, v in good])
                       if len({n for n, _ in good}) >= 2 else fit_line([], []))   # one size: no slope
                out.append({"family": family, "solver": solver, "what": what,
                            "unit": "seconds" if what == "seconds" else UNITS[solver],
                            "exponent": fit["slope"], "intercept": fit["intercept"], "r2": fit["r2"], "points": len(good),
                            "left_out": len(pairs) - len(good), "n": [min(n for n, _ in pairs), max(n for n, _ in pairs)]})
    return out


def _wins(windows: list) -> list[dict]:
    out = []
    for family in FAMILIES:
        for n in sorted({w["n"] for w in windows if w["family"] == family}):
            sel = [w for w in windows if w["family"] == family and w["n"] == n]
            row = {"family": family, "n": n, "instances": len(sel)}
            for solver in SOLVERS:
                for what in ("work", "seconds"):
                    values = [w[f"{solver}_{what}"] for w in sel]
                    row[f"{solver}_{what}"] = None if all(v is None for v in values) else _median(values)
            row["anneal_schedules"] = sorted({f"{w['anneal_beta']}, {w['anneal_sweeps']} sweeps" for w in sel})
            row["grover_all_success"] = all(w["grover_success"] is None or w["grover_success"] >= P_TARGET
                                            for w in sel)
            row["anneal_solved"] = sum(_finite(w["anneal_work"]) for w in sel)
            # a lower bound on the median: each window's work, or the bound its zero hits give
            row["anneal_work_floor"] = _median([w["anneal_work_lower"] for w in sel])
            row["miqp_proved"] = sum(w["miqp_status"] == "optimal" for w in sel)
            work = {s: row[f"{s}_work"] for s in SOLVERS if _finite(row[f"{s}_work"])}
            seconds = {s: row[f"{s}_seconds"] for s in ("anneal", "miqp", "exhaustive") if _finite(row[f"{s}_seconds"])}
            row["least_work"] = min(work, key=work.get) if work else None
            row["least_seconds"] = min(seconds, key=seconds.get) if seconds else None
            out.append(row)
    return out


def _loops(rows: list) -> list[dict]:
    out = []
    for problem, searches in LOOP_SEARCHES.items():
        exhaustive = [r for c, r in rows if c["part"] == "loop" and c["problem"] == problem
                      and c["search"] == "exhaustive"]
        for search in searches:
            rs = [r for c, r in rows if c["part"] == "loop" and c["problem"] == problem and c["search"] == search]
            if not rs:
                continue
            out.append({"problem": problem, "search": search, "seeds": len(rs),
                        "cost_mean": float(np.mean([r["cost"] for r in rs])),
                        "cost_max": float(np.max([r["cost"] for r in rs])),
                        "final_state_mean": np.mean([r["final_state"] for r in rs], axis=0).tolist(),
                        "window_optimal": float(np.mean([r["window_optimal"] for r in rs])),
                        "feasible": all(r["feasible"] for r in rs),
                        "reaches_exhaustive": bool(exhaustive) and all(r["cost"] == exhaustive[0]["cost"] for r in rs),
                        "windows": rs[0]["windows"], "work_per_window": float(np.mean([r["work_per_window"] for r in rs])),
                        "work_unit": rs[0]["work_unit"], "seconds": float(np.mean([r["seconds"] for r in rs])),
                        "search_seconds": None if rs[0]["search_seconds"] is None
                        else float(np.mean([r["search_seconds"] for r in rs]))})
    return out


def _summarize(rows: list) -> dict:
    windows = _window_rows(rows)
    fits = _fits(windows)
    wins = _wins(windows)
    loops = _loops(rows)
    chosen = {}
    for family in FAMILIES:
        sel = [w for w in windows if w["family"] == family]
        counts = {}
        for w in sel:
            label = f"{w['anneal_beta']}, {w['anneal_sweeps']} sweeps"
            counts[label] = counts.get(label, 0) + 1
        if counts:
            chosen[family] = dict(sorted(counts.items(), key=lambda kv: -kv[1]))
    skipped = sorted({w["n"] for w in windows if w["grover_work"] is None and w["family"] == "random dense"})
    summary = {"windows": windows, "fits": fits, "wins": wins, "loops": loops, "schedules_chosen": chosen,
               "units": UNITS, "caveat": CAVEAT, "p_target": P_TARGET,
               "schedules": [list(s) for s in schedules(bool(rows) and rows[0][0]["quick"])], "pilot_reads": PILOT_READS, "anneal_cap": ANNEAL_CAP,
               "grover_skipped_bits": skipped}
    summary["conclusion"] = _conclusion(summary)
    return summary


def _exponent(fits, family, solver, what="work"):
    return next((f for f in fits if (f["family"], f["solver"], f["what"]) == (family, solver, what)), None)


def _conclusion(s: dict) -> str:
    parts = []
    for family in FAMILIES:
        ws = [w for w in s["wins"] if w["family"] == family]
        if not ws:
            continue
        exps = []
        for solver in ("grover", "anneal", "miqp"):
            f = _exponent(s["fits"], family, solver)
            if f is not None and math.isfinite(f["exponent"]):
                left = f", {f['left_out']} without a hit left out" if f["left_out"] else ""
                exps.append(f"{SOLVER_NAMES[solver]} N^{f['exponent']:.2f} (R² {f['r2']:.2f}{left})")
        top = max(ws, key=lambda w: w["n"] if w["grover_work"] is not None else -1)
        unit = "lookups" if family == "cart pole" else "spin updates"
        sa = (f"{top['anneal_work']:.3g} {unit}" if _finite(top["anneal_work"])
              else f"≥ {top['anneal_work_floor']:.3g} {unit}")
        at = (f"at n = {top['n']} (medians): GroverMin {top['grover_work']:.3g} queries, annealing {sa} "
              f"({top['anneal_solved']}/{top['instances']} windows hit)")
        if top["miqp_work"] is not None:
            at += f", SCIP {top['miqp_work']:.3g} nodes in {top['miqp_seconds']:.2g} s"
        at += f", exhaustive {top['exhaustive_work']:.3g} evaluations in {top['exhaustive_seconds']:.2g} s"
        fit_text = f"{', '.join(exps)}; " if exps else ""
        parts.append(f"{family} (n = {ws[0]['n']}–{ws[-1]['n']}): {fit_text}{at}")
    proved = [w for w in s["windows"] if w["miqp_work"] is not None]
    scip = (f" SCIP proved {sum(w['miqp_status'] == 'optimal' for w in proved)}/{len(proved)} QUBO optima, in at most "
            f"{max(w['miqp_seconds'] for w in proved):.3g} s." if proved else "")
    loops = []
    for problem in LOOP_SEARCHES:
        rs = [r for r in s["loops"] if r["problem"] == problem]
        if rs:
            loops.append(f"{problem} ({rs[0]['windows']} windows): " + ", ".join(
                f"{r['search']} {r['window_optimal']:.0%} windows optimal, cost {r['cost_mean']:.7g}, "
                f"{r['work_per_window']:.3g} {r['work_unit']}/window" for r in rs))
    return ("Work to the optimum with 99 % probability, fitted work ∝ N^k (N = 2ⁿ; queries, spin updates or "
            f"lookups, nodes: different units): {'; '.join(parts)}.{scip}"
            + (f" Closed loops: {'; '.join(loops)}." if loops else ""))


# --- table and figure ------------------------------------------------------------------------------

def _label(solver: str) -> str:
    return SOLVER_NAMES[solver]


def _ratio(w: dict):
    """Annealing's median work over GroverMin's (``≥`` from annealing's lower bound without a hit)."""
    if not _finite(w["grover_work"]):
        return None
    if _finite(w["anneal_work"]):
        return w["anneal_work"] / w["grover_work"]
    return f"≥ {w['anneal_work_floor'] / w['grover_work']:.3g}"


def _shown(value):
    """A table entry: ``∞`` for a solver that ran and missed, ``–`` (``None``) for one that did not run."""
    return "∞" if value is not None and math.isinf(value) else value


def _table(s: dict) -> str:
    out = [f"Units: GroverMin oracle queries; annealing spin updates (QUBO, `reads·sweeps·n`) or cost lookups "
           f"(table); SCIP branch-and-bound nodes; exhaustive 2ⁿ cost evaluations. Caveat: {s['caveat']}. Work is to "
           f"find the exhaustive optimum with probability ≥ {s['p_target']:.0%} (GroverMin: the quantile over its "
           "seeds, cold start; annealing: the 95 % Wilson bound of a main run at the pilot's best schedule; SCIP: "
           "a proven optimum). GroverMin's seconds are the JAX simulation's per run, not a device's: the wall-time "
           "winner is among the classical solvers.", ""]
    if s["grover_skipped_bits"]:
        out += [f"GroverMin not run at n = {', '.join(map(str, s['grover_skipped_bits']))}: its analytic engine "
                "holds a table of 2ⁿ costs per run (2 GiB at 28 bits) and takes seconds to minutes a run there, so its "
                "seeds do not fit the study's 20 minutes; annealing, SCIP and the streamed exhaustive pass only.", ""]
    large = sorted({w["n"] for w in s["windows"] if w["grover_seeds"] and w["grover_seeds"] < GROVER_SEEDS})
    if large and not s.get("quick"):
        out += [f"GroverMin at n = {', '.join(map(str, large))}: {GROVER_LARGE_SEEDS} seeds (1-3 s a run on this "
                f"machine), not {GROVER_SEEDS}; its 99 % quantile is then their largest.", ""]
    out += ["## Where each solver wins (medians over the instances of each n)", "",
            markdown_table(["family", "n", "inst.", "GroverMin queries", "annealing work", "annealing hit",
                            "annealing ÷ GroverMin",
                            "SCIP nodes", "exhaustive evals", "least work", "annealing s", "SCIP s", "exhaustive s",
                            "least wall time", "GroverMin sim. s/run", "annealing schedules"],
                           [[w["family"], w["n"], w["instances"], _shown(w["grover_work"]),
                             _shown(w["anneal_work"]) if _finite(w["anneal_work"]) else f"≥ {w['anneal_work_floor']:.4g}",
                             f"{w['anneal_solved']}/{w['instances']}", _ratio(w), _shown(w["miqp_work"]),
                             w["exhaustive_work"],
                             _label(w["least_work"]) if w["least_work"] else None, _shown(w["anneal_seconds"]),
                             _shown(w["miqp_seconds"]), w["exhaustive_seconds"],
                             _label(w["least_seconds"]) if w["least_seconds"] else None, _shown(w["grover_seconds"]),
                             "; ".join(w["anneal_schedules"])] for w in s["wins"]]), "",
            "Medians over a row's windows; an annealing median of ∞ (a window without a hit) is shown as the median "
            "of each window's work or, without a hit, the work its zero hits bound from below. Seconds: annealing, "
            "the main run's time per read × the reads needed; SCIP, to its proof; exhaustive, one compiled pass "
            "(costs and argmin; ~1 ms of it is the call's dispatch at small n).", "",
            "## Fitted exponents: work (or seconds) ∝ N^k, least squares of log against log N", "",
            markdown_table(["family", "solver", "of", "unit", "k", "R²", "points", "left out (∞)", "n"],
                           [[f["family"], _label(f["solver"]), f["what"], f["unit"], f["exponent"], f["r2"],
                             f["points"], f["left_out"], f"{f['n'][0]}–{f['n'][1]}"] for f in s["fits"]]), "",
            "## Annealing: the schedule that won (β range × sweeps; pilot grid "
            f"{len(s['schedules'])} schedules: β ∈ {{{', '.join(BETAS)}}} × sweeps ∈ "
            f"{{{', '.join(map(str, sorted({sw for _, sw in s['schedules']})))}}})",
            "", markdown_table(["family", "schedule: windows"],
                               [[family, "; ".join(f"{k}: {v}" for k, v in counts.items())]
                                for family, counts in s["schedules_chosen"].items()])]
    if s["loops"]:
        out += ["", "## Closed loops (each search in the receding-horizon loop)", "",
                markdown_table(["problem", "search", "seeds", "cost (mean)", "= exhaustive loop", "final state (mean)",
                                "windows optimal", "windows", "work per window", "unit", "wall s (warm)",
                                "search s"],
                               [[r["problem"], r["search"], r["seeds"], f"{r['cost_mean']:.10g}", r["reaches_exhaustive"],
                                 "(" + ", ".join(f"{v:.3g}" for v in r["final_state_mean"]) + ")", r["window_optimal"],
                                 r["windows"], r["work_per_window"], r["work_unit"], r["seconds"], r["search_seconds"]]
                                for r in s["loops"]])]
    out += ["", "## Every window", "",
            markdown_table(["family", "window", "n", "optimum", "GroverMin success", "GroverMin queries",
                            "annealing work", "annealing success/read", "schedule", "SCIP status", "SCIP nodes",
                            "SCIP s", "exhaustive s"],
                           [[w["family"], w["window"], w["n"], w["optimum"], w["grover_success"], _shown(w["grover_work"]),
                             w["anneal_work"] if _finite(w["anneal_work"]) else f"> {w['anneal_work_lower']:.3g}",
                             w["anneal_success"], f"{w['anneal_beta']}, {w['anneal_sweeps']}", w["miqp_status"],
                             w["miqp_nodes"], _shown(w["miqp_seconds"]), w["exhaustive_seconds"]] for w in s["windows"]])]
    return "\n".join(out)


def _figure(s: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import _save, _subplots

    families = [f for f in FAMILIES if any(w["family"] == f for w in s["windows"])]
    fig, axes = _subplots(1, len(families), figsize=(5.5 * len(families), 4.5), squeeze=False)
    styles = {"grover": ("o", "C0"), "anneal": ("s", "C1"), "miqp": ("^", "C2"), "exhaustive": ("x", "k")}
    for ax, family in zip(axes[0], families):
        sel = [w for w in s["windows"] if w["family"] == family]
        for solver in SOLVERS:
            pts = [(2.0 ** w["n"], w[f"{solver}_work"]) for w in sel if _finite(w[f"{solver}_work"])
                   and w[f"{solver}_work"] > 0]
            if not pts:
                continue
            marker, color = styles[solver]
            fit = _exponent(s["fits"], family, solver)
            unit = "cost lookups" if (solver, family) == ("anneal", "cart pole") else UNITS[solver].split(" (")[0]
            label = f"{_label(solver)} ({unit})"
            if fit is not None and math.isfinite(fit["exponent"]):
                label += f": N^{fit['exponent']:.2f}"
                xs = np.array([min(p[0] for p in pts), max(p[0] for p in pts)])
                ax.loglog(xs, 10 ** (fit["intercept"] + fit["exponent"] * np.log10(xs)), "-", color=color, lw=1)
            ax.loglog([p[0] for p in pts], [p[1] for p in pts], marker, color=color, label=label, ms=4,
                      fillstyle="none")
        censored = [(2.0 ** w["n"], w["anneal_work_lower"]) for w in sel if not _finite(w["anneal_work"])
                    and _finite(w["anneal_work_lower"])]
        if censored:
            ax.loglog([p[0] for p in censored], [p[1] for p in censored], "^", color="C1", ms=6,
                      label="annealing: no read hit (work above)")
        ax.set_xscale("log", base=2)
        ax.set_xlabel("N = 2ⁿ strings")
        ax.set_ylabel("work to 99 % (own units)")
        ax.set_title(family)
        ax.legend(fontsize=7)
    return _save(fig, path)


STUDY = Study("classical", _grid, _evaluate, _summarize, _memory, _table, _figure, _fields, batch=10)

