"""Study ``learning``: two uses of the soft loop's gradients (``solve(..., search="soft")``).

Both fits run Adam (optax, the ``learn`` extra) on the logarithm of one parameter through the
*soft* closed loop (``solver.soft``: every window's decision the softmin expectation of its
plans at a temperature ``T``), annealing ``T`` geometrically over the first half of the steps,
against a *hard* closed loop (``search="exhaustive"``) that plays the data.

1. ``fit_weight_ratio``, inverse optimal control on the double integrator: recover the
   state-weight ratio ``ρ = Q₁₁/Q₂₂`` (truth 40, ``Q = diag(2000, 2000/ρ)``, ``R = 0.1``)
   from a demonstrated closed loop (``M = 6``, ``N_c = 2``, ``T = 12``, ``x_ref = (1, 0)``)
   by the loss ``Σ‖xs − xs_demo‖² + 0.01 Σ‖us − us_demo‖²``.  The terminal weight is
   ``P = 10·Q``: with the paper's ``P = 1e8·I`` the terminal weight dominates every
   window and the hard loop is the same for every ``ρ`` scanned (``identifiability``),
   so ``ρ`` cannot be recovered from it at all.
2. ``fit_pole_mass``, system identification on the cart pole (``model="paper"``): recover
   the pole mass (truth 0.1) from an observed swing-up, the hard loop of the true system,
   by the mismatch of the candidate's soft loop with the observed states.  The paper's
   cart pole (``T = 60``, 10/14-bit windows predicting to ``T``) is reduced (``PoleSetup``:
   ``dt = 0.1``, ``T = 20``, 3 bits per input (6-bit windows), ``N_p = 8``, state box kept);
   the start is tilted (``θ₀ = 3``, not ``π``: from the hanging pole the two swing directions
   cost nearly the same, a hot soft decision mixes them, and the hot loss's minimum lies far
   from the truth, so the annealed fit lands off it); and the loss covers the first
   ``fit_steps = 8`` steps, the first swing, because later (the pole over the top) the
   closed loop turns on knife-edge window decisions and the mismatch jumps with the mass
   (``pole_mass_losses``: the whole-trajectory loss is rough, the fit on it stalls).
   ``one_step_pole_mass`` is the baseline without the solver: least squares on the one-step
   prediction error, which needs the observed inputs too.

Every fit returns a record (``FIELDS``): truth, start, estimate, relative errors, steps, the
loss at the start of every step (``loss_history[i]`` at ``estimate_history[i − 1]``), the
estimate after it and the step's temperature, and wall times: ``seconds`` is the fit, from the
call to the last step (the data's hard loop, JIT compilation and every step: nothing left
out), ``first_step_seconds`` the first step (compilation included; later calls in the same
process reuse it), ``step_seconds`` the median of the others, ``check_seconds`` the checks
after the fit (hard loops at the estimate, scans, baseline).

A cell of the study is one fit (``quick``: fewer steps); the full grid also repeats each fit
from other starts (``RATIO_OTHER_STARTS``, ``MASS_OTHER_STARTS``).  ``NAME.md`` is a table of
the fits, ``NAME.png`` the loss and estimate against the step and the scans behind the setups.
"""

from __future__ import annotations

import dataclasses
import math
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._extras import require
from quantgraph.model.costs import QuadraticCost
from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.model.systems import cart_pole, double_integrator
from quantgraph.solver.config import QuantGraphConfig
from quantgraph.solver.receding import solve
from quantgraph.studies.common import Study, markdown_table
from quantgraph.studies.paper import swung_up

KEY = jax.random.key(0)  # unused by the soft and exhaustive searches; the GroverMin check's key

# ---------------------------------------------------------------------------------------------
# 1. inverse optimal control: the double integrator's weight ratio
# ---------------------------------------------------------------------------------------------

RATIO_TRUTH, RATIO_START = 40.0, 4.0
POSITION_WEIGHT = 2000.0                 # Q₁₁; Q₂₂ = Q₁₁/ρ (the paper's Q = diag(2000, 50): ρ = 40)
TERMINAL_FACTOR = 10.0                   # P = 10·Q (the paper's P = 1e8·I hides ρ)
PAPER_TERMINAL = "paper"
INPUT_WEIGHT = 0.01                      # the loss's weight on the inputs
RATIO_CONFIG = QuantGraphConfig()        # M = 6, N_c = 2: 12-bit windows
RATIO_STEPS, RATIO_QUICK_STEPS = 200, 30
RATIO_TEMPERATURES = (100.0, 10.0)
RATIO_LEARNING_RATE = 0.2
RATIO_SCAN = tuple(sorted({*(float(r) for r in np.round(np.geomspace(1.0, 400.0, 27), 3)), RATIO_TRUTH}))
RATIO_FINE_SCAN = tuple(float(r) for r in np.round(np.arange(30.0, 55.001, 0.2), 2))  # for identical_interval


def weight_ratio_problem(rho, terminal=TERMINAL_FACTOR) -> TrajectoryProblem:
    """The paper's double integrator (``dt = 0.1``, ``T = 12``, ``u ∈ [−5, 5]``, ``x_ref = (1, 0)``)
    with ``Q = diag(2000, 2000/ρ)``, ``R = 0.1`` and ``P = terminal·Q``, or the paper's
    ``P = 1e8·I`` for ``terminal="paper"``; ``rho`` may be a tracer."""
    base = double_integrator_problem()
    rho = jnp.asarray(rho, dtype=jnp.float64)
    Q = jnp.diag(jnp.stack([jnp.float64(POSITION_WEIGHT), POSITION_WEIGHT / rho]))
    P = 1e8 * jnp.eye(2) if isinstance(terminal, str) and terminal == PAPER_TERMINAL else terminal * Q
    cost = QuadraticCost(Q=Q, R=jnp.array([[0.1]]), P=P, x_ref=jnp.array([1.0, 0.0]))
    return TrajectoryProblem(double_integrator(0.1), cost, base.grid, base.horizon, base.x0)


def demonstration(rho=RATIO_TRUTH, terminal=TERMINAL_FACTOR):
    """The hard (exhaustive receding-horizon) closed loop at ``rho``: ``(xs, us)``."""
    sol = solve(weight_ratio_problem(rho, terminal), KEY, RATIO_CONFIG, search="exhaustive", check=False)
    return sol.xs, sol.us


def identifiability(rhos=RATIO_SCAN, terminal=TERMINAL_FACTOR, truth=RATIO_TRUTH) -> list[float]:
    """``max |u(ρ) − u_demo|`` of the hard loop at each ``ρ`` against the demonstration at ``truth``
    (the same terminal rule): 0 where ``ρ`` gives the demonstrated loop exactly."""
    _, demo_us = demonstration(truth, terminal)
    return [float(jnp.max(jnp.abs(demonstration(r, terminal)[1] - demo_us))) for r in rhos]


def _ratio_loss(log_rho, temperature, demo_xs, demo_us):
    sol = solve(weight_ratio_problem(jnp.exp(log_rho)), KEY, RATIO_CONFIG, search="soft", temperature=temperature,
                check=False)
    return jnp.sum((sol.xs - demo_xs) ** 2) + INPUT_WEIGHT * jnp.sum((sol.us - demo_us) ** 2)


_ratio_value_and_grad = jax.jit(jax.value_and_grad(_ratio_loss))


def ratio_value_and_grad(log_rho, temperature, demo_xs, demo_us):
    """``(loss, d loss/d log ρ)``: ``Σ‖xs − xs_demo‖² + 0.01 Σ‖us − us_demo‖²`` of the soft loop at
    ``ρ = exp(log_rho)`` (``P = 10·Q``) and ``temperature`` (compiled once)."""
    return _ratio_value_and_grad(*(jnp.asarray(a, jnp.float64) for a in (log_rho, temperature, demo_xs, demo_us)))


def fit_weight_ratio(steps: int = RATIO_STEPS, start: float = RATIO_START, truth: float = RATIO_TRUTH,
                     temperatures=RATIO_TEMPERATURES, learning_rate: float = RATIO_LEARNING_RATE) -> dict:
    """Adam on ``log ρ`` from ``start`` against the demonstration at ``truth`` (``P = 10·Q``); the
    record also holds the hard loop's ``max |Δu|`` at the start and at the estimate, the smallest
    and largest ``ρ`` of ``RATIO_FINE_SCAN`` (30 to 55 by 0.2) whose hard loop is the demonstration
    (``identical_interval``), and ``max |Δu|`` over ``RATIO_SCAN`` (``scan``, ``scan_ten_q``)."""
    _optax()  # a missing extra stops the fit before any work
    began = time.perf_counter()
    demo_xs, demo_us = demonstration(truth)
    fit = _adam(lambda p, T: ratio_value_and_grad(p, T, demo_xs, demo_us), math.log(start), steps,
                learning_rate, temperatures)
    fit["seconds"], checks_began = time.perf_counter() - began, time.perf_counter()
    estimate = float(np.exp(fit["parameters"][-1]))
    mismatch = {name: float(jnp.max(jnp.abs(demonstration(rho)[1] - demo_us)))
                for name, rho in (("start", start), ("estimate", estimate))}
    fine = identifiability(RATIO_FINE_SCAN, TERMINAL_FACTOR, truth)
    same = [r for r, du in zip(RATIO_FINE_SCAN, fine) if du == 0.0]
    return _record(truth, start, estimate, fit, checks_began, hard_max_du_start=mismatch["start"],
                   hard_max_du=mismatch["estimate"], reproduces_demonstration=mismatch["estimate"] == 0.0,
                   identical_interval=[min(same), max(same)] if same else [], scan=list(RATIO_SCAN),
                   scan_ten_q=identifiability(RATIO_SCAN, TERMINAL_FACTOR, truth))


# ---------------------------------------------------------------------------------------------
# 2. system identification: the cart pole's pole mass
# ---------------------------------------------------------------------------------------------

MASS_TRUTH, MASS_START = 0.1, 0.3
MASS_STEPS, MASS_QUICK_STEPS = 150, 30
MASS_TEMPERATURES = (100.0, 1.0)
MASS_LEARNING_RATE = 0.1
MASS_SCAN = tuple(sorted({*(float(m) for m in np.round(np.geomspace(0.03, 1.0, 31), 4)), MASS_TRUTH}))


@dataclasses.dataclass(frozen=True)
class PoleSetup:
    """The reduced cart-pole swing-up of the fit: the paper's costs, state box and ``u ∈ [−10, 10]``
    (``cart_pole_problem``) at step ``dt`` over ``horizon`` steps from ``(0, θ₀, 0, 0)``, windows of
    ``bits`` per input, ``N_c = 2``, predicting ``prediction_horizon`` steps; the loss compares
    the first ``fit_steps`` steps."""

    dt: float = 0.1
    horizon: int = 20
    bits: int = 3
    prediction_horizon: int = 8
    theta0: float = 3.0
    fit_steps: int = 8

    @property
    def config(self) -> QuantGraphConfig:
        return QuantGraphConfig(global_bits=self.bits, control_horizon=2, prediction_horizon=self.prediction_horizon)

    def describe(self) -> str:
        return (f"dt = {self.dt:g}, T = {self.horizon}, {self.bits} bits per input ({2 * self.bits}-bit windows), "
                f"N_c = 2, N_p = {self.prediction_horizon}, θ₀ = {self.theta0:g}, loss over the first "
                f"{self.fit_steps} steps")


POLE = PoleSetup()


def pole_problem(mass, setup: PoleSetup = POLE, theta0=None) -> TrajectoryProblem:
    """The setup's cart-pole problem with pole mass ``mass`` (a tracer passes), from
    ``(0, θ₀, 0, 0)`` (``theta0``: the setup's unless given; a tracer passes)."""
    base = cart_pole_problem(horizon=setup.horizon, dt=setup.dt, bits=setup.bits)
    theta0 = setup.theta0 if theta0 is None else theta0
    x0 = jnp.stack([jnp.float64(0.0), jnp.asarray(theta0, jnp.float64), jnp.float64(0.0), jnp.float64(0.0)])
    return TrajectoryProblem(cart_pole(setup.dt, pole_mass=mass), base.cost, base.grid, setup.horizon, x0,
                             state_bounds=base.state_bounds)


def observe(mass=MASS_TRUTH, setup: PoleSetup = POLE, search: str = "exhaustive", key=KEY):
    """The hard closed loop of the system with pole mass ``mass``: ``(xs, us)``."""
    sol = solve(pole_problem(mass, setup), key, setup.config, search=search, check=False)
    return sol.xs, sol.us


def fit_weights(setup: PoleSetup = POLE, fit_steps: int | None = None) -> jax.Array:
    """Weights ``(T+1,)`` of the states in the loss: ``1/K`` on ``x_1 … x_K`` (``K = fit_steps``,
    default the setup's), 0 elsewhere."""
    k = setup.fit_steps if fit_steps is None else fit_steps
    t = jnp.arange(setup.horizon + 1)
    return jnp.where((t >= 1) & (t <= k), 1.0 / k, 0.0)


def _mass_loss(log_mass, temperature, observed_xs, weights, theta0, shape):
    sol = solve(pole_problem(jnp.exp(log_mass), shape, theta0), KEY, shape.config, search="soft",
                temperature=temperature, check=False)
    # each state in units of its spread over the compared steps (θ̇ would dominate otherwise)
    scale = jnp.sqrt(jnp.sum(weights[:, None] * (observed_xs - jnp.sum(weights[:, None] * observed_xs, 0)) ** 2, 0))
    return jnp.sum(weights[:, None] * ((sol.xs - observed_xs) / scale) ** 2)


_mass_value_and_grad = jax.jit(jax.value_and_grad(_mass_loss), static_argnums=5)


def mass_value_and_grad(log_mass, temperature, observed_xs, weights, setup: PoleSetup = POLE):
    """``(loss, d loss/d log m)``: the weighted squared mismatch of the soft loop of mass ``exp(log_mass)``
    at ``temperature`` with ``observed_xs``, each state over its spread in the compared steps.
    Compiled once per grid, horizon and window (``θ₀`` and ``fit_steps`` are data)."""
    shape = dataclasses.replace(setup, theta0=0.0, fit_steps=0)
    return _mass_value_and_grad(jnp.asarray(log_mass, jnp.float64), jnp.asarray(temperature, jnp.float64),
                                jnp.asarray(observed_xs, jnp.float64), jnp.asarray(weights, jnp.float64),
                                jnp.asarray(setup.theta0, jnp.float64), shape)


def pole_mass_losses(masses=MASS_SCAN, temperature=MASS_TEMPERATURES[-1], fit_steps: int | None = None,
                     setup: PoleSetup = POLE, observed_xs=None) -> list[float]:
    """The fit's loss at each mass (``fit_steps``: ``None`` the setup's, ``setup.horizon`` the whole
    swing-up)."""
    observed_xs = observe(MASS_TRUTH, setup)[0] if observed_xs is None else observed_xs
    weights = fit_weights(setup, fit_steps)
    return [float(mass_value_and_grad(math.log(m), temperature, observed_xs, weights, setup)[0]) for m in masses]


@jax.jit
def _one_step_residual(log_mass, dt, xs, us):
    """The one-step prediction residuals ``f(x_t, u_t; m) − x_{t+1}`` (flat) and their derivative in ``log m``."""
    def residual(p):
        system = cart_pole(dt, pole_mass=jnp.exp(p))
        return (jax.vmap(system.step)(xs[:-1], us) - xs[1:]).ravel()

    return residual(log_mass), jax.jacfwd(residual)(log_mass)


def one_step_pole_mass(observed_xs, observed_us, setup: PoleSetup = POLE, start: float = MASS_START,
                       iterations: int = 20) -> tuple[float, int]:
    """The baseline without the solver: Gauss–Newton on ``log m`` for the one-step prediction error
    ``Σ_t ‖f(x_t, u_t; m) − x_{t+1}‖²`` over the observed states *and inputs*; ``(m, iterations)``
    (it stops when a step moves ``log m`` by less than 1e-12)."""
    xs, us = jnp.asarray(observed_xs, jnp.float64), jnp.asarray(observed_us, jnp.float64)
    p = math.log(start)
    for i in range(1, iterations + 1):
        r, J = _one_step_residual(jnp.float64(p), jnp.float64(setup.dt), xs, us)
        delta = float(-(J @ r) / (J @ J))
        p += delta
        if abs(delta) < 1e-12:
            break
    return float(np.exp(p)), i


def fit_pole_mass(steps: int = MASS_STEPS, start: float = MASS_START, truth: float = MASS_TRUTH,
                  temperatures=MASS_TEMPERATURES, learning_rate: float = MASS_LEARNING_RATE,
                  setup: PoleSetup = POLE, check_gas: bool = True) -> dict:
    """Adam on ``log m`` from ``start`` against the hard loop of the system with mass ``truth``; the
    record also holds the hard loop at the estimate against the observation (``hard_max_dx_fit``
    over the compared steps, ``hard_max_dx`` over all, ``hard_agrees_through`` the last step ``k`` with
    ``max |Δx| < 0.01`` on ``x_0 … x_k``), whether the observation swings up, the
    one-step baseline, and (``check_gas``) whether GroverMin's loop (key 0) is the observation."""
    _optax()  # a missing extra stops the fit before any work
    began = time.perf_counter()
    observed_xs, observed_us = observe(truth, setup)
    weights = fit_weights(setup)
    fit = _adam(lambda p, T: mass_value_and_grad(p, T, observed_xs, weights, setup), math.log(start), steps,
                learning_rate, temperatures)
    fit["seconds"], checks_began = time.perf_counter() - began, time.perf_counter()
    estimate = float(np.exp(fit["parameters"][-1]))
    hard_xs = observe(estimate, setup)[0]
    gap = np.abs(np.asarray(hard_xs - observed_xs)).max(axis=1)
    agrees = int(np.argmax(gap >= 0.01)) - 1 if np.any(gap >= 0.01) else setup.horizon
    one_step, iterations = one_step_pole_mass(observed_xs, observed_us, setup, start)
    extra = {}
    if check_gas:
        extra["gas_matches_observation"] = bool(jnp.all(observe(truth, setup, search="gas")[0] == observed_xs))
    return _record(truth, start, estimate, fit, checks_began, setup=setup.describe(),
                   observed_swung_up=bool(swung_up(np.asarray(observed_xs[-1]))),
                   hard_max_dx_fit=float(gap[: setup.fit_steps + 1].max()), hard_max_dx=float(gap.max()),
                   hard_agrees_through=agrees, horizon=setup.horizon,
                   one_step_estimate=one_step, one_step_relative_error=abs(one_step - truth) / truth,
                   one_step_iterations=iterations, **extra)


# ---------------------------------------------------------------------------------------------
# the optimiser and the records
# ---------------------------------------------------------------------------------------------

def temperature_schedule(steps: int, temperatures) -> np.ndarray:
    """Geometric from ``temperatures[0]`` to ``temperatures[1]`` over the first half of the steps, then
    constant (a single number: constant)."""
    first, last = (temperatures, temperatures) if np.ndim(temperatures) == 0 else temperatures
    progress = np.minimum(np.arange(steps) / max(0.5 * steps, 1.0), 1.0)
    return first * (last / first) ** progress


def _optax():
    return require("optax", "learn", "the learning study (its Adam fits)")


def _adam(value_and_grad, parameter: float, steps: int, learning_rate: float, temperatures) -> dict:
    """Adam (cosine-decayed step, to 2 %) on one parameter; ``value_and_grad(p, T)``.  Returns the
    loss and temperature of every step, the parameter after it, and the first and later steps' times."""
    optax = _optax()
    if not (isinstance(steps, int) and steps >= 1):
        raise ValueError(f"steps must be an int >= 1, got {steps!r}")
    optimiser = optax.adam(optax.cosine_decay_schedule(learning_rate, steps, alpha=0.02))
    p = jnp.float64(parameter)
    state = optimiser.init(p)
    losses, parameters, times = [], [], []
    schedule = temperature_schedule(steps, temperatures)
    for temperature in schedule:
        tick = time.perf_counter()
        value, grad = value_and_grad(p, float(temperature))
        updates, state = optimiser.update(grad, state, p)
        p = optax.apply_updates(p, updates)
        losses.append(float(value))
        parameters.append(float(p))
        times.append(time.perf_counter() - tick)
    return {"losses": losses, "parameters": parameters, "temperatures": schedule.tolist(), "times": times}


def _record(truth, start, estimate, fit, checks_began, **extra) -> dict:
    times = fit["times"]
    return {"truth": truth, "start": start, "estimate": estimate,
            "relative_error": abs(estimate - truth) / truth, "start_relative_error": abs(start - truth) / truth,
            "steps": len(fit["losses"]), "loss_history": fit["losses"],
            "estimate_history": [float(np.exp(p)) for p in fit["parameters"]],
            "temperature_history": fit["temperatures"], "first_step_seconds": times[0],
            "step_seconds": float(np.median(times[1:])) if len(times) > 1 else times[0],
            "loop_seconds": float(sum(times)), "seconds": fit["seconds"], **extra,
            "check_seconds": time.perf_counter() - checks_began}


# ---------------------------------------------------------------------------------------------
# the study
# ---------------------------------------------------------------------------------------------

APPLICATIONS = ("weight-ratio", "pole-mass")
LABELS = {"weight-ratio": "inverse optimal control: weight ratio ρ = Q₁₁/Q₂₂ (double integrator)",
          "pole-mass": "system identification: pole mass m (cart pole)"}


RATIO_OTHER_STARTS = (1.0, 10.0, 100.0, 400.0)
MASS_OTHER_STARTS = (0.5, 0.2, 0.05, 0.03)


def _grid(quick: bool) -> list[dict]:
    """One cell per fit; the full grid also repeats each fit from other starts (``other_starts``)."""
    return [{"application": "weight-ratio", "steps": RATIO_QUICK_STEPS if quick else RATIO_STEPS,
             "other_starts": not quick, "seed": 0},
            {"application": "pole-mass", "steps": MASS_QUICK_STEPS if quick else MASS_STEPS,
             "other_starts": not quick, "seed": 0}]


def _evaluate(config: dict, seeds: list) -> list[dict]:
    out = []
    for _ in seeds:  # one seed: the fits are deterministic
        if config["application"] == "weight-ratio":
            rec = fit_weight_ratio(config["steps"])
            rec["scan_paper_terminal"] = identifiability(RATIO_SCAN, PAPER_TERMINAL)
            starts = RATIO_OTHER_STARTS if config["other_starts"] else ()
            others = [fit_weight_ratio(config["steps"], start=s)["estimate"] for s in starts]
        else:
            rec = fit_pole_mass(config["steps"])
            rec["scan"] = list(MASS_SCAN)
            rec["scan_fit_steps"] = pole_mass_losses(MASS_SCAN)
            rec["scan_whole"] = pole_mass_losses(MASS_SCAN, fit_steps=POLE.horizon)
            starts = MASS_OTHER_STARTS if config["other_starts"] else ()
            others = [fit_pole_mass(config["steps"], start=s, check_gas=False)["estimate"] for s in starts]
        rec["other_starts"], rec["other_estimates"] = list(starts), others
        out.append(rec)
    return out


COMMON_FIELDS = {"truth": "number", "start": "number", "estimate": "number", "relative_error": "number",
                 "start_relative_error": "number", "steps": "int", "loss_history": "numbers",
                 "estimate_history": "numbers", "temperature_history": "numbers", "first_step_seconds": "number",
                 "step_seconds": "number", "loop_seconds": "number", "seconds": "number", "check_seconds": "number",
                 "scan": "numbers", "other_starts": "numbers", "other_estimates": "numbers"}
FIELDS = {"weight-ratio": {**COMMON_FIELDS, "hard_max_du_start": "number", "hard_max_du": "number",
                           "reproduces_demonstration": "bool", "identical_interval": "numbers",
                           "scan_paper_terminal": "numbers", "scan_ten_q": "numbers"},
          "pole-mass": {**COMMON_FIELDS, "setup": "text", "observed_swung_up": "bool", "hard_max_dx_fit": "number",
                        "hard_max_dx": "number", "hard_agrees_through": "int", "horizon": "int",
                        "one_step_estimate": "number",
                        "one_step_relative_error": "number", "one_step_iterations": "int",
                        "gas_matches_observation": "bool", "scan_fit_steps": "numbers", "scan_whole": "numbers"}}


def _summarize(rows: list) -> dict:
    fits = {cell["application"]: result for cell, result in rows}
    summary = {"fits": fits}
    parts = []
    if "weight-ratio" in fits:
        r = fits["weight-ratio"]
        paper_same = sum(du == 0.0 for du in r["scan_paper_terminal"])
        interval = r["identical_interval"]
        parts.append(
            f"Inverse optimal control (double integrator, P = 10·Q): ρ from {r['start']:g} to {r['estimate']:.4g} "
            f"(truth {r['truth']:g}, error {r['relative_error']:.2%}) in {r['steps']} Adam steps, "
            f"{r['seconds']:.1f} s wall, compilation included ({r['first_step_seconds']:.1f} s first step, then "
            f"{1e3 * r['step_seconds']:.1f} ms a step); the hard loop at the estimate "
            + ("is the demonstration (max |Δu| = 0" if r["reproduces_demonstration"]
               else f"differs from the demonstration (max |Δu| = {r['hard_max_du']:.3g}")
            + (f"; the demonstrated loop is the hard loop of every ρ in [{interval[0]:g}, {interval[1]:g}], "
               f"scanned by 0.2)" if interval else ")")
            + _other_starts(r, "{:.4g}")
            + f". With the paper's P = 1e8·I the hard loop is the same for {paper_same} of {len(r['scan'])} ρ "
              f"in [{r['scan'][0]:g}, {r['scan'][-1]:g}]: ρ is not identifiable there.")
    if "pole-mass" in fits:
        r = fits["pole-mass"]
        parts.append(
            f"System identification (cart pole, {r['setup']}): pole mass from {r['start']:g} to "
            f"{r['estimate']:.4g} (truth {r['truth']:g}, error {r['relative_error']:.2%}) in {r['steps']} "
            f"Adam steps, {r['seconds']:.1f} s wall, compilation included ({r['first_step_seconds']:.1f} s "
            f"first step, then {1e3 * r['step_seconds']:.0f} ms a step); the hard loop at the estimate "
            f"is within max |Δx| = {r['hard_max_dx_fit']:.2g} of the observation over the compared steps "
            f"and to 0.01 through step {r['hard_agrees_through']} of {r['horizon']} (max |Δx| = "
            f"{r['hard_max_dx']:.2g} over all)" + _other_starts(r, "{:.4g}") + ". "
            f"The one-step prediction error (states and inputs, no solver) gives {r['one_step_estimate']:.6g}.")
    summary["conclusion"] = " ".join(parts)
    return summary


def _other_starts(r: dict, fmt: str) -> str:
    if not r.get("other_starts"):
        return ""
    pairs = ", ".join(f"{s:g} → {fmt.format(e)}" for s, e in zip(r["other_starts"], r["other_estimates"]))
    return f"; from other starts: {pairs}"


def _table(summary: dict) -> str:
    rows = []
    for name in APPLICATIONS:
        r = summary["fits"].get(name)
        if r is None:
            continue
        check = (f"max abs du = {r['hard_max_du']:.3g}" if name == "weight-ratio"
                 else f"max abs dx = {r['hard_max_dx_fit']:.2g} (fit steps), {r['hard_max_dx']:.2g} (all); "
                      f"within 0.01 through step {r['hard_agrees_through']} of {r['horizon']}")
        others = ", ".join(f"{s:g} → {e:.4g}" for s, e in zip(r["other_starts"], r["other_estimates"])) or None
        rows.append([LABELS[name], r["truth"], r["start"], r["estimate"], r["relative_error"], r["steps"],
                     r["seconds"], r["first_step_seconds"], 1e3 * r["step_seconds"], check, others])
    table = markdown_table(["fit", "truth", "start", "estimate", "relative error", "steps", "wall time [s]",
                            "first step [s] (compile)", "later steps [ms]", "hard loop at the estimate",
                            "from other starts"], rows)
    if "pole-mass" in summary["fits"]:
        r = summary["fits"]["pole-mass"]
        table += (f"\n\nCart pole: {r['setup']}; the observation (exhaustive hard loop of m = {r['truth']:g}) "
                  f"{'swings up' if r['observed_swung_up'] else 'does not swing up'}"
                  + (f", GroverMin's loop (key 0) {'is' if r['gas_matches_observation'] else 'is not'} the same"
                     if "gas_matches_observation" in r else "")
                  + f". One-step prediction error baseline: {r['one_step_estimate']:.6g} in "
                    f"{r['one_step_iterations']} Gauss–Newton steps.")
    return table


def plot_learning(summary: dict, path) -> Path:
    """Per fit: the loss (and temperature) and the estimate against the step, and its scan (the
    hard loop's ``max |Δu|`` against ``ρ`` under both terminal weights; the loss against ``m`` over
    the compared steps and over the whole swing-up)."""
    from quantgraph.studies.plotting import _save, _subplots

    fits = [name for name in APPLICATIONS if name in summary["fits"]]
    fig, axes = _subplots(len(fits), 3, figsize=(14, 3.6 * len(fits)), squeeze=False)
    for row, name in zip(axes, fits):
        r = summary["fits"][name]
        steps = np.arange(1, r["steps"] + 1)
        loss_ax, est_ax, scan_ax = row
        loss_ax.semilogy(steps, r["loss_history"], label="loss")
        twin = loss_ax.twinx()
        twin.semilogy(steps, r["temperature_history"], "k:", label="temperature")
        twin.set_ylabel("temperature T", fontsize=8)
        loss_ax.set_xlabel("Adam step")
        loss_ax.set_ylabel("loss")
        loss_ax.set_title(LABELS[name], fontsize=9)
        est_ax.semilogy(steps, r["estimate_history"], label="estimate")
        est_ax.axhline(r["truth"], color="k", linestyle="--", label=f"truth {r['truth']:g}")
        est_ax.set_xlabel("Adam step")
        est_ax.set_ylabel("ρ" if name == "weight-ratio" else "pole mass m")
        est_ax.legend(fontsize=7)
        if name == "weight-ratio":
            scan_ax.semilogx(r["scan"], r["scan_ten_q"], "o-", label="P = 10·Q")
            scan_ax.semilogx(r["scan"], r["scan_paper_terminal"], "s--", label="P = 1e8·I (paper)")
            scan_ax.set_xlabel("ρ")
            scan_ax.set_ylabel("hard loop: max |u(ρ) − u_demo|")
        else:
            scan_ax.loglog(r["scan"], r["scan_fit_steps"], "o-", ms=3, label="first steps (the fit's loss)")
            scan_ax.loglog(r["scan"], r["scan_whole"], "s--", ms=3, label="whole swing-up")
            scan_ax.set_xlabel("pole mass m")
            scan_ax.set_ylabel(f"loss at T = {r['temperature_history'][-1]:g}")
        scan_ax.axvline(r["truth"], color="k", linestyle=":")
        scan_ax.legend(fontsize=7)
    return _save(fig, path)


def _figure(summary: dict, path: Path) -> Path:
    return plot_learning(summary, path)


STUDY = Study("learning", _grid, _evaluate, _summarize, lambda config, n: 2**28, _table, _figure,
              lambda cell: FIELDS[cell["application"]], batch=1)
