"""Fixed-point control encoding: bits <-> controls, index <-> bits.

Each control component is an ``M``-bit number
``u = u_min + Δ · Σ_m 2^m b_m`` with ``Δ = (u_max − u_min)/(2^M − 1)``.
A window of ``N_c`` steps and ``n_u`` inputs is a string of
``n = M·n_u·N_c`` bits; flat bit ``j = (k·n_u + i)·M + m`` is bit ``m``
(least significant first) of input ``i`` at window step ``k``, and string
index ``s`` has bit ``j = (s >> j) & 1``.  So the level of input ``i`` at
step ``k`` is ``(s >> ((k·n_u + i)·M)) & (2^M − 1)``.

``ControlGrid`` is a pytree: the bounds ``u_min``, ``u_max`` are its leaves
(float64 arrays, differentiable: every control, ``Δ`` and the encoding matrix
are affine in them), ``bits`` is static metadata (it fixes shapes and string
lengths).  Changing the bounds' values therefore never recompiles a jitted
function; changing ``bits`` does.
"""

from __future__ import annotations

import numbers

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_int, is_concrete, pytree_dataclass, real_values, set_field


@pytree_dataclass(meta=("bits",))
class ControlGrid:
    """Uniform ``2**bits``-level grid on the box ``[u_min, u_max]``.

    Attributes:
      u_min: the lower bound, a scalar (every input) or one entry per input; stored as
        a float64 array of shape ``(n_u,)`` (a scalar as ``(1,)``: broadcast to any
        ``n_u``).  A pytree leaf: it may be traced (``jit``/``grad``/``vmap``),
        and then only its shape is checked.
      u_max: the upper bound, as ``u_min``.
      bits: ``M``, bits per control component, 1..31 (static).

    Examples:
        Two bits on ``[−1, 1]`` give the levels ``−1, −1/3, 1/3, 1``.  A window of two steps is a
        4-bit string whose low bits are step 0, least significant first:

        >>> import quantgraph as qg
        >>> grid = qg.ControlGrid(u_min=-1.0, u_max=1.0, bits=2)
        >>> grid.levels, grid.window_bits(steps=2)
        (4, 4)
        >>> print(f"{float(grid.step_size[0]):.6f}")   # Δ = 2/3
        0.666667
        >>> grid.levels_from_index(0b0111, steps=2).tolist()   # step 0: 0b11 = 3, step 1: 0b01 = 1
        [[3], [1]]
        >>> [round(float(u), 6) for u in grid.controls_from_index(0b0111, steps=2)[:, 0]]
        [1.0, -0.333333]
        >>> int(grid.index_from_levels(grid.levels_from_index(0b0111, steps=2)))   # the inverse
        7

        With two inputs, each step holds input 0's bits, then input 1's:

        >>> two = qg.ControlGrid(u_min=[-1.0, 0.0], u_max=[1.0, 3.0], bits=2)
        >>> two.n_inputs, two.levels_from_index(0b1101, steps=1).tolist()   # input 0: 0b01, input 1: 0b11
        (2, [[1, 3]])
    """

    u_min: jax.Array
    u_max: jax.Array
    bits: int

    def __post_init__(self):
        lo = _as_bound_array("u_min", self.u_min)
        hi = _as_bound_array("u_max", self.u_max)
        if lo.shape != hi.shape:
            if lo.shape[0] == 1:
                lo = jnp.broadcast_to(lo, hi.shape)
            elif hi.shape[0] == 1:
                hi = jnp.broadcast_to(hi, lo.shape)
            else:
                raise ValueError(
                    f"u_min and u_max must have the same length (or one be a scalar), "
                    f"got {lo.shape[0]} and {hi.shape[0]}")
        if is_concrete(lo) and is_concrete(hi):
            _check_bounds(np.asarray(lo), np.asarray(hi))
        bits = check_int("bits", self.bits, 1, 31)
        if is_concrete(lo) and is_concrete(hi):
            _check_resolution(np.asarray(lo), np.asarray(hi), bits)
        set_field(self, "u_min", lo)
        set_field(self, "u_max", hi)
        set_field(self, "bits", bits)

    def _value(self):
        """``(bits, u_min, u_max)`` as plain numbers: what equality and the hash compare."""
        if not (is_concrete(self.u_min) and is_concrete(self.u_max)):
            raise TypeError("a ControlGrid with traced bounds (inside jit/grad/vmap) has no value to compare or "
                            "hash; compare grids outside the traced function, or compare their bits")
        return (self.bits, tuple(np.asarray(self.u_min).tolist()), tuple(np.asarray(self.u_max).tolist()))

    def __eq__(self, other):
        """Grids are equal when their bits and bounds are (concrete bounds only)."""
        if not isinstance(other, ControlGrid):
            return NotImplemented
        return self._value() == other._value()

    def __hash__(self):
        return hash(self._value())

    @property
    def n_inputs(self) -> int:
        """Inputs the bounds were given for (1 means: broadcast to any ``n_u``)."""
        return self.u_min.shape[0]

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
        shape = (n_inputs,)
        return ControlGrid(jnp.broadcast_to(self.u_min, shape), jnp.broadcast_to(self.u_max, shape), self.bits)

    def window_bits(self, steps: int) -> int:
        """``n = M · n_u · steps``."""
        return self.bits * self.n_inputs * steps

    @property
    def step_size(self) -> jax.Array:
        """``Δ = (u_max − u_min)/(2^M − 1)`` per input, shape ``(n_u,)``, correctly rounded."""
        return _divide_correctly_rounded(self.u_max - self.u_min, self.levels - 1)

    def controls_from_levels(self, levels: jax.Array) -> jax.Array:
        """Integer levels ``(..., n_u)`` -> controls ``u_min + Δ·level``."""
        return self.u_min + self.step_size * levels

    def levels_from_index(self, index: jax.Array, steps: int) -> jax.Array:
        """String index ``s`` -> integer levels, shape ``(..., steps, n_u)``; a concrete ``s`` must be an
        integer in ``[0, 2**n)``, ``n = window_bits(steps)`` (outside it the levels would wrap silently)."""
        steps = check_int("steps", steps, 1)
        if is_concrete(index):
            _check_index(index, self.window_bits(steps))
        levels = fields_from_index(index, steps * self.n_inputs, self.bits)
        return levels.reshape(levels.shape[:-1] + (steps, self.n_inputs))

    def controls_from_index(self, index: jax.Array, steps: int) -> jax.Array:
        """String index -> controls of the window, shape ``(steps, n_u)``."""
        return self.controls_from_levels(self.levels_from_index(index, steps))

    def nearest_levels(self, controls: jax.Array) -> jax.Array:
        """Controls ``(..., n_u)`` -> nearest level ``round((u − u_min)/Δ)``, clipped into
        ``0 … 2^M − 1`` (piecewise constant: its derivative in the bounds is zero)."""
        raw = (controls - self.u_min) / self.step_size
        return jnp.clip(jnp.round(raw), 0, self.levels - 1).astype(jnp.int64)

    def index_from_levels(self, levels: jax.Array) -> jax.Array:
        """Levels ``(steps, n_u)`` -> string index (inverse of ``levels_from_index``); concrete levels must
        be integers in ``[0, 2**bits)`` (a larger one would carry into the next field silently), and the
        string at most 62 bits."""
        if is_concrete(levels):
            _check_index(levels, self.bits, "levels")
        fields = int(np.size(levels)) if isinstance(levels, (list, tuple)) else jnp.size(levels)
        if fields * self.bits > MAX_INDEX_BITS:
            raise ValueError(f"levels of {fields} fields of {self.bits} bits make a string of "
                             f"{fields * self.bits} bits, more than the {MAX_INDEX_BITS} an index holds")
        flat = jnp.asarray(levels, dtype=jnp.int64).reshape(-1)
        shifts = self.bits * jnp.arange(flat.shape[0], dtype=jnp.int64)
        return jnp.sum(flat << shifts)

    def encoding_matrix(self, steps: int) -> tuple[jax.Array, jax.Array]:
        """Affine map ``v = offset + E b`` from bits to the stacked controls (affine in the bounds).

        Returns:
          offset: ``(steps·n_u,)``, the controls of the all-zero string (``u_min`` tiled).
          E: ``(steps·n_u, n)``, column ``j = row·M + m`` is ``Δ_i 2^m`` in row ``row = k·n_u + i``
            and zero in the others.
        """
        m_bits = self.bits
        rows = steps * self.n_inputs
        owner = np.repeat(np.eye(rows), m_bits, axis=1)           # 1 where column j belongs to row j // M
        place = np.tile(np.ldexp(1.0, np.arange(m_bits)), rows)    # 2^m of column j
        delta = jnp.tile(self.step_size, steps)                    # Δ_i of row k·n_u + i
        E = owner * delta[:, None] * place[None, :]                # exact: products with 0/1 and 2^m
        offset = jnp.tile(self.u_min, steps)
        return offset, E


def fields_from_index(index: jax.Array, n_fields: int, width: int) -> jax.Array:
    """String index -> its ``n_fields`` fields of ``width`` bits, least significant first:
    field ``j`` is ``(s >> j·width) & (2^width − 1)``; shape ``(..., n_fields)``, int64.
    The one decoding of a string: bits (``width = 1``), control levels, graph choices."""
    shifts = width * jnp.arange(n_fields, dtype=jnp.int64)
    return (jnp.asarray(index, dtype=jnp.int64)[..., None] >> shifts) & (2**width - 1)


MAX_INDEX_BITS = 62   # a string index is an int64; past 62 bits no window fits anyway (_checks.check_window_size)


def bits_from_index(index: jax.Array, n_bits: int) -> jax.Array:
    """String index ``s`` (an integer, or an array of them) -> its ``n_bits`` bits, least significant
    first (int8), ``0 ≤ n_bits ≤ 62``.  A concrete ``index`` must hold integers (ints, or floats of
    integer value; not bools) in ``[0, 2**n_bits)``: outside it the bits would wrap silently.  A traced
    one is not checked (inside ``jit``).

    Examples:
        >>> import quantgraph as qg
        >>> qg.bits_from_index(6, n_bits=4).tolist()   # 6 = 0b0110, least significant bit first
        [0, 1, 1, 0]
        >>> qg.bits_from_index([1, 2, 3], n_bits=2).tolist()
        [[1, 0], [0, 1], [1, 1]]
        >>> qg.bits_from_index(16, n_bits=4)
        Traceback (most recent call last):
        ...
        ValueError: index must be integers in [0, 2**4) = [0, 16) (strings of 4 bits), got 16 (the entry 16 is outside)
    """
    n_bits = check_int("n_bits", n_bits, 0, MAX_INDEX_BITS)
    if is_concrete(index):
        _check_index(index, n_bits)
    return fields_from_index(index, n_bits, 1).astype(jnp.int8)


def index_from_bits(bits: jax.Array) -> jax.Array:
    """Bits ``(..., n)`` (least significant first, ``1 ≤ n ≤ 62``) -> string index ``Σ_j b_j 2^j``.
    Concrete bits must be 0/1 (ints, floats or bools; ``2`` would carry into the next bit silently);
    traced ones are not checked (inside ``jit``), but their ``n`` is (``2**63`` wraps an int64).

    Examples:
        >>> import quantgraph as qg
        >>> int(qg.index_from_bits([0, 1, 1, 0]))   # 0·1 + 1·2 + 1·4 + 0·8
        6
        >>> qg.index_from_bits([[1, 0], [0, 1], [1, 1]]).tolist()   # one index per row
        [1, 2, 3]
    """
    if is_concrete(bits):
        _check_bits(bits)
    bits = jnp.asarray(bits, dtype=jnp.int64)
    if bits.ndim == 0 or not 1 <= bits.shape[-1] <= MAX_INDEX_BITS:
        raise ValueError(f"bits must be an array of shape (..., n) with 1 <= n <= {MAX_INDEX_BITS} (a string "
                         f"index is an int64), got shape {tuple(bits.shape)}")
    j = jnp.arange(bits.shape[-1], dtype=jnp.int64)
    return jnp.sum(bits << j, axis=-1)


def _check_index(index, n_bits: int, name: str = "index") -> None:
    """A concrete string index (or control ``levels``, ``name``): integers (ints, or floats of integer
    value; not bools) in ``[0, 2**n_bits)``."""
    what = (f"{name} must be integers in [0, 2**{n_bits}) = [0, {2**n_bits}) "
            f"({'strings' if name == 'index' else 'levels'} of {n_bits} bits)")
    try:
        raw = np.asarray(index)
    except OverflowError:   # a Python int past int64 in a list
        raw = np.asarray(index, dtype=object)
    if raw.dtype.kind == "O":
        values = [_integer_entry(v, what, index) for v in raw.reshape(-1)]
    elif raw.dtype.kind in "iuf":
        values = raw.reshape(-1)
        if raw.dtype.kind == "f":
            with np.errstate(invalid="ignore"):
                bad = ~(np.isfinite(values) & (values == np.floor(values)))
            if bad.any():
                raise TypeError(f"{what}, got {_shown(index)} (the entry {values[bad][0].item()!r} is no integer)")
    else:
        raise TypeError(f"{what}, got {_shown(index)} (dtype {raw.dtype})")
    if len(values):
        low, high = (values.min(), values.max()) if isinstance(values, np.ndarray) else (min(values), max(values))
        if low < 0 or high >= 2**n_bits:
            raise ValueError(f"{what}, got {_shown(index)} (the entry {_item(low if low < 0 else high)!r} is outside)")


def _integer_entry(v, what: str, index):
    """One entry of an object index array as an int (``_check_index``)."""
    if isinstance(v, numbers.Integral) and not isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)) and np.isfinite(v) and v == np.floor(v):
        return int(v)
    raise TypeError(f"{what}, got {_shown(index)} (the entry {v!r} is no integer)")


def _check_bits(bits) -> None:
    """Concrete bits: an array of 0/1 values (ints, floats or bools; no strings or other objects)."""
    raw = np.asarray(bits, dtype=object) if isinstance(bits, (str, bytes)) else np.asarray(bits)
    allowed = "bits must be 0/1 values (ints, floats or bools)"
    if raw.dtype.kind == "O":
        flat = raw.reshape(-1)
        if not all(isinstance(v, numbers.Real) for v in flat):   # bools are Real
            raise TypeError(f"{allowed}, got {_shown(bits)}")
        bad = [v for v in flat if not (v == 0 or v == 1)]
    elif raw.dtype.kind in "biuf":
        flat = raw.reshape(-1)
        bad = flat[~((flat == 0) | (flat == 1))]
    else:
        raise TypeError(f"{allowed}, got {_shown(bits)} (dtype {raw.dtype})")
    if len(bad):
        raise ValueError(f"bits must be 0/1 values, got {_shown(bits)} (the entry {_item(bad[0])!r} is neither 0 nor 1)")


def _item(v):
    """A numpy scalar as its Python number (for messages)."""
    return v.item() if isinstance(v, np.generic) else v


def _shown(value, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


def _divide_correctly_rounded(numerator: jax.Array, divisor: int) -> jax.Array:
    """``numerator / divisor`` rounded once, as numpy divides, also under ``jit``.

    XLA rewrites a division by a constant or broadcast divisor into a product with the
    rounded reciprocal, ``x · fl(1/D)``, which can differ from ``fl(x/D)`` in the last bit
    (it would move compiled levels by an ulp from those of numpy's ``Δ``).  The divisor
    ``0·x + D`` (exactly ``D`` for finite ``x``) has ``x``'s shape and is no constant, so the
    division stays a true division; its derivative in ``x`` is ``1/D``."""
    return numerator / (0.0 * numerator + divisor)


def _as_bound_array(name: str, value) -> jax.Array:
    """A bound as a float64 array of shape ``(n,)``, ``n ≥ 1`` (a scalar as ``(1,)``); a concrete
    one must be finite, a traced one is checked for its shape and type only."""
    if all(is_concrete(part) for part in jax.tree_util.tree_leaves(value)):  # also a tuple of tracers
        arr = np.atleast_1d(real_values(name, value))
        if arr.ndim != 1 or arr.size == 0:
            raise ValueError(f"{name} must be a scalar or a 1-D sequence, got {value!r}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {value!r}")
        return jnp.asarray(arr)
    arr = jnp.asarray(value)
    if jnp.iscomplexobj(arr) or arr.dtype == jnp.bool_:
        raise TypeError(f"{name} must be real, got a traced {arr.dtype} array")
    arr = jnp.atleast_1d(arr.astype(jnp.float64))
    if arr.ndim != 1 or arr.shape[0] == 0:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got a traced array of shape "
                         f"{tuple(jnp.shape(value))}")
    return arr


def _check_bounds(lo: np.ndarray, hi: np.ndarray) -> None:
    """Concrete bounds: ``u_min < u_max`` and a finite ``u_max − u_min`` for every input."""
    for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist())):
        if not a < b:
            raise ValueError(f"u_min must be < u_max for every input; input {i} has "
                             f"u_min={a}, u_max={b}")
        if not np.isfinite(b - a):
            raise ValueError(f"u_max - u_min must be a finite number (the grid's step); input {i} has "
                             f"u_min={a}, u_max={b}")


def _check_resolution(lo: np.ndarray, hi: np.ndarray, bits: int) -> None:
    """Concrete bounds: the step ``Δ`` moves both ends in float64 (``2^M`` distinct levels)."""
    for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist())):
        step = (b - a) / (2**bits - 1)
        if not (a + step > a and b - step < b):
            raise ValueError(f"input {i}: [u_min, u_max] = [{a}, {b}] is too narrow for {2**bits} distinct "
                             f"levels in float64")
