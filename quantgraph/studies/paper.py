"""The paper's three experiments, run end to end into JSON-ready summaries.

* ``static_graph``: Table I (paths and costs, local path, pruned share, optimum).
* ``double_integrator``: paper config, local stage ``M = 10`` then global stage
  ``M = 6``, ``N_c = 2``, over seeds (paper Fig. 3).
* ``cart_pole``: paper config (no local stage, ``M = 5`` then 7, ``N_c = 2``) on
  eq. cart_pole as printed, over seeds (paper Fig. 4).

Where the paper's text and the authors' scripts differ (the readings: docs/paper.md), each
reading is an option: ``local_lookahead`` (``"terminal"``, the text, or
``"next-stage"``, the script), ``window_terminal`` (``True``, the text: a
window charges ``φ`` at its end; ``False``, the scripts: running costs only),
``prediction_horizon`` (the paper's ``N_p``; the double-integrator script's
window is ``N_p = N_c``), ``last_stage_terminal_weight`` (the
double-integrator script's 12th stage model carries ``P``), the cart pole's
``model`` and ``dt``, and its bits schedule.

The runners refuse, before anything is built, a ``dt`` outside ``DT_RANGE`` (a sanity range
around the paper's 0.05 and 0.1 s), a ``horizon`` outside ``1 … MAX_HORIZON`` or below the
control horizon, a ``prediction_horizon`` past the horizon, and a number of ``seeds`` whose
keys, solutions and records do not fit the memory limit (``check_seeds``), each naming the
argument.

Each ``run_*`` returns ``(summary, arrays)``: ``summary`` a dict of plain
numbers (what ``quantgraph run --json`` prints: means and one record per seed),
``arrays`` the trajectories for figures.  The summaries are
``double_integrator_summary``, ``cart_pole_summary`` and
``static_graph_summary`` (of ``graph_record``s), which the studies of the
same names build from their recorded cells.
"""

from __future__ import annotations

from typing import Callable

import jax
import numpy as np

from quantgraph._checks import check_int, check_number, format_bytes, memory_limit_bytes
from quantgraph.model.examples import cart_pole_bits, cart_pole_problem, double_integrator_problem
from quantgraph.search.gas import GasConfig
from quantgraph.graphs.dag import paper_static_graph, solve_graph
from quantgraph.search.results import RESULTS
from quantgraph.solver.batch import solve_batch
from quantgraph.solver.config import LOOP_BUDGET, QuantGraphConfig
from quantgraph.solver.local import local_stage
from quantgraph.solver.results import failed_windows

PROBLEMS = ("static-graph", "double-integrator", "cart-pole")
# Swung up: |wrap(θ_T)| < 0.05 rad and |θ̇_T| < 0.5 rad/s.
SWING_UP_ANGLE, SWING_UP_RATE = 0.05, 0.5


def wrap_angle(theta):
    """Angle in ``[−π, π)``."""
    return (np.asarray(theta) + np.pi) % (2 * np.pi) - np.pi


def swung_up(final_state) -> np.ndarray:
    """``|wrap(θ_T)| < 0.05`` rad and ``|θ̇_T| < 0.5`` rad/s, for final states ``(..., 4)``."""
    x = np.asarray(final_state)
    return (np.abs(wrap_angle(x[..., 1])) < SWING_UP_ANGLE) & (np.abs(x[..., 3]) < SWING_UP_RATE)


# A time step outside this range (seconds) is refused: the paper's are 0.05 and 0.1; far below,
# the controls barely move the state in T steps, far above, the discretisations (zero-order hold,
# the cart pole's Euler step) mean nothing, and from about 1e77 on the costs overflow.
DT_RANGE = (1e-6, 10.0)
MAX_HORIZON = 10_000         # steps T (the paper's: 12 and 60); every window is a search
KEY_BYTES = 16               # a key of the split and its gathered copy (uint32[2] each)
SEED_RECORD_BYTES = 4096     # a seed's record in a summary and its JSON (measured: 2.8 to 3.5 KiB)


def check_dt(dt) -> float:
    """``dt`` as a float in ``DT_RANGE`` (seconds), or ``ValueError`` naming ``dt``."""
    return check_number("dt", dt, *DT_RANGE)


def check_horizons(horizon, control_horizon: int, prediction_horizon=None) -> int:
    """``horizon`` (``T``) as an int in ``control_horizon … MAX_HORIZON``, and a
    ``prediction_horizon`` (``N_p``, ``None``: to ``T``) of at most ``T``."""
    horizon = check_int("horizon", horizon, 1, MAX_HORIZON)
    if horizon < control_horizon:
        raise ValueError(f"horizon must be at least the control horizon N_c={control_horizon} (a window plans "
                         f"N_c steps), got {horizon}")
    if prediction_horizon is not None and check_int("prediction_horizon", prediction_horizon, 1) > horizon:
        raise ValueError(f"prediction_horizon (N_p) must be at most the horizon T={horizon} (a window ends at "
                         f"min(t + N_p, T)), got {prediction_horizon}")
    return horizon


def solution_bytes(problem, config) -> int:
    """Bytes of one seed's ``Solution`` (the output part of ``solver.batch.batch_bytes``)."""
    n_windows = len(config.window.starts(problem.horizon))
    n_x, n_u, T = problem.n_states, problem.n_inputs, problem.horizon
    return 8 * (2 * (T + 1) * n_x + 2 * T * (n_u + 2) + n_windows * (10 + config.control_horizon * n_u))


def check_seeds(seeds, problem=None, config=None) -> int:
    """``seeds`` as an int ``>= 1`` whose keys, records and (with ``problem`` and ``config``)
    solutions, twice (on the device and as numpy arrays), fit the memory limit; refused before
    anything is allocated, with the estimate and the largest count that fits."""
    seeds = check_int("seeds", seeds, 1)
    per_seed = KEY_BYTES + SEED_RECORD_BYTES + (0 if problem is None else 2 * solution_bytes(problem, config))
    limit = memory_limit_bytes()
    if seeds * per_seed > limit:
        raise ValueError(f"seeds={seeds} needs about {format_bytes(seeds * per_seed)} ({per_seed} bytes a seed: its "
                         f"key, solution and record), more than the limit of {format_bytes(limit)} (half the RAM, "
                         f"or QUANTGRAPH_MAX_BYTES); at most {limit // per_seed} seeds fit")
    return seeds


def paper_keys(indices) -> jax.Array:
    """The paper runs' keys ``indices`` of ``jax.random.split(jax.random.key(2025), n)``
    (key ``i`` is the same for every ``n > i``: JAX's partitionable threefry).  The split
    allocates ``max(indices) + 1`` keys: refused before it when they do not fit the memory limit."""
    indices = np.asarray(indices, dtype=np.int64)
    if indices.size and indices.min() < 0:
        raise ValueError(f"paper_keys takes seed indices >= 0, got {int(indices.min())}")
    n = int(indices.max(initial=-1)) + 1
    limit = memory_limit_bytes()
    if n * KEY_BYTES > limit:
        raise ValueError(f"paper_keys: seed index {n - 1} needs a split of {n} keys ({format_bytes(n * KEY_BYTES)}), "
                         f"more than the limit of {format_bytes(limit)} (half the RAM, or QUANTGRAPH_MAX_BYTES)")
    return jax.random.split(jax.random.key(2025), n)[indices]


def solve_seeds(problem, config, seeds: int, progress: Callable | None = None, search: str = "gas",
                keys=None):
    """``solve_batch`` over ``seeds`` keys (one compiled program), as numpy arrays; ``seeds``
    is checked against the memory limit first (``check_seeds``)."""
    seeds = check_seeds(seeds, problem, config)
    keys = paper_keys(range(seeds)) if keys is None else keys
    sol = jax.device_get(solve_batch(problem, keys, config, search))
    if progress:
        for _ in range(seeds):
            progress()
    return sol


def seed_records(sol, cart_pole: bool = False) -> list[dict]:
    """One plain record per seed of a batched ``Solution``: final state, cost, queries,
    window-optimal fraction, feasibility (and ``wrap(θ_T)``, ``swung_up`` for the cart pole)."""
    out = []
    for i in range(np.shape(sol.cost)[0]):
        final = np.asarray(sol.xs[i, -1])
        rec = {"final_state": final.tolist(), "cost": float(sol.cost[i]),
               "queries": int(np.sum(sol.queries[i])),
               "window_optimal_fraction": float(np.mean(sol.window_optimal[i])),
               "feasible": bool(sol.feasible[i]), "window_status": status_counts(sol.status[i])}
        if cart_pole:
            rec["final_angle_wrapped"] = float(wrap_angle(final[1]))
            rec["swung_up"] = bool(swung_up(final))
        if sol.local is not None:
            rec["local_final_state"] = np.asarray(sol.local.xs[i, -1]).tolist()
            rec["local_cost"] = float(sol.local.cost[i])
            rec["local_queries"] = int(np.sum(sol.local.queries[i]))
        out.append(rec)
    return out


def status_counts(status) -> dict[str, int]:
    """``{RESULTS name: windows}`` of the codes in ``status`` (names that occur only)."""
    codes, counts = np.unique(np.asarray(status), return_counts=True)
    return {RESULTS(int(c)).name: int(n) for c, n in zip(codes, counts)}


def _closed_loop_summary(name, sol, seeds, config, extra=None, cart_pole=False) -> dict:
    final = np.asarray(sol.xs[:, -1])
    summary = {
        "problem": name, "seeds": seeds, "policy": getattr(config.policy, "name", str(config.policy)),
        "prediction_horizon": config.prediction_horizon, "window_terminal": config.window_terminal,
        "cost_mean": float(np.mean(sol.cost)), "cost_std": float(np.std(sol.cost)),
        "final_state_mean": final.mean(axis=0).tolist(), "final_state_std": final.std(axis=0).tolist(),
        "queries_mean": float(np.mean(np.sum(sol.queries, axis=1))),
        "queries_per_window_mean": float(np.mean(sol.queries)),
        "window_optimal_fraction": float(np.mean(sol.window_optimal)),
        "fallback_fraction": float(np.mean(sol.fallback)),
        "feasible_fraction": float(np.mean(sol.feasible)),
        "window_status": status_counts(sol.status),
        "engine": config.gas.search_engine.name,
        # (a study's records rebuilt from its results file carry no streamed flags: null)
        "streamed_windows": None if getattr(sol, "streamed", None) is None else int(np.sum(sol.streamed)),
        "failed_windows": int(np.sum(failed_windows(sol.status, config.gas.stop))),
    }
    summary.update(extra or {})
    summary["per_seed"] = seed_records(sol, cart_pole)
    return summary


def double_integrator_setup(dt: float = 0.1, horizon: int = 12, policy: str = "shifted", gas=GasConfig(),
                            prediction_horizon=None, local_lookahead: str = "terminal",
                            window_terminal: bool = True, last_stage_terminal_weight: bool = False,
                            global_bits: int = 6, time_budget=LOOP_BUDGET):
    """The paper's double-integrator problem and solver config (docs/paper.md), with the readings
    (``global_bits``: the global stage's ``M``, the paper's 6; windows of ``2·M`` bits;
    ``time_budget``: ``QuantGraphConfig.time_budget``, seconds the closed loops may be expected to take)."""
    dt, horizon = check_dt(dt), check_horizons(horizon, 2, prediction_horizon)
    problem = double_integrator_problem(dt=dt, horizon=horizon,
                                        last_stage_terminal_weight=last_stage_terminal_weight)
    config = QuantGraphConfig(local_bits=10, global_bits=global_bits, control_horizon=2, policy=policy, gas=gas,
                              prediction_horizon=prediction_horizon, local_lookahead=local_lookahead,
                              window_terminal=window_terminal, time_budget=time_budget)
    return problem, config


def run_double_integrator(seeds: int = 10, policy: str = "shifted", progress=None, gas=GasConfig(),
                          prediction_horizon=None, local_lookahead: str = "terminal", window_terminal: bool = True,
                          dt: float = 0.1, horizon: int = 12, last_stage_terminal_weight: bool = False,
                          global_bits: int = 6, time_budget=LOOP_BUDGET):
    """Paper config (docs/paper.md) over ``seeds`` keys: summary and LS/GS trajectories."""
    check_int("seeds", seeds, 1)
    problem, config = double_integrator_setup(dt, horizon, policy, gas, prediction_horizon, local_lookahead,
                                              window_terminal, last_stage_terminal_weight, global_bits, time_budget)
    sol = solve_seeds(problem, config, seeds, progress)
    summary = double_integrator_summary(sol, config, dt=dt, horizon=horizon, local_lookahead=local_lookahead,
                                        last_stage_terminal_weight=last_stage_terminal_weight)
    arrays = {"LS": (sol.local.xs, sol.local.us), "GS": (sol.xs, sol.us)}
    return summary, arrays


def run_double_integrator_both_readings(seeds: int = 10, progress=None, **options):
    """``run_double_integrator`` under the text's local stage (terminal P), and the local stage
    again under the script's reading (``local_lookahead="next-stage"``, Fig. 3's curve) from the
    same keys, so one figure shows both: the summary gains ``script_local_final_state_mean`` and
    ``script_local_cost_mean``; the arrays, ``"LS, the script's reading (next-stage)"`` beside the text's LS and the GS.  ``options``: those of
    ``run_double_integrator`` but ``local_lookahead``."""
    if "local_lookahead" in options:
        raise ValueError("run_double_integrator_both_readings runs both local-stage readings; local_lookahead "
                         "is not an option of it")
    summary, arrays = run_double_integrator(seeds, progress=progress, **options)
    problem, config = double_integrator_setup(**options, local_lookahead="next-stage")
    # solve's local stage draws from the first half of each seed's key (solver.receding)
    local = [jax.device_get(local_stage(problem, jax.random.split(key)[0], config))
             for key in paper_keys(range(seeds))]
    xs, us = np.stack([r.xs for r in local]), np.stack([r.us for r in local])
    summary["script_local_final_state_mean"] = xs[:, -1].mean(axis=0).tolist()
    summary["script_local_cost_mean"] = float(np.mean([r.cost for r in local]))
    labelled = {"LS, the text's reading (terminal P)": arrays["LS"], "LS, the script's reading (next-stage)": (xs, us),
                "GS": arrays["GS"]}
    return summary, labelled


def double_integrator_summary(sol, config, dt: float = 0.1, horizon: int = 12, local_lookahead: str = "terminal",
                              last_stage_terminal_weight: bool = False) -> dict:
    """``run_double_integrator``'s summary of a batched ``Solution`` solved under ``config`` (or any
    record with the fields ``cart_pole_summary`` reads, as numpy arrays, and ``local`` one with
    ``xs``, ``cost`` and ``queries``: ``common.stacked``)."""
    final = np.asarray(sol.xs[:, -1, 0])
    return _closed_loop_summary("double-integrator", sol, int(np.shape(sol.cost)[0]), config, {
        "dt": dt, "horizon": horizon, "local_lookahead": local_lookahead,
        "last_stage_terminal_weight": last_stage_terminal_weight,
        "local_cost_mean": float(np.mean(sol.local.cost)), "local_cost_std": float(np.std(sol.local.cost)),
        "local_final_state_mean": np.asarray(sol.local.xs[:, -1]).mean(axis=0).tolist(),
        "local_queries_mean": float(np.mean(np.sum(sol.local.queries, axis=1))),
        "final_position_error_mean": float(np.mean(np.abs(final - 1.0))),
        "final_position_error_std": float(np.std(np.abs(final - 1.0))),
        "global_le_local_all_seeds": bool(np.all(sol.cost <= sol.local.cost)),
    })


CART_POLE_PAPER = dict(horizon=60, dt=0.05, control_horizon=2, coarse=5, fine=7)
CART_POLE_STATE_NAMES = ("q [m]", "θ [rad]", "q̇ [m/s]", "θ̇ [rad/s]")
# The figure's time axis: ≈ 6 s with control steps of 0.1 s (docs/paper.md).
CART_POLE_FIGURE_DT = 0.1


def cart_pole_setup(horizon=CART_POLE_PAPER["horizon"], dt=CART_POLE_PAPER["dt"],
                    control_horizon=CART_POLE_PAPER["control_horizon"], coarse=CART_POLE_PAPER["coarse"],
                    fine=CART_POLE_PAPER["fine"], policy: str = "shifted", gas=GasConfig(), prediction_horizon=None,
                    window_terminal: bool = True, model: str = "paper", local_lookahead: str = "terminal",
                    time_budget=LOOP_BUDGET):
    """The paper's cart-pole problem and solver config (docs/paper.md; no local stage)."""
    control_horizon = check_int("control_horizon", control_horizon, 1)
    dt, horizon = check_dt(dt), check_horizons(horizon, control_horizon, prediction_horizon)
    problem = cart_pole_problem(horizon=horizon, dt=dt, bits=fine, model=model)
    config = QuantGraphConfig(global_bits=cart_pole_bits(horizon, control_horizon, coarse, fine),
                              control_horizon=control_horizon, policy=policy, gas=gas,
                              prediction_horizon=prediction_horizon, window_terminal=window_terminal,
                              local_lookahead=local_lookahead, time_budget=time_budget)
    return problem, config


def run_cart_pole(seeds: int = 10, policy: str = "shifted", progress=None, gas=GasConfig(),
                  horizon=CART_POLE_PAPER["horizon"], dt=CART_POLE_PAPER["dt"],
                  control_horizon=CART_POLE_PAPER["control_horizon"], coarse=CART_POLE_PAPER["coarse"],
                  fine=CART_POLE_PAPER["fine"], prediction_horizon=None, window_terminal: bool = True,
                  model: str = "paper", local_lookahead: str = "terminal", time_budget=LOOP_BUDGET):
    """Cart-pole swing-up over ``seeds`` keys (no local stage); ``prediction_horizon``
    ``None`` is the paper's window to ``T``."""
    check_int("seeds", seeds, 1)
    problem, config = cart_pole_setup(horizon, dt, control_horizon, coarse, fine, policy, gas, prediction_horizon,
                                      window_terminal, model, local_lookahead, time_budget)
    sol = solve_seeds(problem, config, seeds, progress)
    summary = cart_pole_summary(sol, config, model=model, horizon=horizon, dt=dt, control_horizon=control_horizon,
                                coarse=coarse, fine=fine)
    return summary, {"GS": (sol.xs, sol.us)}


def cart_pole_summary(sol, config, model: str, horizon: int, dt: float, control_horizon: int, coarse: int,
                      fine: int) -> dict:
    """``run_cart_pole``'s summary of a batched ``Solution`` (or any record with its fields as
    numpy arrays: ``xs``, ``us``, ``cost``, ``feasible`` and per window ``queries``,
    ``window_optimal``, ``fallback``, ``status``; ``local`` ``None``) solved under ``config``."""
    final = np.asarray(sol.xs[:, -1])
    return _closed_loop_summary("cart-pole", sol, int(np.shape(sol.cost)[0]), config, {
        "model": model, "horizon": horizon, "dt": dt, "control_horizon": control_horizon, "bits": [coarse, fine],
        "local_stage": False,
        "final_angle_wrapped_mean": float(np.mean(wrap_angle(final[:, 1]))),
        "final_angle_wrapped_abs_max": float(np.max(np.abs(wrap_angle(final[:, 1])))),
        "final_rate_abs_max": float(np.max(np.abs(final[:, 3]))),
        "swung_up_fraction": float(np.mean(swung_up(final))),
    }, cart_pole=True)


def run_static_graph(seeds: int = 10, progress=None, gas=GasConfig()):
    """Table I over ``seeds`` keys: paths, local stage, pruned share, best path."""
    seeds = check_seeds(seeds)
    graph = paper_static_graph()
    records = []
    for k in paper_keys(range(seeds)):
        records.append(graph_record(solve_graph(graph, "a", "h", k, gas=gas, encoding="per-step")))
        if progress:
            progress()
    return static_graph_summary(records), {}


def graph_record(sol) -> dict:
    """A ``GraphSolution`` as plain values: paths joined by ``-`` (``paths``: ``[{"path", "cost"}]``)."""
    return {"path": "-".join(sol.path), "cost": float(sol.cost), "local_path": "-".join(sol.local_path),
            "local_cost": float(sol.local_cost), "pruned_fraction": float(sol.pruned_fraction),
            "queries": int(sol.queries), "local_queries": int(sol.local_queries), "optimal": bool(sol.optimal),
            "paths": [{"path": "-".join(p), "cost": float(c)} for p, c in sol.paths]}


def static_graph_summary(records: list[dict]) -> dict:
    """``run_static_graph``'s summary of one ``graph_record`` per seed: the paths, local stage and
    pruned share of the first seed's, the best path and the means over all."""
    first = records[0]
    costs = [r["cost"] for r in records]
    return {
        "problem": "static-graph", "seeds": len(records), "paths": first["paths"],
        "local_path": first["local_path"], "local_cost": first["local_cost"],
        "pruned_fraction": first["pruned_fraction"],
        "best_path": min(records, key=lambda r: r["cost"])["path"], "best_cost": float(min(costs)),
        "cost_mean": float(np.mean(costs)), "cost_std": float(np.std(costs)),
        "optimal_fraction": float(np.mean([r["optimal"] for r in records])),
        "queries_mean": float(np.mean([r["queries"] for r in records])),
        "local_queries_mean": float(np.mean([r["local_queries"] for r in records])),
    }


# --- verdicts: what a run reproduced of the paper --------------------------------------------------

FIG3_LOCAL_Q = 0.87      # Fig. 3: the local stage's final position (the script's reading reaches it)
FIG3_TARGET = (1.0, 0.0)  # Fig. 3: the global stage's final state
VERDICT_TOLERANCE = 0.02  # |ours − paper| on a final position or velocity that counts as a match


def paper_verdicts(summary: dict) -> list[dict]:
    """What a ``quantgraph run`` summary reproduced of the paper: one row per claim its problem
    makes, ``{"figure", "paper", "ours", "match"}`` (strings and a bool), the reading used named in
    ``ours``.  Table I: the optimal path and cost, and the local threshold pruning 60 % of the paths;
    Fig. 3: the local stage's ``q_T ≈ 0.87`` and the global stage's ``(1, 0)``, each within
    ``VERDICT_TOLERANCE``; Fig. 4: every seed swung up (``swung_up``) at each step ``dt`` run."""
    problem = summary.get("problem")
    if problem == "static-graph":
        return [
            {"figure": "Table I, optimum", "paper": "a-d-e-f-g-h, cost 18",
             "ours": f"{summary['best_path']}, cost {summary['best_cost']:g} "
                     f"(found by {summary['optimal_fraction']:.0%} of seeds)",
             "match": summary["best_path"] == "a-d-e-f-g-h" and summary["best_cost"] == 18.0},
            {"figure": "Table I, local threshold", "paper": "prunes 3 of 5 paths (60 %)",
             "ours": f"τ₀ = {summary['local_cost']:g} prunes {summary['pruned_fraction']:.0%}",
             "match": summary["pruned_fraction"] == 0.6}]
    if problem == "double-integrator":
        reading = "the script's (next-stage)" if summary.get("local_lookahead") == "next-stage" else "the text's (terminal P)"
        local_q = summary["local_final_state_mean"][0]
        final = summary["final_state_mean"]
        window = "the text's window" if summary.get("window_terminal", True) else "the scripts' window"
        rows = [
            {"figure": "Fig. 3, local stage", "paper": f"q_T ≈ {FIG3_LOCAL_Q}",
             "ours": f"q_T = {local_q:.3f} under {reading} local stage"
                     + ("" if summary.get("local_lookahead") == "next-stage" else
                        "; --local-lookahead next-stage is the script's, Fig. 3's curve"),
             "match": abs(local_q - FIG3_LOCAL_Q) < VERDICT_TOLERANCE}]
        if "script_local_final_state_mean" in summary:
            script_q = summary["script_local_final_state_mean"][0]
            rows[0]["ours"] = f"q_T = {local_q:.3f} under the text's (terminal P) local stage"
            rows.append({"figure": "Fig. 3, local stage", "paper": f"q_T ≈ {FIG3_LOCAL_Q}",
                         "ours": f"q_T = {script_q:.3f} under the script's (next-stage) local stage",
                         "match": abs(script_q - FIG3_LOCAL_Q) < VERDICT_TOLERANCE})
        return rows + [
            {"figure": "Fig. 3, global stage", "paper": "reaches (1, 0)",
             "ours": f"({final[0]:.3f}, {final[1]:.3f}) with {window}",
             "match": all(abs(a - b) < VERDICT_TOLERANCE for a, b in zip(final, FIG3_TARGET))}]
    if problem == "cart-pole":
        runs = summary.get("runs", [summary])
        return [{"figure": f"Fig. 4, swing-up at dt = {run['dt']}", "paper": "upright at the end",
                 "ours": f"swung up in {run['swung_up_fraction']:.0%} of {run['seeds']} seeds "
                         f"(model {run['model']}, window {'text' if run.get('window_terminal', True) else 'script'})",
                 "match": run["swung_up_fraction"] == 1.0} for run in runs]
    raise ValueError(f"no paper verdicts for problem {problem!r}")


def verdict_lines(summary: dict) -> list[str]:
    """``paper_verdicts`` as lines for the terminal."""
    return [f"{'match' if row['match'] else 'NO MATCH'}: {row['figure']}: paper {row['paper']}; ours {row['ours']}"
            for row in paper_verdicts(summary)]


RUN_JSON_KEYS = {
    # every problem
    "problem": "static-graph, double-integrator or cart-pole",
    "seeds": "the number of seeds (PRNG keys 0 … seeds − 1)",
    "cost_mean": "the closed loop's true cost (the path's, for the graph), mean over seeds",
    "cost_std": "its standard deviation over seeds",
    "queries_mean": "GroverMin's oracle queries per seed, all windows (global stage), mean",
    "paper_verdicts": "rows {figure, paper, ours, match}: what the run reproduced of the paper (paper_verdicts)",
    "per_seed": "one record per seed (PER_SEED_JSON_KEYS)",
    "figure": "the figure's path, with --out",
    "wall_seconds": "the run's wall time in seconds (without starting Python and importing the package)",
    "compile_seconds": "the part of it JAX spent tracing, lowering and compiling (or loading compiled programs)",
    "compilation_cache": "the persistent compilation cache's folder, or null when it is off (QUANTGRAPH_CACHE_DIR)",
    # the static graph
    "paths": "every source → target path of Table I with its cost, rows {path, cost}",
    "local_path": "the greedy local stage's path", "local_cost": "its cost τ₀, the global stage's threshold",
    "pruned_fraction": "the fraction of paths costing more than τ₀ (the paper: 60 %)",
    "best_path": "the cheapest path any seed found", "best_cost": "its cost",
    "optimal_fraction": "the fraction of seeds that found the optimum",
    "local_queries_mean": "the local stage's oracle queries per seed, mean",
    # the closed loops
    "policy": "the threshold policy: shifted, paper or cold",
    "prediction_horizon": "the paper's N_p (null: every window predicts to T)",
    "window_terminal": "whether a window charges the terminal cost (the text: true; the scripts: false)",
    "final_state_mean": "x_T, mean over seeds", "final_state_std": "its standard deviation over seeds",
    "queries_per_window_mean": "oracle queries per window, mean over seeds and windows",
    "window_optimal_fraction": "the fraction of windows whose chosen string is the window's exact optimum",
    "fallback_fraction": "the fraction of windows where nothing beat the start threshold, so the incumbent "
                         "(policy shifted) or the best measured string (paper) was kept",
    "feasible_fraction": "the fraction of seeds whose closed loop is finite and stays in the state box",
    "window_status": "windows per result code (search.results.RESULTS: successful, budget_spent, ...)",
    "engine": "GroverMin's engine", "streamed_windows": "windows whose costs were streamed from their QUBO",
    "failed_windows": "windows whose search did not succeed (a spent budget counts unless stop='budget')",
    "dt": "the control step", "horizon": "T",
    # the double integrator
    "local_lookahead": "the local stage's reading: terminal (the text) or next-stage (the script)",
    "last_stage_terminal_weight": "whether the last stage carries P as its state weight (the script)",
    "local_cost_mean": "the local stage's true cost, mean", "local_cost_std": "its standard deviation",
    "local_final_state_mean": "the local stage's x_T, mean (Fig. 3's LS: q_T ≈ 0.87)",
    "script_local_final_state_mean": "quantgraph demo: the local stage's x_T under the script's reading (next-stage)",
    "script_local_cost_mean": "quantgraph demo: that local stage's true cost, mean",
    "final_position_error_mean": "|q_T − 1|, mean over seeds", "final_position_error_std": "its standard deviation",
    "global_le_local_all_seeds": "whether the global stage's cost is at most the local stage's in every seed",
    # the cart pole
    "model": "the cart-pole equations: paper (eq. cart_pole as printed), point-mass or rod",
    "control_horizon": "N_c", "bits": "M per window: [coarse, fine] (the paper's 5 then 7)",
    "local_stage": "whether a local stage ran (the cart pole's paper configuration has none)",
    "final_angle_wrapped_mean": "wrap(θ_T) into (−π, π], mean", "final_angle_wrapped_abs_max": "its largest |·|",
    "final_rate_abs_max": "the largest |θ̇_T| over seeds",
    "swung_up_fraction": "the fraction of seeds with |wrap(θ_T)| < 0.05 rad and |θ̇_T| < 0.5 rad/s",
    "runs": "without --dt, one summary per step: the script file's dt = 0.05 and the figure's 0.1",
    "swung_up_fraction_by_dt": "swung_up_fraction of each run, by dt",
}
"""What each key of ``quantgraph run --json`` means (``tests/test_cli.py`` checks every key is here)."""

PER_SEED_JSON_KEYS = {
    "cost": "the seed's true closed-loop cost", "queries": "its oracle queries, every window",
    "final_state": "its x_T", "window_optimal_fraction": "its fraction of windows at their optimum",
    "feasible": "its closed loop is finite and in the box", "window_status": "its windows per result code",
    "local_cost": "its local stage's cost", "local_final_state": "its local stage's x_T",
    "local_queries": "its local stage's queries", "final_angle_wrapped": "wrap(θ_T)",
    "swung_up": "|wrap(θ_T)| < 0.05 and |θ̇_T| < 0.5",
}
"""What each key of a ``per_seed`` record of ``quantgraph run --json`` means."""


def undocumented_json_keys(report: dict) -> set[str]:
    """The keys of a ``quantgraph run --json`` report (its runs and per-seed records included) that
    ``RUN_JSON_KEYS`` / ``PER_SEED_JSON_KEYS`` do not describe."""
    missing = set(report) - set(RUN_JSON_KEYS)
    for run in report.get("runs", [report]):
        missing |= set(run) - set(RUN_JSON_KEYS)
        for seed in run.get("per_seed", []):
            missing |= set(seed) - set(PER_SEED_JSON_KEYS)
    return missing
