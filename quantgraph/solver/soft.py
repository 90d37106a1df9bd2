"""The soft window decision: a differentiable stand-in for the window search.

Window ``t`` at state ``x`` has the costs ``c(s)`` of its ``2^n`` strings (the
same numbers the hard loop searches) and plans ``U(s)`` ``(N_c, n_u)``.  The
soft decision tempers them at temperature ``T > 0``::

    w_T(s) = exp(−(c(s) − c*)/T) / Σ_σ exp(−(c(σ) − c*)/T),   c* = min_s c(s)   (softmin)
    ū = Σ_s w_T(s) U(s),   J̄ = Σ_s w_T(s) c(s),

so a string that costs ``+inf`` (leaves the state box) has weight 0 (a window where
every string does keeps the incumbent, the previous plan shifted, or takes string 0
at ``t = 0``: the exhaustive search's choice under the ``"shifted"`` policy).  The loop
applies ``ū₀`` to the true dynamics and, in the last window, the whole ``ū``;
everything is smooth in the problem's arrays, ``x0`` and ``T``.  As ``T → 0``
the weights tend to the argmin's indicator (for a unique argmin, with an error
``O(e^{−Δ/T})``, ``Δ`` the gap to the next string), so the loop tends to the
exhaustive receding-horizon loop.

``"straight-through"`` takes the hard argmin in the forward pass and the
softmin's derivative in the backward pass: ``sg(U(s*)) + ū − sg(ū)`` (``sg``
stops the gradient), so its values are the exhaustive loop's, bit for bit.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_number, is_concrete
from quantgraph.search.grover import outcome_mixture

SOFT_SEARCHES = ("soft", "straight-through")
UNDERFLOW = 800.0  # exp(-800) is 0 in float64 (it underflows below the subnormals)


def softmin_weights(costs: jax.Array, temperature) -> jax.Array:
    """``w_T(s)`` over a cost table ``(N,)``; ``+inf`` costs weigh 0, and a table without a
    finite cost gives uniform weights (the solver then keeps its incumbent, as the exhaustive
    search does)."""
    finite = jnp.isfinite(costs)
    lowest = jax.lax.stop_gradient(jnp.min(jnp.where(finite, costs, jnp.inf)))
    lowest = jnp.where(jnp.isfinite(lowest), lowest, 0.0)
    # a string more than UNDERFLOW temperatures above the lowest weighs exactly 0 in float64; it
    # enters the division as the lowest, so that its derivative is 0, not 0·inf (tiny T)
    gap = jnp.where(finite, costs, lowest) - lowest
    weighed = finite & (jax.lax.stop_gradient(gap) <= UNDERFLOW * jax.lax.stop_gradient(temperature))
    logits = jnp.where(weighed, -_divide(jnp.where(weighed, gap, 0.0), temperature), -jnp.inf)
    return jax.nn.softmax(jnp.where(jnp.any(finite), logits, 0.0))


@jax.custom_jvp
def _divide(x, y):
    """``x / y`` whose derivative ``(dx − (x/y)·dy)/y`` stays finite for a tiny ``y`` where
    ``x/y`` is (JAX's own rule multiplies by ``y⁻²``, which overflows to inf below 1e-154)."""
    return x / y


@_divide.defjvp
def _divide_jvp(primals, tangents):
    (x, y), (dx, dy) = primals, tangents
    out = x / y
    return out, (dx - out * dy) / y


def grover_outcome_weights(costs: jax.Array, threshold, rotations, temperature=None) -> jax.Array:
    """The outcome distribution of one GroverMin measurement, ``(N,)``: ``r`` rotations of
    the oracle marking ``m(s)``, from the uniform state (``search.grover``)::

        P(s) = p·m(s)/t + (1 − p)·(1 − m(s))/(N − t),   p = sin²((2r+1)θ),  sin²θ = t/N,  t = Σ m(s).

    ``temperature=None``: ``m(s) = 1[c(s) < τ]``, the exact distribution
    (``grover.outcome_probabilities``); it is differentiable in the costs at a fixed marked
    set, where its derivative is zero.  ``temperature=T``: ``m(s) = σ((τ − c(s))/T)``, smooth
    in the costs and ``τ``, tending to the exact distribution as ``T → 0``.  A ``+inf`` cost
    is never marked; with nothing marked or everything marked the state stays uniform.
    """
    costs = jnp.asarray(costs, jnp.float64)
    finite = jnp.isfinite(costs)
    if temperature is None:
        marked = costs < threshold
    else:
        margin = jnp.where(finite, threshold - jnp.where(finite, costs, 0.0), -jnp.inf)
        marked = jnp.where(finite, jax.nn.sigmoid(margin / temperature), 0.0)
    return outcome_mixture(marked, rotations)


def soft_decision(costs: jax.Array, plans: jax.Array, temperature, straight_through: bool):
    """``(plan, window cost)`` of one window: the expectation ``(ū, J̄)`` under ``w_T``, or with
    ``straight_through`` the argmin's ``(U(s*), c(s*))`` carrying the expectation's derivative."""
    weights = softmin_weights(costs, temperature)
    feasible = jnp.any(jnp.isfinite(costs))
    plan = jnp.tensordot(weights, plans, axes=1)
    expected = weights @ jnp.where(jnp.isfinite(costs), costs, 0.0)
    if straight_through:
        best = jnp.argmin(costs)
        plan, expected = _straight_through(plans[best], plan), _straight_through(costs[best], expected)
    return plan, jnp.where(feasible, expected, jnp.inf)


def _straight_through(hard, soft):
    """The value of ``hard`` with the derivative of ``soft``."""
    return jax.lax.stop_gradient(hard) + (soft - jax.lax.stop_gradient(soft))  # exactly hard


def check_temperature(search: str, temperature):
    """The temperature of a soft search: a finite scalar ``T > 0``, at least the smallest normal
    float64 (a tracer is checked for its shape only), and none elsewhere."""
    if search not in SOFT_SEARCHES:
        if temperature is not None:
            raise ValueError(f"temperature is the soft searches' setting {SOFT_SEARCHES}; search={search!r} "
                             "takes none (leave temperature=None)")
        return None
    if temperature is None:
        raise ValueError(f"search={search!r} needs a temperature > 0 (in cost units: strings within about T "
                         "of the window's optimum share the decision), e.g. temperature=1.0")
    if np.ndim(temperature) != 0:  # shapes are static, traced or not
        raise ValueError(f"temperature must be a scalar, got shape {np.shape(temperature)}")
    if is_concrete(temperature):
        value = check_number("temperature", temperature, 0, low_open=True)
        if value < np.finfo(np.float64).tiny:  # subnormal: XLA flushes it to 0
            raise ValueError(f"temperature must be at least {np.finfo(np.float64).tiny:.3g} (the smallest normal "
                             f"float64; XLA flushes smaller numbers to zero), got {value!r}")
    return jnp.asarray(temperature, dtype=jnp.float64)
