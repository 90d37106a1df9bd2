"""Feedback under imperfection: a plant apart from the model, process and sensor noise.

The receding-horizon loop (``solver.receding``) plans window ``t`` on ``problem.system`` (the
model) from the measured state and applies the plan's first input to the plant::

    y_t = x_t + v_t                       (measurement noise, one draw per window t < W)
    x_{k+1} = plant.step(x_k, u_k) + w_k  (process noise, one draw per step k < T)

where the last window's whole plan is applied (its steps ``k ≥ W`` open loop, still through the
plant and with process noise).  ``x`` is the true state; ``plant`` defaults to the model.  A noise
is a covariance ``Σ`` ``(n_x, n_x)``, symmetric positive semidefinite, drawn as ``L z`` with
``z ~ N(0, I)`` and ``L = V·diag(√λ)`` from ``Σ = V diag(λ) Vᵀ`` (so a singular ``Σ`` is fine:
its null directions get no noise), or a function ``(key, t) -> (n_x,)`` vector.  Draw ``t`` of a
noise uses the key ``fold_in(stream, t)``, with the streams ``fold_in(fold_in(key, NOISE_STREAM),
0)`` (process) and ``… 1)`` (measurement): never a split of ``key``, so the searches, which split
``key``, draw exactly what they draw without noise.  A noise function is a compile-time constant of
the compiled loop (hashed by ``jit``): pass the same function object to reuse the compiled loop.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import is_concrete, pytree_dataclass, real_values
from quantgraph.model.systems import check_step, check_system

NOISE_STREAM = 0x6E6F6973  # "nois": the folded-in constant of the noise streams
SYMMETRY_RTOL = 1e-12      # |Σ − Σᵀ| against max |Σ|
PSD_RTOL = 1e-10           # the smallest eigenvalue may be this far below 0, relative to the largest


@pytree_dataclass(meta=("function",))
class Noise:
    """A zero-mean noise on the state: ``factor`` ``L`` (``L Lᵀ = Σ``) for Gaussian draws
    ``L z``, or ``function`` ``(key, t) -> (n_x,)`` (exactly one of them is set)."""

    factor: jax.Array | None = None
    function: Callable | None = None

    def draw(self, key, t) -> jax.Array:
        """Draw ``t``: ``(n_x,)``, from ``key`` (already the step's own key)."""
        if self.function is not None:
            return jnp.asarray(self.function(key, t), jnp.float64)
        return self.factor @ jax.random.normal(key, (self.factor.shape[0],), jnp.float64)

    def draws(self, stream, n: int) -> jax.Array:
        """Draws ``0 … n−1`` of a stream ``(n, n_x)``: draw ``t`` from ``fold_in(stream, t)``."""
        ts = jnp.arange(n, dtype=jnp.int64)
        return jax.vmap(lambda t: self.draw(jax.random.fold_in(stream, t), t))(ts)


def noise_streams(key) -> tuple[jax.Array, jax.Array]:
    """``(process, measurement)`` stream keys of a solve's ``key`` (independent of its splits)."""
    base = jax.random.fold_in(key, NOISE_STREAM)
    return jax.random.fold_in(base, 0), jax.random.fold_in(base, 1)


def covariance_factor(covariance) -> jax.Array:
    """``L = V·diag(√max(λ, 0))`` with ``Σ = V diag(λ) Vᵀ`` (of ``(Σ + Σᵀ)/2``): ``L Lᵀ = Σ`` for a
    positive semidefinite ``Σ``, singular or not (a Cholesky factor needs ``Σ`` definite)."""
    sigma = jnp.asarray(covariance, jnp.float64)
    values, vectors = jnp.linalg.eigh((sigma + sigma.T) / 2)
    return vectors * jnp.sqrt(jnp.maximum(values, 0.0))


def as_noise(noise) -> Noise | None:
    """``noise`` as a ``Noise`` without checks (for traced callers): a ``Noise`` or ``None`` as it
    is, a function as ``Noise(function=…)``, anything else a covariance, factored."""
    if noise is None or isinstance(noise, Noise):
        return noise
    return Noise(function=noise) if callable(noise) else Noise(factor=covariance_factor(noise))


def check_noise(name: str, noise, n_x: int) -> Noise | None:
    """``noise`` (``None``, a covariance or a function ``(key, t) -> (n_x,)``) as a ``Noise``;
    refused, naming ``name``, for a covariance of another shape than ``(n_x, n_x)``, not finite,
    with a negative variance on the diagonal, not symmetric, or not positive semidefinite, and for
    a function that does not return one real vector of shape ``(n_x,)``."""
    if noise is None or isinstance(noise, Noise):
        return noise
    if callable(noise):
        _check_function(name, noise, n_x)
        return Noise(function=noise)
    if not is_concrete(noise):
        if jnp.shape(noise) != (n_x, n_x):
            raise ValueError(f"{name} must be a covariance matrix of shape ({n_x}, {n_x}) (n_x = {n_x}), "
                             f"got shape {tuple(jnp.shape(noise))}")
        return Noise(factor=covariance_factor(noise))  # traced: shape only
    sigma = real_values(name, noise)   # strings and bools are no covariance
    if sigma.shape != (n_x, n_x):
        raise ValueError(f"{name} must be a covariance matrix of shape ({n_x}, {n_x}) (n_x = {n_x}) or a function "
                         f"(key, t) -> noise vector of shape ({n_x},); got an array of shape {sigma.shape}")
    if not np.all(np.isfinite(sigma)):
        raise ValueError(f"{name} must be finite (no NaN or inf), got {sigma!r}")
    diagonal = np.diag(sigma)
    if np.any(diagonal < 0):
        i = int(np.argmin(diagonal))
        raise ValueError(f"{name}[{i}, {i}] = {float(diagonal[i])!r} is a variance and cannot be negative "
                         "(a noise level is at least 0)")
    scale = float(np.max(np.abs(sigma)))
    asymmetry = np.abs(sigma - sigma.T)
    if np.any(asymmetry > SYMMETRY_RTOL * scale):
        i, j = (int(v) for v in np.unravel_index(np.argmax(asymmetry), sigma.shape))
        raise ValueError(f"{name} must be a symmetric covariance matrix; {name}[{i}, {j}] = {float(sigma[i, j])!r} but "
                         f"{name}[{j}, {i}] = {float(sigma[j, i])!r}")
    smallest = float(np.linalg.eigvalsh(sigma)[0])
    if smallest < -PSD_RTOL * scale:
        raise ValueError(f"{name} must be positive semidefinite (a covariance); its smallest eigenvalue is "
                         f"{smallest:.6g} < 0")
    return Noise(factor=covariance_factor(sigma))


def _check_function(name: str, function, n_x: int) -> None:
    """Trace ``function(key, t)`` once on abstract values: it must return one real ``(n_x,)`` array."""
    try:
        out = jax.eval_shape(function, jax.random.key(0), jnp.int64(0))
    except Exception as err:  # noqa: BLE001: a user function may raise anything; say where
        raise TypeError(f"{name}: calling the noise function as function(key, t) (a PRNG key and the step t, "
                        f"both traced) failed: {type(err).__name__}: {err}") from err
    ok = isinstance(out, jax.ShapeDtypeStruct) and tuple(out.shape) == (n_x,)
    if ok and not (jnp.issubdtype(out.dtype, jnp.floating) or jnp.issubdtype(out.dtype, jnp.integer)):
        ok = False
    if not ok:
        got = (f"shape {tuple(out.shape)} and dtype {out.dtype}" if isinstance(out, jax.ShapeDtypeStruct)
               else f"{type(out).__name__} ({jax.tree.structure(out)})")
        raise ValueError(f"{name}: the noise function (key, t) -> noise must return one real array of shape "
                         f"({n_x},) (n_x = {n_x}); it returned {got}")


def check_plant(plant, model, x0, u):
    """The plant (``None``: the model) checked as a system (``check_system``, ``check_step``) with
    the model's state and input sizes; an ``is_linear`` plant is still stepped by its ``step``."""
    if plant is None:
        return None
    batched = {name: np.shape(getattr(plant, name)) for name in ("A", "B") if hasattr(plant, name)
               and np.ndim(getattr(plant, name)) > 2}
    if batched:
        raise ValueError(f"plant must be one system, not a batch (its {', '.join(f'{k} has shape {v}' for k, v in batched.items())}): "
                         "one plant serves every element of solve_batch")
    check_system(plant)
    if (plant.n_states, plant.n_inputs) != (model.n_states, model.n_inputs):
        raise ValueError(f"plant must have the model's sizes: the model ({type(model).__name__}) has "
                         f"n_states = {model.n_states}, n_inputs = {model.n_inputs}; the plant "
                         f"({type(plant).__name__}) has n_states = {plant.n_states}, n_inputs = {plant.n_inputs}")
    check_step(plant, x0, u)
    return plant


def applies_feedback(plant, process_noise, measurement_noise) -> bool:
    """Whether the loop runs apart from the model (a plant or a noise): its ``xs`` are then the loop's
    true states, not a re-rollout of its inputs on the model."""
    return plant is not None or process_noise is not None or measurement_noise is not None


def advance(plant, x, us, noise):
    """States after ``x`` under ``us`` ``(n, n_u)`` on ``plant``, each plus its row of ``noise``
    ``(n, n_x)`` (``None``: none): ``(n, n_x)``."""
    def one(x, step):
        u, w = step
        x_next = plant.step(x, u)
        x_next = x_next if w is None else x_next + w
        return x_next, x_next

    return jax.lax.scan(one, x, (us, noise))[1]
