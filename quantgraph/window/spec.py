"""One receding-horizon window (paper eq. MPC_objective), defined once.

Window ``t`` optimises the ``N_c`` controls ``u_t … u_{t+N_c−1}`` (the control
horizon).  The *held tail* applies ``u_{t+N_c−1}`` at every later step, so
window step ``j`` applies plan row ``min(j, N_c − 1)``.  The window ends at
``e_t = min(t + N_p, T)`` with a prediction horizon ``N_p``, or at ``T``
without one, and charges ``φ(x_{e_t})`` there when ``terminal`` (the text;
``terminal=False`` is the scripts' running-costs-only window)::

    J_t(u) = Σ_{k=t}^{e_t−1} ℓ_k(x_k, u_{t+min(k−t, N_c−1)}) + [terminal] φ(x_{e_t}),   x_t = x.

Windows start at ``t = 0 … T − N_c``.  A string whose predicted states leave
the state box, or whose cost is not a number, costs ``+inf`` (``masked``): it is
never marked.  The QUBO (``window.qubo``), the rollouts (``window.rollout``),
the local stage, DP and the CasADi references all read these rules from here.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import as_float_array, check_int, check_shape, is_concrete


@dataclasses.dataclass(frozen=True)
class Window:
    """Static shape of a window (hashable; fixes the compiled program).

    Args:
      control_horizon: ``N_c ≥ 1``.
      prediction_horizon: ``N_p ≥ N_c``, or ``None``: every window predicts to ``T``.
      terminal: charge ``φ`` at the window's end.
    """

    control_horizon: int
    prediction_horizon: int | None = None
    terminal: bool = True

    def __post_init__(self):
        n_c = check_int("control_horizon", self.control_horizon, 1)
        object.__setattr__(self, "control_horizon", n_c)
        if self.prediction_horizon is not None:
            object.__setattr__(self, "prediction_horizon", check_int("prediction_horizon",
                                                                     self.prediction_horizon, n_c))
        if not isinstance(self.terminal, (bool, np.bool_)):
            raise TypeError(f"terminal must be True or False, got {self.terminal!r}")
        object.__setattr__(self, "terminal", bool(self.terminal))

    def end(self, t, horizon: int):
        """``e_t``: ``min(t + N_p, T)``, or ``T``; an int for an int ``t``, else traced."""
        if self.prediction_horizon is None:
            return horizon
        if isinstance(t, (int, np.integer)):
            return min(int(t) + self.prediction_horizon, horizon)
        return jnp.minimum(t + self.prediction_horizon, horizon)

    def plan_row(self, j):
        """The plan row window step ``j`` applies: ``min(j, N_c − 1)`` (the held tail)."""
        if isinstance(j, (int, np.integer)):
            return min(int(j), self.control_horizon - 1)
        return jnp.minimum(j, self.control_horizon - 1)

    def starts(self, horizon: int) -> range:
        """Every window start ``t = 0 … T − N_c``."""
        return range(horizon - self.control_horizon + 1)

    def valid_start(self, t, horizon: int) -> jax.Array:
        """Whether a (traced) ``t`` starts a window: ``0 ≤ t ≤ T − N_c``."""
        return (t >= 0) & (t <= horizon - self.control_horizon)

    def longest(self, horizon: int, first_start: int = 0) -> int:
        """The most steps any window starting at or after ``first_start`` predicts (a static bound)."""
        steps = horizon - first_start
        return steps if self.prediction_horizon is None else min(steps, self.prediction_horizon)

    def bits(self, grid) -> int:
        """``n = M · n_u · N_c`` of a window on ``grid``."""
        return grid.window_bits(self.control_horizon)

    def check(self, problem, t) -> None:
        """Refuse a window that does not fit ``problem`` (``N_c ≤ T``) or a concrete ``t`` that
        starts none (an integer in ``[0, T − N_c]``); a traced ``t`` is ``valid_start``'s."""
        horizon = problem.horizon
        n_c = check_int("control_horizon", self.control_horizon, 1, horizon)
        if is_concrete(t):
            value = np.asarray(t)
            if value.ndim != 0 or not np.issubdtype(value.dtype, np.integer):
                raise TypeError(f"t must be an integer time step, got {t!r}")
            if not 0 <= int(value) <= horizon - n_c:
                raise ValueError(f"t must be in [0, T - control_horizon] = [0, {horizon - n_c}]"
                                 f" for T={horizon}, control_horizon={n_c}; got {int(value)}")


def masked(cost: jax.Array, feasible: jax.Array) -> jax.Array:
    """``cost`` where ``feasible`` and a number, ``+inf`` elsewhere (never marked); numpy in,
    numpy out (the host-side DP), JAX otherwise."""
    xp = np if isinstance(cost, np.ndarray) and isinstance(feasible, np.ndarray) else jnp
    return xp.where(feasible & ~xp.isnan(cost), cost, xp.inf)


def check_state(problem, x) -> jax.Array:
    """The state ``x`` at a window's start, checked: ``(n_x,)`` real numbers."""
    x = as_float_array("x", x, ndim=1)
    check_shape("x", x, ((problem.n_states,),))
    return x


def as_window(control_horizon, prediction_horizon=None, terminal=True) -> Window:
    """A ``Window`` from a ``Window`` or from the three settings (the public functions' arguments)."""
    if isinstance(control_horizon, Window):
        if prediction_horizon is not None or not (isinstance(terminal, (bool, np.bool_)) and terminal):
            raise ValueError("pass a Window or control_horizon with prediction_horizon/terminal, not both")
        return control_horizon
    return Window(control_horizon, prediction_horizon, terminal)
