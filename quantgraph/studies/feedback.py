"""Study ``feedback``: does the receding-horizon loop correct what goes wrong, as the paper claims?

Three parts, each a grid of configurations × seeds, every closed loop a ``solve_batch`` with a
plant and noise (``solver.feedback``; zero covariances where a part has none, which is bit for bit
the loop without them):

(a) ``search``: search errors on purpose.  The paper's double integrator (local stage ``M = 10``,
    global ``M = 6``, ``N_c = 2``) and cart pole (eq. cart_pole, ``M = 5/7``, ``N_c = 2``, at
    ``dt = 0.1``: the paper's setting that swings up, the ``fidelity`` study) under GroverMin with a
    starved query budget (``GasConfig(max_queries=…)``) or depolarizing fidelity ``f < 1``.  Each
    seed's closed loop is compared with its *open-loop* twin: the same searches (same keys, same
    policy) planned from the states of the exhaustive (miss-free) loop, so that no window sees the
    misses before it, and the inputs applied without feedback.  Feedback repairs misses by
    ``1 − (J_closed − J*)/(J_open − J*)`` (``J*``: the exhaustive loop's cost).
(b) ``plant``: the cart pole planned on the nominal eq. cart_pole and run on plants with ±20 % pole
    mass, ±20 % pole length, and on the point-mass model: the swing-up rate over seeds.
(c) ``noise``: process noise (added to the plant's state every step) and sensor noise (added to
    the state every window plans from), isotropic, ``σ`` at three levels, on both systems, against
    the noise-free loop: final state, cost, swing-up rate.  On the double integrator also against
    the CasADi reference re-planned in closed loop (part ``reference``:
    ``references.continuous.receding_horizon_closed_loop``, continuous inputs, IPOPT's windows)
    under the same draws as the quantgraph loop of the same seed (``loop_noise`` of its key), and
    noise-free (one cell, ``kind = "none"``: ``receding_horizon_optimum``'s loop, the precision
    study's reference).  The cart pole has none: its CasADi receding loop from zero input takes
    about 30 s a loop here and, noise-free, ends in a local optimum that does not swing up
    (θ_T ≈ 0.71 rad).

Swung up: ``|wrap(θ_T)| < 0.05`` rad and ``|θ̇_T| < 0.5`` rad/s (``paper.swung_up``); the double
integrator's final error is ``|x_T − (1, 0)|``.  ``NAME.md`` holds a verdict per feedback claim of
the paper, in numbers, and the tables; the quick variant runs small problems (3 bits a control,
short horizons) for the tests.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from functools import partial
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import memory_limit_bytes
from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
from quantgraph.model.problem import trajectory_cost
from quantgraph.model.systems import cart_pole, rollout
from quantgraph.search.gas import GasConfig
from quantgraph.solver.batch import solve_batch
from quantgraph.solver.config import QuantGraphConfig
from quantgraph.solver.local import local_stage_traced
from quantgraph.solver.receding import _segments, loop_noise, solve, window_choice
from quantgraph.solver.results import excess_costs
from quantgraph.studies.common import Study, markdown_table, seed_keys, window_bytes
from quantgraph.studies.paper import cart_pole_setup, double_integrator_setup, swung_up, wrap_angle

SYSTEMS = ("double-integrator", "cart-pole")
CART_POLE_DT = 0.1      # the paper's cart-pole setting that swings up (fidelity study); 0.05 does not
# (label, max_queries (None: Dürr–Høyer's budget), fidelity f)
MISSES = {"double-integrator": [("ideal", None, 1.0), ("budget 200", 200, 1.0), ("budget 50", 50, 1.0),
                                ("budget 12", 12, 1.0), ("f = 0.99", None, 0.99), ("f = 0.9", None, 0.9)],
          "cart-pole": [("ideal", None, 1.0), ("budget 50", 50, 1.0), ("budget 12", 12, 1.0), ("f = 0.9", None, 0.9)]}
QUICK_MISSES = [("f = 0.5", None, 0.5)]
# (label, pole-mass factor, length factor, model)
PLANTS = [("nominal", 1.0, 1.0, "paper"), ("pole mass +20 %", 1.2, 1.0, "paper"),
          ("pole mass −20 %", 0.8, 1.0, "paper"),
          ("length +20 %", 1.0, 1.2, "paper"), ("length −20 %", 1.0, 0.8, "paper"),
          ("point-mass model", 1.0, 1.0, "point-mass")]
QUICK_PLANTS = PLANTS[:2]
NOISE_LEVELS = (0.001, 0.01, 0.05)   # σ of each state component (isotropic)
SEEDS = {"double-integrator": 10, "cart-pole": 8}
QUICK_SEEDS = 2


def _grid(quick: bool) -> list[dict]:
    return _quick_grid() if quick else _full_grid()


def _quick_grid() -> list[dict]:
    """Small problems, two seeds: the double integrator's search errors (f = 0.5) and sensor noise,
    the cart pole's heavier pole: every part, for the tests.  Every closed loop of the quick variant
    runs under its one miss model (``_gas``), so that each system compiles one closed loop."""
    seeds, system = range(QUICK_SEEDS), "double-integrator"
    cells = [{"part": "search", "system": system, "quick": True, "miss": label, "max_queries": budget,
              "fidelity": fidelity, "seed": s} for label, budget, fidelity in QUICK_MISSES for s in seeds]
    cells += [{"part": "noise", "system": system, "quick": True, "kind": "sensor", "level": NOISE_LEVELS[1], "seed": s}
              for s in seeds]
    cells += [{"part": "plant", "system": "cart-pole", "quick": True, "plant": label, "pole_mass_factor": mass,
               "length_factor": length, "model": model, "seed": s}
              for label, mass, length, model in QUICK_PLANTS for s in seeds]
    cells += _reference_cells(system, True, [("sensor", NOISE_LEVELS[1])], seeds)
    return cells


def _reference_cells(system: str, quick: bool, noises, seeds) -> list[dict]:
    """The CasADi closed loop's cells: noise-free (one seed: it draws nothing) and per ``(kind, level)``."""
    cells = [{"part": "reference", "system": system, "quick": quick, "kind": "none", "level": 0.0, "seed": 0}]
    return cells + [{"part": "reference", "system": system, "quick": quick, "kind": kind, "level": level, "seed": s}
                    for kind, level in noises for s in seeds]


def _full_grid() -> list[dict]:
    quick, cells = False, []
    for system in SYSTEMS:
        seeds = range(SEEDS[system])
        for label, budget, fidelity in MISSES[system]:
            cells += [{"part": "search", "system": system, "quick": quick, "miss": label, "max_queries": budget,
                       "fidelity": fidelity, "seed": s} for s in seeds]
        if system == "cart-pole":
            for label, mass, length, model in PLANTS:
                cells += [{"part": "plant", "system": system, "quick": quick, "plant": label, "pole_mass_factor": mass,
                           "length_factor": length, "model": model, "seed": s} for s in seeds]
        for kind in ("process", "sensor"):
            cells += [{"part": "noise", "system": system, "quick": quick, "kind": kind, "level": level, "seed": s}
                      for level in NOISE_LEVELS for s in seeds]
    # after every earlier cell (a resumed sweep computes only these): the CasADi closed loop where one exists
    noises = [(kind, level) for kind in ("process", "sensor") for level in NOISE_LEVELS]
    cells += _reference_cells("double-integrator", quick, noises, range(SEEDS["double-integrator"]))
    return cells


@functools.lru_cache(maxsize=None)
def _setup(system: str, quick: bool):
    """The problem and solver config of ``system`` (the paper's, or the quick variant's small one)."""
    if system == "double-integrator":
        if quick:
            return double_integrator_problem(bits=3, horizon=6), QuantGraphConfig(global_bits=3)
        return double_integrator_setup()
    if quick:
        return cart_pole_problem(horizon=10, dt=CART_POLE_DT, bits=3), QuantGraphConfig(global_bits=3)
    return cart_pole_setup(dt=CART_POLE_DT)


def _gas(config: dict) -> GasConfig:
    """The cell's miss model (the quick variant's one for its noise and plant cells)."""
    _, budget, fidelity = QUICK_MISSES[0] if config["part"] != "search" else (None, config["max_queries"],
                                                                             config["fidelity"])
    return GasConfig(max_queries=budget, fidelity=fidelity)


def _plant(config: dict, problem):
    if config["part"] != "plant":
        return problem.system
    base = cart_pole(dt=CART_POLE_DT)
    return cart_pole(dt=CART_POLE_DT, pole_mass=float(base.pole_mass) * config["pole_mass_factor"],
                     length=float(base.length) * config["length_factor"], model=config["model"])


def _noises(config: dict, n_x: int):
    """``(process, sensor)`` covariances: ``σ² I`` for the cell's kind, zeros otherwise."""
    zero = np.zeros((n_x, n_x))
    if config["part"] not in ("noise", "reference") or config["kind"] == "none":
        return zero, zero
    sigma = config["level"] ** 2 * np.eye(n_x)
    return (sigma, zero) if config["kind"] == "process" else (zero, sigma)


@functools.lru_cache(maxsize=None)
def _reference(system: str, quick: bool):
    """The exhaustive loop on the model (no local stage): its cost ``J*`` and window states, the
    nominal states the open-loop twins plan from."""
    problem, config = _setup(system, quick)
    sol = solve(problem, jax.random.key(0), dataclasses.replace(config, local_bits=None), search="exhaustive")
    return float(sol.cost), np.asarray(sol.window_states)


def open_loop_traced(problem, key, config: QuantGraphConfig, nominal: jax.Array, memory_limit: int) -> dict:
    """The open-loop twin of ``solve_traced(problem, key, config)``: the same keys, local stage and
    policy, every window ``t`` planned from ``nominal[t]`` (not from the state the earlier inputs
    led to), its first input applied (the last window's whole plan), rolled out on the model."""
    window = config.window
    horizon, n_c, n_u = problem.horizon, config.control_horizon, problem.n_inputs
    n_windows = len(window.starts(horizon))
    key_local, key_global = jax.random.split(key)
    if config.local_bits is not None:
        local = local_stage_traced(problem, key_local, config)
        carry = (problem.x0, local.cost, local.us[:n_c], jnp.bool_(True))
    else:
        carry = (problem.x0, jnp.float64(jnp.inf), jnp.zeros((n_c, n_u)), jnp.bool_(False))
    keys = jax.random.split(key_global, n_windows)
    outputs = []
    for bits, start, stop in _segments(config.bits_per_window(n_windows)):
        segment = problem.with_bits(bits)
        steps = window.longest(horizon, start)

        def body(carry, inputs, segment=segment, steps=steps):
            t, k, x = inputs
            return window_choice(segment, config, "gas", True, steps, None, memory_limit, (x, *carry[1:]), t, k)

        carry, out = jax.lax.scan(body, carry, (jnp.arange(start, stop), keys[start:stop], nominal[start:stop]))
        outputs.append(out)
    out = jax.tree.map(lambda *parts: jnp.concatenate(parts), *outputs)
    plans = out["plan"]
    us = jnp.concatenate([plans[:-1, 0], plans[-1]])
    xs = rollout(problem.system, problem.x0, us)
    return {"cost": trajectory_cost(problem, xs, us), "final": xs[-1], "excess": excess_costs(out["cost"], out["min"])}


@partial(jax.jit, static_argnums=(2, 4))
def _open_loops(problem, keys, config, nominal, memory_limit):
    return jax.vmap(lambda k: open_loop_traced(problem, k, config, nominal, memory_limit))(keys)


def _final_error(system: str, x) -> float:
    x = np.asarray(x, float)
    if system == "double-integrator":
        return float(np.hypot(x[0] - 1.0, x[1]))
    return float(abs(wrap_angle(x[1])))


def _excess_mean(excess) -> float | None:
    finite = np.asarray(excess)[np.isfinite(excess)]
    return float(finite.mean()) if finite.size else None


def reference_draws(config: dict, seed: int):
    """``(process (T, n_x), measured (W, n_x))``: the draws the quantgraph loop of ``seed`` under the
    cell's noise (``_noises``) makes (``solver.receding.loop_noise`` of its key)."""
    problem, solver_config = _setup(config["system"], config["quick"])
    n_windows = len(solver_config.window.starts(problem.horizon))
    process, sensor = _noises(config, problem.n_states)
    _, w, v = loop_noise(problem, jax.random.key(int(seed)), n_windows, None, process, sensor)
    return np.asarray(w), np.asarray(v)


def _reference_evaluate(config: dict, seeds: list) -> list[dict]:
    """The CasADi receding-horizon loop, continuous inputs, re-planned in closed loop under each
    seed's draws (``reference_draws``; none for ``kind = "none"``) on the model."""
    from quantgraph.references.continuous import receding_horizon_closed_loop
    from quantgraph.search.results import SolveError

    system = config["system"]
    problem, solver_config = _setup(system, config["quick"])
    out = []
    for seed in seeds:
        w, v = reference_draws(config, seed) if config["kind"] != "none" else (None, None)
        start = time.perf_counter()
        try:
            ref = receding_horizon_closed_loop(problem, solver_config.window, process=w, measured=v)
        except SolveError as err:
            out.append({"cost": None, "final_state": [], "final_error": None, "status": str(err),
                        "seconds": time.perf_counter() - start})
            continue
        final = ref.xs[-1]
        record = {"cost": ref.cost, "final_state": final.tolist(), "final_error": _final_error(system, final),
                  "status": ref.status, "seconds": time.perf_counter() - start}
        if system == "cart-pole":
            record["swung_up"] = bool(swung_up(final))
        out.append(record)
    return out


def _evaluate(config: dict, seeds: list) -> list[dict]:
    if config["part"] == "reference":
        return _reference_evaluate(config, seeds)
    system, quick = config["system"], config["quick"]
    problem, solver_config = _setup(system, quick)
    if config["part"] == "search" or quick:
        solver_config = dataclasses.replace(solver_config, gas=_gas(config))
    keys = seed_keys(seeds)
    process, sensor = _noises(config, problem.n_states)
    start = time.perf_counter()
    sol = jax.block_until_ready(solve_batch(problem, keys, solver_config, plant=_plant(config, problem),
                                            process_noise=process, measurement_noise=sensor))
    seconds = (time.perf_counter() - start) / len(seeds)
    reference, opened = None, None
    if config["part"] == "search":
        reference, nominal = _reference(system, quick)
        opened = jax.block_until_ready(_open_loops(problem, keys, solver_config, jnp.asarray(nominal),
                                                   memory_limit_bytes()))
    out = []
    for i in range(len(seeds)):
        excess = np.asarray(sol.window_excess[i])
        final = np.asarray(sol.xs[i, -1])
        record = {"cost": float(sol.cost[i]), "final_state": final.tolist(),
                  "final_error": _final_error(system, final), "miss_rate": float(np.mean(excess > 0)),
                  "excess_mean": _excess_mean(excess), "window_missed": (excess > 0).astype(int).tolist(),
                  "feasible": bool(sol.feasible[i]), "seconds": seconds}
        if system == "cart-pole":
            record["swung_up"] = bool(swung_up(final))
        if opened is not None:
            record["reference_cost"] = reference
            open_final, open_excess = np.asarray(opened["final"][i]), np.asarray(opened["excess"][i])
            record.update(open_cost=float(opened["cost"][i]), open_final_state=open_final.tolist(),
                          open_final_error=_final_error(system, open_final),
                          open_miss_rate=float(np.mean(open_excess > 0)))
            if system == "cart-pole":
                record["open_swung_up"] = bool(swung_up(open_final))
        out.append(record)
    return out


FIELDS = {"cost": "number", "reference_cost?": "number", "final_state": "numbers", "final_error": "number",
          "miss_rate": "number", "excess_mean": "number", "window_missed": "numbers", "feasible": "bool",
          "seconds": "number", "swung_up?": "bool", "open_cost?": "number", "open_final_state?": "numbers",
          "open_final_error?": "number", "open_miss_rate?": "number", "open_swung_up?": "bool"}
REFERENCE_FIELDS = {"cost": "number", "final_state": "numbers", "final_error": "number", "status": "text",
                    "seconds": "number", "swung_up?": "bool"}


def _fields(cell: dict) -> dict:
    return REFERENCE_FIELDS if cell["part"] == "reference" else FIELDS


def _memory(config: dict, batch: int) -> int:
    if config["part"] == "reference":   # IPOPT on one window at a time
        return 0
    problem, solver_config = _setup(config["system"], config["quick"])
    n_windows = len(solver_config.window.starts(problem.horizon))
    bits = max(solver_config.distinct_bits(n_windows)) * problem.n_inputs * solver_config.control_horizon
    return 2 * window_bytes(bits, batch)


def _mean(rows, name):
    values = [r[name] for r in rows if r.get(name) is not None]
    return float(np.mean(values)) if values else None


def _rate(rows, name):
    values = [r[name] for r in rows if r.get(name) is not None]
    return float(np.mean(values)) if values else None


def _search_rows(rows):
    out = []
    for system in SYSTEMS:
        cells = [(c, r) for c, r in rows if c["part"] == "search" and c["system"] == system]
        for miss in dict.fromkeys(c["miss"] for c, _ in cells):
            rs = [r for c, r in cells if c["miss"] == miss]
            reference = rs[0]["reference_cost"]
            closed, opened = _mean(rs, "cost"), _mean(rs, "open_cost")
            closed_excess, open_excess = closed / reference - 1, opened / reference - 1
            missed = np.asarray([r["window_missed"] for r in rs], float)
            problem, config = _setup(system, cells[0][0]["quick"])
            runs = [(bits, missed[:, start:stop]) for bits, start, stop in
                    _segments(config.bits_per_window(missed.shape[1]))]
            bits, longest = max(runs, key=lambda run: run[1].shape[1])
            half = longest.shape[1] // 2
            out.append({"system": system, "miss": miss, "seeds": len(rs), "miss_rate": _mean(rs, "miss_rate"),
                        "open_miss_rate": _mean(rs, "open_miss_rate"),
                        "miss_rate_by_bits": {str(b * problem.n_inputs * config.control_horizon): float(m.mean())
                                              for b, m in runs},
                        "equal_bits_window_bits": bits * problem.n_inputs * config.control_horizon,
                        "equal_bits_windows": longest.shape[1],
                        "miss_rate_first_half": float(longest[:, :half].mean()),
                        "miss_rate_second_half": float(longest[:, half:].mean()),
                        "reference_cost": reference, "cost": closed, "open_cost": opened,
                        "cost_excess": closed_excess, "open_cost_excess": open_excess,
                        "repaired": (1 - closed_excess / open_excess) if open_excess > 1e-12 else None,
                        "final_error": _mean(rs, "final_error"), "open_final_error": _mean(rs, "open_final_error"),
                        "swung_up": _rate(rs, "swung_up"), "open_swung_up": _rate(rs, "open_swung_up")})
    return out


def _plant_rows(rows):
    cells = [(c, r) for c, r in rows if c["part"] == "plant"]
    out = []
    for plant in dict.fromkeys(c["plant"] for c, _ in cells):
        rs = [r for c, r in cells if c["plant"] == plant]
        out.append({"plant": plant, "seeds": len(rs), "swung_up": _rate(rs, "swung_up"), "cost": _mean(rs, "cost"),
                    "final_error": _mean(rs, "final_error"), "feasible": _rate(rs, "feasible")})
    return out


def _reference_columns(rows, system, kind, level, loops: dict) -> dict:
    """The CasADi closed loop's numbers for a noise row (empty where it has no cells): its mean cost
    and final error over the seeds IPOPT solved, how many it failed, and the quantgraph loop's cost
    over it, ``J_qg/J_ref − 1`` per seed (paired: the same draws; noise-free, the one reference
    against every quantgraph seed), averaged."""
    refs = {c["seed"]: r for c, r in rows if c["part"] == "reference" and c["system"] == system
            and c["kind"] == kind and c["level"] == level}
    if not refs:
        return {}
    solved = [r for r in refs.values() if r["cost"] is not None]
    pairs = [(loops[s]["cost"], (refs[s] if kind != "none" else refs[0])["cost"]) for s in loops
             if kind == "none" or s in refs]
    ratios = [j / ref - 1 for j, ref in pairs if ref is not None]
    return {"reference_seeds": len(refs), "reference_failed": len(refs) - len(solved),
            "reference_cost": _mean(solved, "cost"), "reference_final_error": _mean(solved, "final_error"),
            "reference_swung_up": _rate(solved, "swung_up"),
            "cost_vs_reference": float(np.mean(ratios)) if ratios else None}


def _noise_rows(rows):
    out = []
    for system in SYSTEMS:
        base = [(c, r) for c, r in rows if c["part"] == "search" and c["system"] == system and c["miss"] == "ideal"]
        if base:
            rs = [r for _, r in base]
            out.append({"system": system, "kind": "none", "level": 0.0, "seeds": len(rs), "cost": _mean(rs, "cost"),
                        "final_error": _mean(rs, "final_error"), "swung_up": _rate(rs, "swung_up"),
                        "feasible": _rate(rs, "feasible"),
                        **_reference_columns(rows, system, "none", 0.0, {c["seed"]: r for c, r in base})})
        cells = [(c, r) for c, r in rows if c["part"] == "noise" and c["system"] == system]
        for kind, level in dict.fromkeys((c["kind"], c["level"]) for c, _ in cells):
            loops = {c["seed"]: r for c, r in cells if c["kind"] == kind and c["level"] == level}
            rs = list(loops.values())
            out.append({"system": system, "kind": kind, "level": level, "seeds": len(rs), "cost": _mean(rs, "cost"),
                        "final_error": _mean(rs, "final_error"), "swung_up": _rate(rs, "swung_up"),
                        "feasible": _rate(rs, "feasible"), **_reference_columns(rows, system, kind, level, loops)})
    return out


def _pct(v, digits: int = 1) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:.{digits}f} %"


def _support(held: int, cases: int) -> str:
    return "supported" if held == cases else "partly supported" if held else "not supported"


def _trend(first: float, second: float) -> str:
    """How a miss rate moved between the loop's halves, in words with both numbers."""
    word = "stays" if abs(second - first) < 0.02 else "rises" if second > first else "falls"
    return f"{word} ({first:.0%} → {second:.0%})"


def _signed(v) -> str:
    """A cost excess as a signed percentage (a GroverMin loop can end a hair below the exhaustive one)."""
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:+.1f} %"


def _verdicts(search, plants, noise) -> list[str]:
    missed = [r for r in search if r["miss"] != "ideal" and r["open_cost_excess"] > 1e-12]
    lines = []
    if missed:
        repaired = [r for r in missed if r["cost_excess"] < r["open_cost_excess"]]
        worst = max(missed, key=lambda r: r["miss_rate"])
        parts = "; ".join(f"{r['system']} {r['miss']}: {r['miss_rate']:.0%} of windows missed, cost "
                          f"{_signed(r['cost_excess'])} closed vs {_signed(r['open_cost_excess'])} open loop"
                          for r in missed)
        lines.append(f"Claim 1 (re-optimising from the current state corrects earlier errors): "
                     f"{_support(len(repaired), len(missed))}"
                     f" — the closed loop's cost excess over the exhaustive loop is below its open-loop twin's in "
                     f"{len(repaired)} of {len(missed)} miss models ({parts}); feedback repairs "
                     f"{_pct(min(r['repaired'] for r in missed), 2)} to {_pct(max(r['repaired'] for r in missed), 2)} "
                     f"of the open loop's excess ({_pct(worst['repaired'], 2)} at the highest miss rate, "
                     f"{worst['system']} {worst['miss']}). It does not make misses free: the closed loop's own "
                     f"excess reaches {_signed(max(r['cost_excess'] for r in missed))}.")
    faded = [r for r in search if r["miss"].startswith("f =")]
    if faded:
        parts = "; ".join(
            f"{r['system']} {r['miss']}: over its {r['equal_bits_windows']} windows of {r['equal_bits_window_bits']} "
            f"bits, {r['miss_rate_first_half']:.0%} missed in the first half and {r['miss_rate_second_half']:.0%} in "
            f"the second (by window width: " + ", ".join(f"{b} bits {m:.0%}" for b, m in r["miss_rate_by_bits"].items())
            + f"); closed-loop cost {_signed(r['cost_excess'])} against {_signed(r['open_cost_excess'])} open loop"
            for r in faded)
        trend = ", ".join(f"{r['system']} {r['miss']} {_trend(r['miss_rate_first_half'], r['miss_rate_second_half'])}"
                          for r in faded)
        lines.append("Claim 2 (re-initialising the register every window clears accumulated phase errors): not "
                     "testable as a device claim here, since the depolarizing model (like every engine) starts each "
                     "window's search from a fresh register by construction, so no phase error can be carried from one "
                     "window to the next; what the loop shows under f < 1 is that the miss rate is set by the window's "
                     "width, and that over windows of equal width, from the first half of the loop to the second, it "
                     f"moves as follows: {trend}; a change there comes from the windows' own cost landscapes, not from "
                     f"a carried error ({parts}).")
    if noise:
        parts = []
        for system in SYSTEMS:
            rs = [r for r in noise if r["system"] == system]
            clean = next((r for r in rs if r["kind"] == "none"), None)
            for kind in ("process", "sensor"):
                levels = [r for r in rs if r["kind"] == kind]
                if not levels:
                    continue
                what = ("final error " + ", ".join(f"{r['final_error']:.2g}" for r in levels) if system ==
                        "double-integrator" else "swung up " + ", ".join(_pct(r["swung_up"], 0) for r in levels))
                parts.append(f"{system}, {kind} noise σ = " + ", ".join(f"{r['level']:g}" for r in levels)
                             + f": {what}" + (f" (noise-free {clean['final_error']:.2g})" if clean and system ==
                                              "double-integrator" else f" (noise-free {_pct(clean['swung_up'], 0)})"
                                              if clean else ""))
        compared = [r for r in noise if r.get("reference_seeds")]
        reference_part = ""
        if compared:
            reference_part = (" Against the CasADi receding-horizon loop (continuous inputs, IPOPT's windows) "
                              "re-planned in closed loop under the same draws as the quantgraph loop of each seed "
                              "(quantgraph vs CasADi, mean final error and cost, and quantgraph's cost over CasADi's, "
                              "seed by seed): "
                              + "; ".join(_reference_phrase(r) for r in compared) + ".")
        plant_part = ""
        if plants:
            plant_part = (" Model mismatch (cart pole planned on the nominal model): swung up " + "; ".join(
                f"{r['plant']} {_pct(r['swung_up'], 0)}" for r in plants) + ".")
        lines.append("Claim 3 (future work: robustness to sensor noise and hardware imperfections), measured: "
                     + "; ".join(parts) + "." + reference_part + plant_part
                     + " Hardware imperfections are claim 2's f < 1 rows.")
    return lines


def _reference_phrase(r: dict) -> str:
    what = "noise-free" if r["kind"] == "none" else f"{r['kind']} σ = {r['level']:g}"
    failed = (f", IPOPT failed on {r['reference_failed']} of {r['reference_seeds']} loops" if r["reference_failed"]
              else "")
    if r["reference_cost"] is None:
        return f"{r['system']} {what}: IPOPT failed on every loop"
    return (f"{r['system']} {what}: final error {r['final_error']:.2g} vs {r['reference_final_error']:.2g}, cost "
            f"{r['cost']:.5g} vs {r['reference_cost']:.5g} ({_signed(r['cost_vs_reference'])}){failed}")


def _reference_rows(rows) -> list[dict]:
    """Every CasADi closed-loop configuration: its seeds, mean cost and final error (of the loops IPOPT solved)."""
    cells = [(c, r) for c, r in rows if c["part"] == "reference"]
    out = []
    for system, kind, level in dict.fromkeys((c["system"], c["kind"], c["level"]) for c, _ in cells):
        rs = [r for c, r in cells if (c["system"], c["kind"], c["level"]) == (system, kind, level)]
        solved = [r for r in rs if r["cost"] is not None]
        out.append({"system": system, "kind": kind, "level": level, "seeds": len(rs), "failed": len(rs) - len(solved),
                    "cost": _mean(solved, "cost"), "final_error": _mean(solved, "final_error"),
                    "seconds": _mean(rs, "seconds")})
    return out


def _summarize(rows: list) -> dict:
    search, plants, noise = _search_rows(rows), _plant_rows(rows), _noise_rows(rows)
    verdicts = _verdicts(search, plants, noise)
    conclusion = "Feedback (receding-horizon loop under imperfection): " + " ".join(verdicts)
    return {"search": search, "plants": plants, "noise": noise, "references": _reference_rows(rows),
            "verdicts": verdicts, "conclusion": conclusion, "cart_pole_dt": CART_POLE_DT}


def _table(summary: dict) -> str:
    search = markdown_table(
        ["system", "miss model", "seeds", "miss rate (closed / open)", "cost J*", "cost closed", "cost open",
         "excess closed", "excess open", "repaired", "final error closed / open", "swung up closed / open"],
        [[r["system"], r["miss"], r["seeds"], f"{r['miss_rate']:.3f} / {r['open_miss_rate']:.3f}", r["reference_cost"],
          r["cost"], r["open_cost"], _signed(r["cost_excess"]), _signed(r["open_cost_excess"]), _pct(r["repaired"], 2),
          f"{r['final_error']:.3g} / {r['open_final_error']:.3g}",
          "–" if r["swung_up"] is None else f"{_pct(r['swung_up'])} / {_pct(r['open_swung_up'])}"]
         for r in summary["search"]])
    plants = markdown_table(["plant (planned on the nominal eq. cart_pole)", "seeds", "swung up", "cost",
                             "|wrap θ_T|", "in box"],
                            [[r["plant"], r["seeds"], _pct(r["swung_up"]), r["cost"], r["final_error"],
                              _pct(r["feasible"])] for r in summary["plants"]])
    noise = markdown_table(["system", "noise", "σ", "seeds", "cost", "final error", "swung up", "in box",
                            "CasADi closed loop: cost", "final error", "quantgraph cost / CasADi − 1"],
                           [[r["system"], r["kind"], r["level"], r["seeds"], r["cost"], r["final_error"],
                             _pct(r["swung_up"]), _pct(r["feasible"]), r.get("reference_cost"),
                             r.get("reference_final_error"), _signed(r.get("cost_vs_reference"))]
                            for r in summary["noise"]])
    return (f"Cart pole at dt = {summary['cart_pole_dt']} (the paper's setting that swings up). Final error: "
            "|x_T − (1, 0)| (double integrator), |wrap θ_T| (cart pole). Excess: mean cost over the exhaustive "
            "loop's J* − 1; repaired: 1 − excess closed / excess open.\n\n"
            "## (a) Search errors: closed loop vs its open-loop twin\n\n" + search
            + "\n\n## (b) Model mismatch\n\n" + plants + "\n\n## (c) Process and sensor noise\n\n"
            + "The CasADi closed loop: the continuous-control receding-horizon reference (IPOPT's windows, the "
            "precision study's), re-planned from each measured state under the same noise draws as the quantgraph "
            "loop of the same seed, its continuous first input applied (double integrator only: the cart pole's "
            "CasADi receding loop does not swing up from zero input). quantgraph cost / CasADi − 1: the mean over "
            "seeds of the paired ratio.\n\n" + noise
            + "\n\n## Verdicts\n\n" + "\n\n".join(f"- {v}" for v in summary["verdicts"]))


def _figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import _save, _subplots

    fig, axes = _subplots(1, 3, figsize=(15, 4.2))
    for system, marker in zip(SYSTEMS, "os"):
        rs = [r for r in summary["search"] if r["system"] == system]
        if rs:
            axes[0].plot([r["miss_rate"] for r in rs], [max(r["cost_excess"], 1e-6) for r in rs], marker,
                         label=f"{system}, closed loop")
            axes[0].plot([r["open_miss_rate"] for r in rs], [max(r["open_cost_excess"], 1e-6) for r in rs],
                         marker, mfc="none", label=f"{system}, open loop")
    axes[0].set(xlabel="per-window miss rate", ylabel="cost / J* − 1 (≤ 0 drawn at 1e-6)", yscale="log",
                title="(a) search errors: closed loop vs open-loop twin")
    axes[0].legend(fontsize=7)
    plants = summary["plants"]
    axes[1].bar(range(len(plants)), [r["swung_up"] or 0.0 for r in plants])
    axes[1].set_xticks(range(len(plants)), [r["plant"] for r in plants], rotation=30, ha="right", fontsize=7)
    axes[1].set(ylabel="swung up (fraction of seeds)", ylim=(0, 1.05), title="(b) cart pole, plant ≠ model")
    for system, marker in zip(SYSTEMS, "os"):
        for kind, style in (("process", "-"), ("sensor", "--")):
            rs = [r for r in summary["noise"] if r["system"] == system and r["kind"] == kind]
            if rs:
                axes[2].plot([r["level"] for r in rs], [r["final_error"] for r in rs], marker + style,
                             label=f"{system}, {kind}")
            rs = [r for r in summary["noise"] if r["system"] == system and r["kind"] == kind
                  and r.get("reference_final_error") is not None]
            if rs:
                axes[2].plot([r["level"] for r in rs], [r["reference_final_error"] for r in rs], marker + ":",
                             mfc="none", color="gray", label=f"{system}, {kind}, CasADi closed loop")
        clean = [r for r in summary["noise"] if r["system"] == system and r["kind"] == "none"]
        if clean and clean[0]["final_error"] > 1e-6:   # the double integrator's noise-free loop ends on target
            axes[2].axhline(clean[0]["final_error"], color="gray", lw=0.6, label=f"{system}, noise-free")
    axes[2].set(xlabel="noise σ", ylabel="final error", xscale="log", yscale="log", title="(c) noise")
    axes[2].legend(fontsize=7)
    return _save(fig, path)


STUDY = Study("feedback", _grid, _evaluate, _summarize, _memory, _table, _figure, _fields, batch=10)
