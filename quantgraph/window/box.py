"""The state box of an LTI window as linear constraints on its bits.

With ``x⁺ = A x + B u`` the window's states are affine in its plan: ``x_{t+j} = s_j + G_j v``
(``v`` the ``N_c·n_u`` plan entries, ``s_j = Aʲ x``, ``G_{j+1} = A G_j + B S_j`` with ``S_j``
picking the input applied at step ``j``), and the plan is affine in the bits, ``v = o + E b``
(``ControlGrid.encoding_matrix``).  A string is feasible when every state the window predicts,
``x_{t+1} … x_{e}`` (``e`` the window's end), lies in ``[lower, upper]``: the rows of
``C b ≤ d`` below.  These are the strings ``window_costs`` does not give ``+inf``, up to the
rounding of the two computations (``window_costs`` rolls the states out step by step).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.window.spec import Window, as_window, check_state


def box_constraints(problem, x, t, window: Window | int) -> tuple[np.ndarray, np.ndarray]:
    """``(C, d)``, float64 numpy: the window at ``(x, t)`` keeps every predicted state in the
    state box iff ``C b ≤ d`` (``b`` its bits, ``C`` ``(2·K·n_x, n)`` for ``K`` predicted steps);
    no rows without a box.  ``problem`` must have a ``LinearSystem``.

    Examples:
        The strings that ``C b ≤ d`` admits are those ``window_costs`` gives a finite cost:

        >>> import numpy as np
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> from quantgraph.window.box import box_constraints
        >>> problem = qg.TrajectoryProblem(
        ...     qg.double_integrator(0.1), qg.QuadraticCost(Q=jnp.eye(2), R=0.1, x_ref=[1.0, 0.0]),
        ...     qg.ControlGrid(-1.0, 1.0, bits=2), horizon=2, x0=[0.0, 0.0],
        ...     state_bounds=([-jnp.inf, -0.1], [jnp.inf, 0.1]))
        >>> C, d = box_constraints(problem, problem.x0, t=0, window=1)
        >>> C.shape   # v ≤ 0.1 and −v ≤ 0.1 at both predicted steps (the unbounded position adds none)
        (4, 2)
        >>> bits = np.asarray(qg.bits_from_index(jnp.arange(4), 2))
        >>> (bits @ C.T <= d).all(axis=1).tolist()
        [False, True, True, False]
        >>> np.isfinite(qg.window_costs(problem, problem.x0, 0, 1)).tolist()
        [False, True, True, False]
    """
    window = as_window(window)
    system = problem.system
    if not (hasattr(system, "A") and hasattr(system, "B")) or not getattr(system, "is_linear", True):
        raise ValueError(f"box_constraints needs a linear system (x⁺ = A x + B u), got {type(system).__name__}: "
                         "a nonlinear window's states are no linear function of its bits")
    window.check(problem, t)   # an integer start of a window: 0 ≤ t ≤ T − N_c
    x = check_state(problem, x)
    if not bool(np.all(np.isfinite(np.asarray(x)))):
        raise ValueError(f"x must be finite, got {np.asarray(x)!r}")
    n = window.bits(problem.grid)
    if problem.state_bounds is None:
        return np.zeros((0, n)), np.zeros(0)
    steps = int(window.end(int(t), problem.horizon)) - int(t)
    C, d = _box_rows(problem, x, jnp.asarray(t), window, steps)
    C, d = np.asarray(C, dtype=np.float64), np.asarray(d, dtype=np.float64)
    keep = np.isfinite(d)          # an infinite bound constrains nothing
    return C[keep], d[keep]


@partial(jax.jit, static_argnums=(3, 4))
def _box_rows(problem, x, t, window: Window, steps: int):
    A, B = problem.system.A, problem.system.B
    n_x, n_u = A.shape[0], B.shape[1]
    n_v = window.control_horizon * n_u
    lower, upper = problem.state_bounds

    def advance(carry, j):
        s, G = carry
        cols = jnp.arange(n_v)
        S = (cols[None, :] == window.plan_row(j) * n_u + jnp.arange(n_u)[:, None]).astype(A.dtype)
        s, G = A @ s, A @ G + B @ S
        return (s, G), (s, G)

    _, (s, G) = jax.lax.scan(advance, (x, jnp.zeros((n_x, n_v), A.dtype)), jnp.arange(steps))
    offset, E = problem.grid.encoding_matrix(window.control_horizon)
    base = s + G @ offset            # (K, n_x): the states at b = 0
    GE = G @ E                       # (K, n_x, n): their change per bit
    C = jnp.concatenate([GE.reshape(-1, GE.shape[-1]), -GE.reshape(-1, GE.shape[-1])])
    d = jnp.concatenate([(upper - base).reshape(-1), (base - lower).reshape(-1)])
    return C, d
