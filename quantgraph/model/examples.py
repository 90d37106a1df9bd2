"""The paper's benchmark problems, configured as in the authors' scripts (docs/paper.md).

Double integrator: ``dt = 0.1``, ``T = 12``, ``x0 = (0, 0)``, target ``(1, 0)``,
``u ∈ [−5, 5]``, running ``Q = diag(2000, 50)``, ``R = 0.1``, terminal
``P = 1e8·I``; global stage ``M = 6``, ``N_c = 2`` (local stage ``M = 10``).

Cart pole (eq. cart_pole as printed, ``model="paper"``): ``dt = 0.05``, ``T = 60``, ``x0 = (0, π, 0, 0)``, target 0,
``u ∈ [−10, 10]``, ``M = 5`` for the first three quarters, 7 after, ``N_c = 2``,
no local stage (costs in ``cart_pole_problem``).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from quantgraph._checks import as_real_array, check_int, check_shape, is_concrete, real_values
from quantgraph.model.costs import AngleCost, QuadraticCost
from quantgraph.model.encoding import ControlGrid
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.model.systems import cart_pole, double_integrator


def double_integrator_problem(bits: int = 6, horizon: int = 12, dt: float = 0.1,
                              x0=(0.0, 0.0), target=(1.0, 0.0),
                              last_stage_terminal_weight: bool = False) -> TrajectoryProblem:
    """The paper's double-integrator problem with ``bits`` per control.

    ``last_stage_terminal_weight=True`` is the script's reading: its last stage
    model (the 12th) carries ``P`` as its state weight, ``Q_{T−1} = P``;
    ``φ(x_T)`` stays ``P`` as well.
    """
    x0 = as_real_array("x0", x0, ndim=1)   # checked here, before any conversion: the messages name x0 and target
    target = as_real_array("target", target, ndim=1)
    check_shape("target", target, ((2,),))
    horizon = check_int("horizon", horizon, 1)
    _check_flag("last_stage_terminal_weight", last_stage_terminal_weight)
    Q, P = np.diag([2000.0, 50.0]), 1e8 * np.eye(2)
    if last_stage_terminal_weight:
        Q = np.repeat(Q[None], horizon, axis=0)
        Q[-1] = P
    cost = QuadraticCost(Q=Q, R=jnp.array([[0.1]]), P=P, x_ref=target)
    return TrajectoryProblem(double_integrator(dt), cost, ControlGrid(-5.0, 5.0, bits), horizon, x0)


CART_POLE_TERMINAL = (3000.0, 0.01, 1.0, 0.01)


def cart_pole_problem(horizon: int = 60, dt: float = 0.05, bits: int = 7,
                      x0=(0.0, float(np.pi), 0.0, 0.0), terminal=CART_POLE_TERMINAL,
                      state_box: bool = True, model: str = "paper") -> TrajectoryProblem:
    """The paper's cart-pole swing-up (docs/paper.md) on cart-pole ``model``
    (``"paper"``: eq. cart_pole as printed; ``"point-mass"``; ``"rod"``).

    Running cost ``xᵀ diag(10, 0.001, 1, 0.001) x + 0.001 u² + 100·angle(θ)``;
    the last stage's input weight is the script's terminal ``R = 1e-4``; terminal
    ``xᵀ diag(terminal) x + 10000·angle(θ)`` (default ``diag(3000, 0.01, 1, 0.01)``),
    with ``angle(θ) = (sin 0 − sin θ)² + (cos 0 − cos θ)²``.  State box (unless
    ``state_box=False``) ``|q| ≤ 2``, ``|θ| ≤ 2π``, ``|q̇| ≤ 10``, ``|θ̇| ≤ 4π``;
    ``u ∈ [−10, 10]``.
    """
    horizon = check_int("horizon", horizon, 1)
    x0 = as_real_array("x0", x0, ndim=1)
    if is_concrete(terminal):   # numpy, so that P is a constant inside jit too
        terminal = real_values("terminal", terminal)
        if not np.all(np.isfinite(terminal)):
            raise ValueError(f"terminal must be finite (no NaN or inf), got {terminal!r}")
    check_shape("terminal", terminal, ((4,),))
    _check_flag("state_box", state_box)
    R = np.full((horizon, 1, 1), 0.001)
    R[-1] = 1e-4
    quadratic = QuadraticCost(Q=np.diag([10.0, 0.001, 1.0, 0.001]), R=R,
                              P=np.diag(terminal) if isinstance(terminal, np.ndarray) else jnp.diag(terminal))
    cost = quadratic + AngleCost(weight=100.0, terminal_weight=10000.0, index=1)
    box = np.array([2.0, 2 * np.pi, 10.0, 4 * np.pi])
    return TrajectoryProblem(cart_pole(dt, model=model), cost, ControlGrid(-10.0, 10.0, bits), horizon,
                             x0, state_bounds=(-box, box) if state_box else None)


def _check_flag(name: str, value) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name} must be True or False, got {value!r}")


def cart_pole_bits(horizon: int = 60, control_horizon: int = 2, coarse: int = 5, fine: int = 7):
    """Per-window bits: ``coarse`` for the first three quarters of the horizon, ``fine`` after."""
    n_windows = horizon - control_horizon + 1
    return tuple(coarse if t < 0.75 * horizon else fine for t in range(n_windows))
