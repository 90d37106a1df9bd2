"""The paper's benchmark problems, configured as in the authors' scripts (DESIGN.md §3).

Double integrator: ``dt = 0.1``, ``T = 12``, ``x0 = (0, 0)``, target ``(1, 0)``,
``u ∈ [−5, 5]``, running ``Q = diag(2000, 50)``, ``R = 0.1``, terminal
``P = 1e8·I``; global stage ``M = 6``, ``N_c = 2`` (local stage ``M = 10``).
"""

from __future__ import annotations

import jax.numpy as jnp

from .costs import QuadraticCost
from .encoding import ControlGrid
from .problem import TrajectoryProblem
from .systems import double_integrator


def double_integrator_problem(bits: int = 6, horizon: int = 12, dt: float = 0.1,
                              x0=(0.0, 0.0), target=(1.0, 0.0)) -> TrajectoryProblem:
    """The paper's double-integrator problem with ``bits`` per control."""
    target = jnp.asarray(target, dtype=jnp.float64)
    cost = QuadraticCost(Q=jnp.diag(jnp.array([2000.0, 50.0])), R=jnp.array([[0.1]]),
                         P=1e8 * jnp.eye(2), x_ref=target)
    return TrajectoryProblem(double_integrator(dt), cost, ControlGrid(-5.0, 5.0, bits),
                             horizon, jnp.asarray(x0, dtype=jnp.float64))
