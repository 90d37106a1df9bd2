"""Window QUBOs ``L(b) = bᵀ Q b + qᵀ b + c`` and the all-costs kernel.

**Window QUBO.**  For LTI dynamics every predicted state of a window is
affine in the stacked window controls ``v = (u_t, …, u_{t+N_c−1})``:
``x_{t+j} = s_j + Γ_j v`` with ``s_{j+1} = A s_j``, ``Γ_{j+1} = A Γ_j + B S_j``
(``S_j`` picks ``u_{t+min(j, N_c−1)}``: the held tail).  The window cost is
then ``vᵀ H v + gᵀ v + c₀``, and ``v = o + E b`` (``ControlGrid.encoding_matrix``)
makes it ``bᵀ (EᵀHE) b + (2 oᵀH E + gᵀE) b + (oᵀHo + gᵀo + c₀)``.  The diagonal
is folded into ``q`` (``b_j² = b_j``), so ``Q`` is symmetric with zero diagonal.
``o`` and ``E`` are affine in the grid's bounds (pytree leaves), so the QUBO is
differentiable in ``u_min``/``u_max`` as in the dynamics and the weights.

**All costs.**  Split the bits into low ``b_lo`` (``n_lo = ⌊n/2⌋``) and high
``b_hi``; with string index ``s = hi·2^{n_lo} + lo``,
``L = a_hi[hi] + a_lo[lo] + b_hiᵀ W b_lo``, ``W = Q_hl + Q_lhᵀ``.  All
``2^n`` costs are one matrix product of the ``(2^{n_hi}, n_hi + 2)`` matrix
``[B_hi W, a_hi, 1]`` with the ``(n_hi + 2, 2^{n_lo})`` matrix
``[B_loᵀ; 1; a_lo]``: the output is written once, the only ``O(2^n)`` buffer.
"""

from __future__ import annotations

import warnings
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import (as_real_array, check_qubo_coefficients, check_qubo_magnitude, check_shape,
                               check_window_size, is_concrete, real_numpy)
from quantgraph.model.costs import symmetric_part
from quantgraph.model.encoding import bits_from_index
from quantgraph.window.spec import Window, as_window, check_state


COST_DTYPES = ("float64", "float32")


class Qubo(NamedTuple):
    """``L(b) = bᵀ Q b + qᵀ b + c``: ``Q`` ``(n, n)``, ``q`` ``(n,)``, ``c`` scalar."""

    Q: jax.Array
    q: jax.Array
    c: jax.Array

    @property
    def n_bits(self) -> int:
        return self.q.shape[0]


def make_qubo(Q, q, c=0.0) -> Qubo:
    """A checked ``Qubo``: real numbers (ints, floats, Fractions; strings and bools refused, the rule of
    every graph weight: ``_checks.real_values``), finite, none nonzero below ``2**-970``
    (``check_qubo_coefficients``: then no string's cost is subnormal, which XLA would flush to 0), magnitudes
    ``|c| + Σ|q| + Σ|Q|`` below ``1e300`` (``check_qubo_magnitude``: then no cost overflows), ``Q`` ``(n, n)``
    and ``q`` ``(n,)``, ``n ≥ 1``.

    Examples:
        ``L(b) = 3 b₀b₁ − b₀ − 2 b₁ + 0.5``, over two bits:

        >>> import quantgraph as qg
        >>> qubo = qg.make_qubo(Q=[[0.0, 3.0], [0.0, 0.0]], q=[-1.0, -2.0], c=0.5)
        >>> qubo.n_bits
        2
        >>> qg.make_qubo(Q=[[0.0]], q=[float("inf")])
        Traceback (most recent call last):
        ...
        ValueError: q must be finite (no NaN or inf), got array([inf])
    """
    Q = as_real_array("Q", Q, ndim=2, exact_integers=True)   # an int float64 would round: refused
    q = as_real_array("q", q, ndim=1, exact_integers=True)
    c = as_real_array("c", c, ndim=0, exact_integers=True)
    for name, part in (("Q", Q), ("q", q), ("c", c)):
        check_qubo_coefficients(name, part)
    if q.shape[0] == 0:
        raise ValueError("q must have at least one entry (a QUBO of at least one bit)")
    check_shape("Q", Q, ((q.shape[0], q.shape[0]),))
    check_qubo_magnitude(Q, q, c, "make_qubo")
    return Qubo(Q, q, c)


def evaluate(qubo: Qubo, bits: jax.Array) -> jax.Array:
    """``L(b)`` for bits ``(..., n)`` of 0/1; returns ``(...)``.  A concrete ``qubo`` is held to
    ``make_qubo``'s magnitude bound (``check_qubo_magnitude``), as ``all_costs`` and ``grover_min`` hold it.

    Examples:
        >>> import quantgraph as qg
        >>> qubo = qg.make_qubo(Q=[[0.0, 3.0], [0.0, 0.0]], q=[-1.0, -2.0], c=0.5)
        >>> float(qg.evaluate(qubo, [0, 1]))   # b₀ = 0, b₁ = 1: −2 + 0.5
        -1.5
        >>> qg.evaluate(qubo, [[0, 0], [1, 0], [0, 1], [1, 1]]).tolist()   # one cost per row
        [0.5, -0.5, -1.5, 0.5]
    """
    if all(is_concrete(part) for part in qubo):
        check_qubo_magnitude(*qubo, "evaluate")
    if is_concrete(bits):
        raw = real_numpy("bits", bits)
        if raw.ndim == 0 or raw.shape[-1] != qubo.q.shape[0] or not np.all((raw == 0) | (raw == 1)):
            raise ValueError(f"bits must be 0/1 strings of {qubo.q.shape[0]} bits (shape (..., "
                             f"{qubo.q.shape[0]})), got {bits!r}")
    b = jnp.asarray(bits, dtype=qubo.Q.dtype)
    return jnp.einsum("...i,ij,...j->...", b, qubo.Q, b) + b @ qubo.q + qubo.c


def all_costs(qubo: Qubo, dtype=jnp.float64, out: jax.Array | None = None) -> jax.Array:
    """Every string's cost, ``(2**n,)`` indexed by string index (blocked kernel).

    Args:
      qubo: a ``Qubo`` of ``n`` bits (checked with ``make_qubo``).
      out: a JAX array of shape ``(2**n,)`` and ``dtype`` to write the costs into (donated:
        it is consumed, and the result takes its memory, which skips a fresh allocation's
        first-touch page faults, e.g. when the costs of window after window are made);
        ``None``: a new array.
      dtype: float64 (default) or float32 where the costs' dynamic range allows;
        other types are refused (integers round or saturate the costs, float16's
        11-bit significand ties and reorders them, so the argmin moves).  A float32
        call warns (``RuntimeWarning``) when the two cheapest strings lie within
        twice ``float32_error_bound`` of each other.

    Examples:
        Entry ``s`` is the cost of the string with bits ``b_j = (s >> j) & 1`` (``bits_from_index``):

        >>> import quantgraph as qg
        >>> qubo = qg.make_qubo(Q=[[0.0, 3.0], [0.0, 0.0]], q=[-1.0, -2.0], c=0.5)
        >>> qg.all_costs(qubo).tolist()   # s = 0b00, 0b01 (b₀ = 1), 0b10 (b₁ = 1), 0b11
        [0.5, -0.5, -1.5, 0.5]
    """
    if not isinstance(qubo, (tuple, list)) or len(qubo) != 3:
        raise TypeError(f"qubo must be a Qubo (Q, q, c), got {type(qubo).__name__}")
    qubo = make_qubo(*qubo)
    try:
        name = np.dtype(dtype).name
    except TypeError as err:
        raise TypeError(f"dtype must be float64 or float32, got {dtype!r}") from err
    if name not in COST_DTYPES:
        raise TypeError(f"dtype must be float64 or float32, got {name}: integer and bool types round or "
                        "saturate the costs, and float16 has too few digits to keep their order")
    check_window_size(qubo.n_bits, np.dtype(name).itemsize, "all_costs")
    if out is None:
        costs = _all_costs(qubo, name)
    else:
        if isinstance(out, jax.core.Tracer):
            raise ValueError("out= donates a concrete buffer; inside jit use all_costs_traced (XLA reuses buffers)")
        if not isinstance(out, jax.Array) or out.shape != (2**qubo.n_bits,) or out.dtype != np.dtype(name):
            raise ValueError(f"out must be a JAX array of shape ({2**qubo.n_bits},) and dtype {name} (it is donated), "
                             f"got {type(out).__name__} {getattr(out, 'shape', '')} {getattr(out, 'dtype', '')}")
        if out.is_deleted():
            raise ValueError("out has been donated already (use the array all_costs returned)")
        costs = _all_costs_into(qubo, out, name)
    if name == "float32" and is_concrete(costs) and qubo.n_bits >= 1:
        _warn_if_float32_may_reorder(qubo, costs)
    return costs


def float32_error_bound(qubo: Qubo) -> float:
    """A bound on ``|L₃₂(s) − L(s)|`` for the float32 kernel: every cost is a sum of at
    most ``n + 3`` rounded terms bounded by ``S = |c| + Σ|q| + Σ|Q|``, so the error is at
    most ``(n + 3)·u·S`` with the unit roundoff ``u = 2⁻²⁴`` (to first order)."""
    Q, q, c = (np.asarray(part, dtype=np.float64) for part in qubo)
    return (q.shape[0] + 3) * 2.0**-24 * float(np.abs(c) + np.abs(q).sum() + np.abs(Q).sum())


def _warn_if_float32_may_reorder(qubo: Qubo, costs: jax.Array) -> None:
    """Warn when float32 cannot tell the cheapest string from the next: their gap is within
    twice ``float32_error_bound`` (a tie, or an order float64 may reverse)."""
    lowest = np.asarray(jax.lax.top_k(-costs, 2)[0], dtype=np.float64)
    gap, bound = float(lowest[0] - lowest[1]), float32_error_bound(qubo)
    if not gap > 2 * bound:
        warnings.warn(f"all_costs in float32: the two cheapest strings are {gap:.3g} apart, within twice the "
                      f"rounding bound {bound:.3g}, so float32 may tie them or order them differently from "
                      "float64; use dtype=float64 (the default) for the argmin", RuntimeWarning, stacklevel=3)


@partial(jax.jit, static_argnums=(1,))
def _all_costs(qubo: Qubo, dtype: str) -> jax.Array:
    return all_costs_traced(qubo, dtype)


@partial(jax.jit, static_argnums=(2,), donate_argnums=(1,), keep_unused=True)
def _all_costs_into(qubo: Qubo, out: jax.Array, dtype: str) -> jax.Array:
    del out  # donated (kept although unused): the result, of its shape and dtype, takes its buffer
    return all_costs_traced(qubo, dtype)


def all_costs_traced(qubo: Qubo, dtype: str = "float64") -> jax.Array:
    """``all_costs`` without checks, for use inside ``jit``/``vmap``."""
    n = qubo.q.shape[0]
    n_lo = n // 2
    n_hi = n - n_lo
    Q = qubo.Q.astype(dtype)
    q = qubo.q.astype(dtype)
    c = qubo.c.astype(dtype)
    B_lo = _bit_table(n_lo, dtype)
    B_hi = _bit_table(n_hi, dtype)
    Q_ll, Q_hh = Q[:n_lo, :n_lo], Q[n_lo:, n_lo:]
    W = Q[n_lo:, :n_lo] + Q[:n_lo, n_lo:].T
    a_lo = _half_costs(B_lo, Q_ll, q[:n_lo])
    a_hi = _half_costs(B_hi, Q_hh, q[n_lo:]) + c
    left = jnp.concatenate([_bits_times(B_hi, W), a_hi[:, None], jnp.ones((2**n_hi, 1), dtype)], axis=1)
    right = jnp.concatenate([B_lo.T, jnp.ones((1, 2**n_lo), dtype), a_lo[None, :]], axis=0)
    # full-precision dot: on GPUs the default float32 matmul rounds its operands to TF32
    return jnp.matmul(left, right, precision=jax.lax.Precision.HIGHEST).reshape(-1)


def _bits_times(bits: jax.Array, M: jax.Array) -> jax.Array:
    """``bits @ M`` for a 0/1 table, summed over the bits in a fixed order: elementwise, so it
    rounds alike with and without ``vmap`` (a batched matrix product need not), and batched
    solves equal single ones bit for bit."""
    out = jnp.zeros((bits.shape[0], M.shape[1]), M.dtype)
    for i in range(bits.shape[1]):
        out = out + bits[:, i:i + 1] * M[i:i + 1, :]
    return out


def _half_costs(bits: jax.Array, Q: jax.Array, q: jax.Array) -> jax.Array:
    """``bᵀQb + qᵀb`` of every row ``b`` of a 0/1 table, in a fixed order (see ``_bits_times``)."""
    row_times_Q = _bits_times(bits, Q)
    total = jnp.zeros(bits.shape[0], Q.dtype)
    for i in range(bits.shape[1]):
        total = total + bits[:, i] * (q[i] + row_times_Q[:, i])
    return total


def _bit_table(n_bits: int, dtype) -> jax.Array:
    """``(2**n_bits, n_bits)`` table of every string's bits (a ``(1, 0)`` table for 0 bits)."""
    return bits_from_index(jnp.arange(2**n_bits, dtype=jnp.int64), n_bits).astype(dtype)


def window_qubo(problem, x, t, control_horizon: int | Window, prediction_horizon: int | None = None,
                terminal: bool = True) -> Qubo:
    """The exact QUBO of the receding-horizon window at ``(x, t)``.

    Args:
      problem: ``TrajectoryProblem`` with a ``LinearSystem`` and a ``QuadraticCost``
        and no state box (a QUBO cannot hold one: use ``window_costs``).
      x: ``(n_x,)`` the state at time ``t``.
      t: window start, ``0 ≤ t ≤ T − N_c`` (may be traced).
      control_horizon: ``N_c``, or a ``Window`` (then no ``prediction_horizon``/``terminal``).
      prediction_horizon: ``N_p ≥ N_c``: the window ends at ``min(t + N_p, T)``;
        ``None`` (default) predicts to ``T``.
      terminal: charge ``φ`` at the window's end (default); ``False`` is the
        scripts' running-costs-only window.
    Returns:
      ``Qubo`` over ``n = M·n_u·N_c`` bits (``Q`` symmetric, zero diagonal).

    Examples:
        The first window of a four-step double integrator, ``N_c = 2`` steps of 2 bits:

        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> problem = qg.TrajectoryProblem(
        ...     qg.double_integrator(0.1), qg.QuadraticCost(Q=jnp.eye(2), R=0.1, P=10 * jnp.eye(2), x_ref=[1.0, 0.0]),
        ...     qg.ControlGrid(-1.0, 1.0, bits=2), horizon=4, x0=[0.0, 0.0])
        >>> qubo = qg.window_qubo(problem, problem.x0, t=0, control_horizon=2)
        >>> qubo.n_bits
        4
        >>> costs = qg.all_costs(qubo)
        >>> best = int(costs.argmin())
        >>> best, [round(float(u), 6) for u in problem.grid.controls_from_index(best, steps=2)[:, 0]]
        (11, [1.0, 0.333333])
        >>> bool(jnp.allclose(costs, qg.window_costs(problem, problem.x0, 0, 2)))   # the rollouts agree
        True
    """
    if not problem.is_lti_quadratic:
        raise ValueError(
            "window_qubo needs a LinearSystem and a single QuadraticCost (the window cost of "
            f"{type(problem.system).__name__} with {type(problem.cost).__name__} is no QUBO); "
            "use window_costs, which rolls out any system")
    if problem.state_bounds is not None:
        raise ValueError("window_qubo cannot encode state_bounds (a QUBO has no constraints); "
                         "use window_costs, which gives +inf to strings that leave the box")
    window = as_window(control_horizon, prediction_horizon, terminal)
    window.check(problem, t)
    return _window_qubo(problem, check_state(problem, x), jnp.asarray(t), window)


@partial(jax.jit, static_argnums=(3,))
def _window_qubo(problem, x, t, window):
    return window_qubo_traced(problem, x, t, window)


def window_qubo_traced(problem, x, t, window: Window | int) -> Qubo:
    """``window_qubo`` without checks, for use inside ``jit``/``scan`` (``window`` a ``Window``
    or ``N_c``); a traced ``t`` that starts no window gets ``c = +inf``, so that
    ``all_costs_traced`` gives every string ``+inf`` (the checked ``all_costs`` refuses it).
    The scan runs over the window's longest span, ``Window.longest(T)`` (``min(N_p, T)``) steps,
    not all ``T``: a window predicts ``e_t − t ≤ min(N_p, T)`` steps, and the steps past its end
    leave every carry as it is (adding ``0.0`` to sums that start at ``+0.0`` never changes a
    bit), so the result is the same bit for bit and a closed loop's windows cost ``O(T·N_p)``."""
    window = as_window(window)
    n_c = window.control_horizon
    A, B = problem.system.A, problem.system.B
    cost = problem.cost
    horizon = problem.horizon
    end = window.end(t, horizon)
    n_x, n_u = A.shape[0], B.shape[1]
    n_v = n_c * n_u

    def select(j):
        """``S_j``: ``(n_u, n_v)`` picks the control applied at window step ``j``."""
        cols = jnp.arange(n_v)
        return (cols[None, :] == window.plan_row(j) * n_u + jnp.arange(n_u)[:, None]).astype(A.dtype)

    def advance(carry, j):
        s, G, H, g, c0 = carry
        k = t + j
        active = k < end
        kk = jnp.minimum(k, horizon - 1)
        Qk, Rk = symmetric_part(cost.state_weight(kk)), symmetric_part(cost.input_weight(kk))
        d, ur = s - cost.state_ref(kk), cost.input_ref(kk)
        S = select(j)
        dH = G.T @ Qk @ G + S.T @ Rk @ S
        dg = 2.0 * (G.T @ Qk @ d - S.T @ Rk @ ur)
        dc = d @ Qk @ d + ur @ Rk @ ur
        H = H + jnp.where(active, dH, 0.0)
        g = g + jnp.where(active, dg, 0.0)
        c0 = c0 + jnp.where(active, dc, 0.0)
        s = jnp.where(active, A @ s, s)
        G = jnp.where(active, A @ G + B @ S, G)
        return (s, G, H, g, c0), None

    init = (x, jnp.zeros((n_x, n_v)), jnp.zeros((n_v, n_v)), jnp.zeros(n_v), jnp.zeros(()))
    (s, G, H, g, c0), _ = jax.lax.scan(advance, init, jnp.arange(window.longest(horizon)))
    if window.terminal:
        d = s - cost.terminal_ref()
        P = symmetric_part(cost.P)
        H = H + G.T @ P @ G
        g = g + 2.0 * G.T @ P @ d
        c0 = c0 + d @ P @ d
    H = 0.5 * (H + H.T)

    offset, E = problem.grid.encoding_matrix(n_c)  # affine in the grid's bounds: Q, q, c differentiable in them
    full = E.T @ H @ E
    linear = 2.0 * (offset @ H @ E) + g @ E
    constant = offset @ H @ offset + g @ offset + c0
    constant = jnp.where(window.valid_start(t, horizon), constant, jnp.inf)
    diag = jnp.diagonal(full)
    return Qubo(full - jnp.diag(diag), linear + diag, constant)
