"""Fixed-point control encoding: bits <-> controls, index <-> bits.

Each control component is an ``M``-bit number
``u = u_min + Δ · Σ_m 2^m b_m`` with ``Δ = (u_max − u_min)/(2^M − 1)``.
A window of ``N_c`` steps and ``n_u`` inputs is a string of
``n = M·n_u·N_c`` bits; flat bit ``j = (k·n_u + i)·M + m`` is bit ``m``
(least significant first) of input ``i`` at window step ``k``, and string
index ``s`` has bit ``j = (s >> j) & 1``.  So the level of input ``i`` at
step ``k`` is ``(s >> ((k·n_u + i)·M)) & (2^M − 1)``.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_int, real_numpy


@dataclasses.dataclass(frozen=True)
class ControlGrid:
    """Uniform ``2**bits``-level grid on the box ``[u_min, u_max]`` (static, hashable).

    Args:
      u_min, u_max: scalars (every input) or one entry per input.
      bits: ``M``, bits per control component, 1..31.
    """

    u_min: tuple[float, ...] | float
    u_max: tuple[float, ...] | float
    bits: int

    def __post_init__(self):
        lo = _as_bound_tuple("u_min", self.u_min)
        hi = _as_bound_tuple("u_max", self.u_max)
        if len(lo) != len(hi):
            if len(lo) == 1:
                lo = lo * len(hi)
            elif len(hi) == 1:
                hi = hi * len(lo)
            else:
                raise ValueError(
                    f"u_min and u_max must have the same length (or one be a scalar), "
                    f"got {len(lo)} and {len(hi)}")
        for i, (a, b) in enumerate(zip(lo, hi)):
            if not a < b:
                raise ValueError(f"u_min must be < u_max for every input; input {i} has "
                                 f"u_min={a}, u_max={b}")
            if not np.isfinite(b - a):
                raise ValueError(f"u_max - u_min must be a finite number (the grid's step); input {i} has "
                                 f"u_min={a}, u_max={b}")
        bits = check_int("bits", self.bits, 1, 31)
        for i, (a, b) in enumerate(zip(lo, hi)):
            step = (b - a) / (2**bits - 1)
            if not (a + step > a and b - step < b):
                raise ValueError(f"input {i}: [u_min, u_max] = [{a}, {b}] is too narrow for {2**bits} distinct "
                                 f"levels in float64")
        object.__setattr__(self, "u_min", lo)
        object.__setattr__(self, "u_max", hi)
        object.__setattr__(self, "bits", bits)

    @property
    def n_inputs(self) -> int:
        """Inputs the bounds were given for (1 means: broadcast to any ``n_u``)."""
        return len(self.u_min)

    @property
    def levels(self) -> int:
        return 2**self.bits

    def broadcast(self, n_inputs: int) -> "ControlGrid":
        """The same grid with one bound per input; refuses a mismatched length."""
        if self.n_inputs == n_inputs:
            return self
        if self.n_inputs != 1:
            raise ValueError(f"grid has bounds for {self.n_inputs} inputs but the system has "
                             f"{n_inputs}; give scalars or {n_inputs} entries")
        return ControlGrid(self.u_min * n_inputs, self.u_max * n_inputs, self.bits)

    def window_bits(self, steps: int) -> int:
        """``n = M · n_u · steps``."""
        return self.bits * self.n_inputs * steps

    @property
    def step_size(self) -> np.ndarray:
        """``Δ`` per input, shape ``(n_u,)``."""
        return (np.asarray(self.u_max) - np.asarray(self.u_min)) / (self.levels - 1)

    def controls_from_levels(self, levels: jax.Array) -> jax.Array:
        """Integer levels ``(..., n_u)`` -> controls ``u_min + Δ·level``."""
        return jnp.asarray(self.u_min) + jnp.asarray(self.step_size) * levels

    def levels_from_index(self, index: jax.Array, steps: int) -> jax.Array:
        """String index ``s`` -> integer levels, shape ``(..., steps, n_u)``."""
        levels = fields_from_index(index, steps * self.n_inputs, self.bits)
        return levels.reshape(levels.shape[:-1] + (steps, self.n_inputs))

    def controls_from_index(self, index: jax.Array, steps: int) -> jax.Array:
        """String index -> controls of the window, shape ``(steps, n_u)``."""
        return self.controls_from_levels(self.levels_from_index(index, steps))

    def nearest_levels(self, controls: jax.Array) -> jax.Array:
        """Controls ``(..., n_u)`` -> nearest grid level (clipped into the grid)."""
        raw = (controls - jnp.asarray(self.u_min)) / jnp.asarray(self.step_size)
        return jnp.clip(jnp.round(raw), 0, self.levels - 1).astype(jnp.int64)

    def index_from_levels(self, levels: jax.Array) -> jax.Array:
        """Levels ``(steps, n_u)`` -> string index (inverse of ``levels_from_index``)."""
        flat = jnp.asarray(levels, dtype=jnp.int64).reshape(-1)
        shifts = self.bits * jnp.arange(flat.shape[0], dtype=jnp.int64)
        return jnp.sum(flat << shifts)

    def encoding_matrix(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Affine map ``v = offset + E b`` from bits to the stacked controls.

        Returns:
          offset: ``(steps·n_u,)``, the controls of the all-zero string.
          E: ``(steps·n_u, n)``, column ``j`` is ``Δ_i 2^m`` in row ``k·n_u + i``.
        """
        n_u, m_bits = self.n_inputs, self.bits
        n = self.window_bits(steps)
        E = np.zeros((steps * n_u, n))
        delta = self.step_size
        for row in range(steps * n_u):
            i = row % n_u
            for m in range(m_bits):
                E[row, row * m_bits + m] = delta[i] * 2.0**m
        offset = np.tile(np.asarray(self.u_min, dtype=np.float64), steps)
        return offset, E


def fields_from_index(index: jax.Array, n_fields: int, width: int) -> jax.Array:
    """String index -> its ``n_fields`` fields of ``width`` bits, least significant first:
    field ``j`` is ``(s >> j·width) & (2^width − 1)``; shape ``(..., n_fields)``, int64.
    The one decoding of a string: bits (``width = 1``), control levels, graph choices."""
    shifts = width * jnp.arange(n_fields, dtype=jnp.int64)
    return (jnp.asarray(index, dtype=jnp.int64)[..., None] >> shifts) & (2**width - 1)


def bits_from_index(index: jax.Array, n_bits: int) -> jax.Array:
    """String index -> its ``n_bits`` bits, least significant first (int8)."""
    return fields_from_index(index, n_bits, 1).astype(jnp.int8)


def index_from_bits(bits: jax.Array) -> jax.Array:
    """Bits ``(..., n)`` (least significant first) -> string index."""
    bits = jnp.asarray(bits, dtype=jnp.int64)
    j = jnp.arange(bits.shape[-1], dtype=jnp.int64)
    return jnp.sum(bits << j, axis=-1)


def _as_bound_tuple(name: str, value) -> tuple[float, ...]:
    arr = np.atleast_1d(real_numpy(name, value))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return tuple(float(v) for v in arr)
