"""Argument checks shared by the public constructors, and the pytree helper.

Every check names the argument, the value it got and what is allowed.
Checks on values (finiteness, ranges) run only on concrete arrays, so that the
same constructors work inside ``jit``/``grad``, where leaves are tracers.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


def is_concrete(x: Any) -> bool:
    """True when ``x`` holds values (not a JAX tracer)."""
    return not isinstance(x, jax.core.Tracer)


def real_numpy(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 numpy array; refuse ``None``, complex and non-numeric values."""
    if value is None:
        raise TypeError(f"{name} is required (a real number or array), got None")
    try:
        raw = np.asarray(value)
    except OverflowError:   # a Python int past int64 in a list
        raw = np.asarray(value, dtype=object)
    if np.iscomplexobj(raw):
        raise TypeError(f"{name} must be real, got a complex array {raw!r} (pass .real if that is meant)")
    try:
        return raw.astype(np.float64)
    except OverflowError:
        raise ValueError(f"{name} holds an integer too large for a float64 (above about 1.8e308), "
                         f"got {_shown(value)}") from None
    except (TypeError, ValueError) as err:
        raise TypeError(f"{name} must be a real array, got {value!r}") from err


def _shown(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


def as_float_array(name: str, value: Any, ndim: int | tuple[int, ...] | None = None) -> jax.Array:
    """``value`` as a float64 JAX array; refuse NaN/inf, complex, non-numbers (strings and bools too:
    ``real_values``' rule), wrong ndim."""
    if is_concrete(value):
        arr = real_values(name, value)
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite (no NaN or inf), got {arr!r}")
        out = jnp.asarray(arr)
    else:
        if jnp.iscomplexobj(value):
            raise TypeError(f"{name} must be real, got a traced {value.dtype} array")
        out = jnp.asarray(value, dtype=jnp.float64)
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if out.ndim not in allowed:
            raise ValueError(
                f"{name} must have {' or '.join(map(str, allowed))} dimensions, "
                f"got shape {tuple(out.shape)}")
    return out


EXACT_INTEGER = 2**53   # every integer of magnitude at most this is a float64 exactly


def real_values(name: str, value: Any, exact_integers: bool = False) -> np.ndarray:
    """``value`` as a float64 numpy array by the rule of every graph weight (``graphs.dag.real_number``):
    numbers (Python and numpy ints and floats, ``fractions.Fraction``) and arrays of integers or floats;
    ``None``, strings, bytes, bools, complex numbers and other objects are a ``TypeError`` naming ``name``
    (``real_numpy`` reads ``"1"`` as 1 and ``True`` as 1; this refuses them).  An object array (or a list
    holding ints past int64) is read entry by entry.  An int past float64's range, or a finite long double
    that overflows it, is a ``ValueError``.  With ``exact_integers`` an integer float64 cannot hold exactly
    (``|v| > 2**53`` and not a float64: ``2**53 + 1``) is a ``ValueError`` naming the first one, where
    ``float`` would round it silently (a table of integer costs then ties or reorders).  No finiteness or
    subnormal check: the callers decide."""
    if value is None:
        raise TypeError(f"{name} is required (a real number or array), got None")
    if isinstance(value, (str, bytes)):
        raise TypeError(f"{name} must be a real number or array, got the string {_shown(value)}")
    try:
        raw = np.asarray(value)
    except OverflowError:   # a Python int past int64 in a list
        raw = np.asarray(value, dtype=object)
    except ValueError as err:   # a ragged nesting
        raise ValueError(f"{name} must be a real number or a rectangular array of them, got {_shown(value)} "
                         f"({err})") from None
    kind = raw.dtype.kind
    if kind == "V" and jnp.issubdtype(raw.dtype, jnp.floating):
        kind = "f"   # bfloat16 and JAX's other small floats (ml_dtypes)
    if kind == "O":
        flat = [_real_entry(f"{name}{_at(raw, k)}", v, exact_integers) for k, v in enumerate(raw.reshape(-1))]
        return np.array(flat, dtype=np.float64).reshape(raw.shape)
    if kind == "c":
        raise TypeError(f"{name} must be real, got a complex array {_shown(value)} (pass .real if that is meant)")
    if kind == "b":
        raise TypeError(f"{name} must be real numbers, got booleans {_shown(value)} (True/False are no numbers "
                        "here: pass ints or floats, e.g. .astype(float))")
    if kind not in "iuf":
        what = "strings" if kind in "US" else f"dtype {raw.dtype}"
        raise TypeError(f"{name} must be real numbers (ints or floats), got {what}: {_shown(value)}")
    with np.errstate(over="ignore"):
        out = raw.astype(np.float64)
    if kind == "f" and raw.dtype.itemsize > 8:
        lost = np.flatnonzero(np.isinf(out).reshape(-1) & np.isfinite(raw).reshape(-1))   # a long double past float64
        if lost.size:
            k = int(lost[0])
            raise ValueError(f"{name}{_at(raw, k)} is {raw.reshape(-1)[k]!r}, too large for a float64 (above about "
                             "1.8e308)")
    if isinstance(value, (list, tuple)):
        # numpy reads a bool mixed with numbers as 0/1, and rounds a Python int mixed with floats: find them
        flat = np.asarray(value, dtype=object).reshape(-1)
        if flat.size == out.size:
            for k, v in enumerate(flat):
                if isinstance(v, (bool, np.bool_)) or (exact_integers and kind == "f" and isinstance(v, int)
                                                       and abs(v) > EXACT_INTEGER):
                    _real_entry(f"{name}{_at(raw, k)}", v, exact_integers)
    if kind in "iu" and exact_integers and raw.dtype.itemsize >= 8:
        inexact = _inexact_integers(raw, out)
        if inexact.size:
            k = int(inexact[0])
            _refuse_inexact(f"{name}{_at(raw, k)}", int(raw.reshape(-1)[k]))
    return out


def _inexact_integers(raw: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Flat indices of the 64-bit integers ``raw`` whose float64 ``out`` is another number."""
    flat, rounded = raw.reshape(-1), out.reshape(-1)
    limit = raw.dtype.type(EXACT_INTEGER)
    big = (flat > limit) | (flat < -limit) if raw.dtype.kind == "i" else flat > limit   # in integers: no rounding
    if not big.any():
        return np.flatnonzero(big)
    top = 2.0**63 if raw.dtype.kind == "i" else 2.0**64   # the float64 past the type's range
    back = np.where(rounded < top, rounded, 0.0).astype(raw.dtype)
    return np.flatnonzero(big & ((rounded >= top) | (back != flat)))


def _at(raw: np.ndarray, k: int) -> str:
    return "" if raw.ndim == 0 else f"[{', '.join(str(int(i)) for i in np.unravel_index(k, raw.shape))}]"


def _refuse_inexact(subject: str, v: int) -> None:
    raise ValueError(f"{subject} is the integer {v}, which a float64 cannot hold exactly (integers are "
                     f"exact only up to 2**53 = {EXACT_INTEGER} in magnitude; it would become {float(v):.17g} "
                     "and tie with or reorder its neighbours): subtract a common offset, or pass floats if "
                     "rounding is meant")


def _real_entry(subject: str, v: Any, exact_integers: bool) -> float:
    """One entry (named ``subject``) of an object array by ``real_values``' rule."""
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
        complex_ = isinstance(v, numbers.Complex) and not isinstance(v, (bool, np.bool_, numbers.Real))
        why = ": it has an imaginary part (pass .real if that is meant)" if complex_ else ""
        raise TypeError(f"{subject} must be a real number (an int, a float or a Fraction; not a bool or a string), "
                        f"got {_shown(v)} ({type(v).__name__}){why}")
    try:
        out = float(v)
    except OverflowError:
        raise ValueError(f"{subject} is {_shown(v)}, too large for a float64 (above about 1.8e308)") from None
    if exact_integers and isinstance(v, (int, np.integer)) and int(v) != out:
        _refuse_inexact(subject, int(v))
    return out


def as_real_array(name: str, value: Any, ndim: int | tuple[int, ...] | None = None,
                  exact_integers: bool = False) -> jax.Array:
    """``as_float_array`` by ``real_values``' rule: strings, bools and other non-numbers refused (a traced
    ``value``: complex and bool dtypes), then NaN/inf and a wrong ``ndim``; ``exact_integers`` as in
    ``real_values``."""
    if value is None or all(is_concrete(part) for part in jax.tree_util.tree_leaves(value)):
        value = real_values(name, value, exact_integers)
    else:
        value = jnp.asarray(value)   # a tracer, or a tuple holding one
        if value.dtype == jnp.bool_:
            raise TypeError(f"{name} must be real numbers, got a traced bool array")
    return as_float_array(name, value, ndim)


SMALLEST_NORMAL = float(np.finfo(np.float64).tiny)   # 2.2e-308: XLA on CPU flushes smaller magnitudes to 0


def check_normal(name: str, value: Any) -> None:
    """Refuse a concrete ``value`` with a nonzero entry of magnitude below float64's smallest
    normal (``SMALLEST_NORMAL``): XLA on CPU flushes such subnormals to zero, so the computation
    would use another number than the one given (a QUBO coefficient ``-1e-320`` would tie with 0)."""
    if not is_concrete(value):
        return
    dtype = getattr(value, "dtype", None)
    kind = np.dtype(dtype) if dtype is not None and np.dtype(dtype) in (np.float16, np.float32) else np.dtype(np.float64)
    tiny = SMALLEST_NORMAL if kind == np.float64 else float(np.finfo(kind).tiny)
    arr = np.asarray(value, dtype=np.float64)
    small = (arr != 0) & (np.abs(arr) < tiny)
    if small.any():
        where = "" if arr.ndim == 0 else f" at index {tuple(int(i) for i in np.argwhere(small)[0])}"
        raise ValueError(f"{name} has a subnormal entry {float(arr[small].flat[0])!r}{where} (nonzero, magnitude below "
                         f"{kind.name}'s smallest normal {tiny:.3g}), which XLA flushes to 0 on CPU: "
                         "rescale the problem (every entry by one factor) or write 0")


QUBO_SMALLEST = 2.0**-970   # ≈ 1.0e-292: a QUBO coefficient's smallest allowed nonzero magnitude
QUBO_TINY_REASON = ("sums of QUBO coefficients this small can fall below float64's normal range (2.2e-308), "
                    "which XLA flushes to 0 on CPU; rescale the problem (every coefficient by one factor) or write 0")


def check_qubo_coefficients(name: str, value: Any) -> None:
    """Refuse a concrete ``value`` with a nonzero entry of magnitude below ``2**-970`` (``QUBO_SMALLEST``).

    Why this bound: a float64 of magnitude ``≥ 2**-970`` has an ulp ``≥ 2**-970·2**-52 = 2**-1022``, so
    it is an integer multiple of ``2**-1022`` (the smallest normal).  A sum or difference of such
    multiples is one too, and so is its rounding (below ``2**-970`` it is exact; above, a float of that
    range).  A QUBO cost ``Σ b_i b_j Q_ij + Σ b_i q_i + c`` with ``b`` binary sums such coefficients
    (products with 0/1 are exact), so it is 0 or of magnitude ``≥ 2**-1022``: never subnormal, which
    XLA on CPU would flush to 0 (``check_normal`` alone does not suffice: ``-3e-308 + 2.99e-308``)."""
    if not is_concrete(value):
        return
    arr = np.asarray(value, dtype=np.float64)
    small = (arr != 0) & (np.abs(arr) < QUBO_SMALLEST)
    if small.any():
        where = "" if arr.ndim == 0 else f" at index {tuple(int(i) for i in np.argwhere(small)[0])}"
        v = float(arr[small].flat[0])
        raise ValueError(f"{name} has a {'subnormal' if abs(v) < SMALLEST_NORMAL else 'tiny'} entry {v!r}{where} "
                         f"(nonzero, magnitude below 2**-970 ≈ {QUBO_SMALLEST:.3g}): {QUBO_TINY_REASON}")


QUBO_MAX_MAGNITUDE = 1e300   # |c| + Σ|q| + Σ|Q| below this: no string's cost overflows (interop's LP rule)


def check_qubo_magnitude(Q: Any, q: Any, c: Any, what: str = "the QUBO") -> None:
    """Refuse concrete coefficients whose magnitudes ``S = |c| + Σ|q| + Σ|Q|`` reach
    ``QUBO_MAX_MAGNITUDE`` (1e300, the LP reader's bound): every string's cost, and every partial
    sum the kernels form on the way (a subset of the same terms), is at most ``S`` in magnitude up to
    rounding, so below the bound nothing overflows float64 (at ``1.8e308`` a cost would become
    ``±inf``, or ``NaN`` where two infinities meet, and the argmin would move)."""
    if not all(is_concrete(part) for part in (Q, q, c)):
        return
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(sum(np.abs(np.asarray(part, dtype=np.float64)).sum() for part in (Q, q, c)))
    if not total < QUBO_MAX_MAGNITUDE:
        raise ValueError(f"{what}: the coefficients' magnitudes |c| + Σ|q| + Σ|Q| sum to {total:g}; a string's "
                         f"cost could overflow (the sum must stay below {QUBO_MAX_MAGNITUDE:g}): rescale the problem "
                         "(every coefficient by one factor)")


def check_pytree(name: str, obj: Any, advice: str) -> list:
    """``obj``'s leaves; refuse an ``obj`` that is no JAX pytree (JAX takes it for one leaf), which the
    solver cannot compile over (``name``: what it is, ``advice``: how to make it one)."""
    leaves = jax.tree.leaves(obj)
    if any(leaf is obj for leaf in leaves):
        raise TypeError(f"{name} must be a JAX pytree so that the solver can compile over it; "
                        f"{type(obj).__name__} is not: {advice}")
    return leaves


def check_shape(name: str, arr: jax.Array, shapes: tuple[tuple[int, ...], ...]) -> None:
    if tuple(arr.shape) not in shapes:
        raise ValueError(
            f"{name} must have shape {' or '.join(map(str, shapes))}, got {tuple(arr.shape)}")


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]`` (a 0-d integer array counts); bools and floats are refused."""
    value = _scalar(value)
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        upper = "" if high is None else f" and <= {high}"
        raise ValueError(f"{name} must be >= {low}{upper}, got {value}")
    return value


def _scalar(value: Any) -> Any:
    """A concrete 0-d numpy/JAX array as its numpy scalar; anything else unchanged."""
    if isinstance(value, (np.ndarray, jax.Array)) and is_concrete(value) and np.ndim(value) == 0:
        return np.asarray(value)[()]
    return value


def check_number(name: str, value: Any, low: float | None = None, high: float | None = None,
                 low_open: bool = False) -> float:
    """``value`` as a finite float in ``[low, high]`` (``(low, high]`` with ``low_open``);
    Python and numpy numbers and 0-d arrays accepted, bools and strings refused."""
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:
        raise ValueError(f"{name} must be a finite number, got an integer too large for a float64: "
                         f"{_shown(value)}") from None
    below = low is not None and (value <= low if low_open else value < low)
    if not math.isfinite(value) or below or (high is not None and value > high):
        lo = "" if low is None else f"{'>' if low_open else '>='} {low:g}"
        hi = "" if high is None else f"<= {high:g}"
        allowed = " and ".join(p for p in (lo, hi) if p) or "finite"
        raise ValueError(f"{name} must be a finite number {allowed}, got {value!r}")
    return value


MEMORY_VARIABLE = "QUANTGRAPH_MAX_BYTES"


def memory_limit_bytes() -> int:
    """Bytes one computation may occupy: ``QUANTGRAPH_MAX_BYTES`` or half of RAM."""
    text = os.environ.get(MEMORY_VARIABLE, "").strip()
    if text:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value >= 1):
            raise ValueError(f"the environment variable {MEMORY_VARIABLE} must be a positive, finite number "
                             f"of bytes (e.g. 8e9), got {text!r}")
        return int(value)
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - exotic OS
        total = 8 * 2**30
    return total // 2


def check_window_size(n_bits: int, bytes_per_string: int, what: str,
                      advice: str = "Use fewer bits or a shorter control horizon") -> None:
    """Refuse, before allocating, a window of ``2**n_bits`` strings that does not fit."""
    if n_bits > 62:
        raise ValueError(f"{what}: {n_bits} bits is more than the 62 an index can hold")
    need = (2**n_bits) * bytes_per_string
    limit = memory_limit_bytes()
    if need > limit:
        raise ValueError(
            f"{what}: a window of {n_bits} bits has 2**{n_bits} strings and needs "
            f"{format_bytes(need)} ({bytes_per_string} bytes per string); the limit is {format_bytes(limit)} "
            f"(half the RAM, or {MEMORY_VARIABLE}). {advice} "
            f"(at most {int(math.log2(max(limit // bytes_per_string, 1)))} bits fit)")


def check_key(key: Any, batch: bool = False) -> jax.Array:
    """A PRNG key (``batch``: a non-empty 1-D batch of them), typed or legacy ``uint32[2]``."""
    want = ("keys must be a batch of PRNG keys, e.g. jax.random.split(jax.random.key(seed), n)" if batch
            else "key must be jax.random.key(seed)")
    if batch and isinstance(key, (list, tuple)) and key and all(isinstance(k, (jax.Array, np.ndarray)) for k in key):
        try:
            key = jnp.stack([jnp.asarray(k) for k in key])
        except (TypeError, ValueError):
            raise TypeError(f"{want}, got a list of arrays that do not stack") from None
    if not isinstance(key, (jax.Array, np.ndarray)):
        raise TypeError(f"{want}, got {type(key).__name__} {key!r}")
    dims = 1 if batch else 0
    if jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        ok = key.ndim == dims
    else:  # a legacy raw key: uint32 pairs
        ok = key.dtype == np.uint32 and key.ndim == dims + 1 and key.shape[-1] == 2
    if ok and batch and key.shape[0] == 0:
        raise ValueError(f"keys is an empty batch (shape {tuple(key.shape)}, e.g. jax.random.split(key, 0)): "
                         "pass at least one key")
    if not ok:
        traced = "a traced array" if isinstance(key, jax.core.Tracer) else "an array"
        raise TypeError(f"{want}, got {traced} of dtype {key.dtype} and shape {tuple(key.shape)}")
    return key if isinstance(key, jax.core.Tracer) else jnp.asarray(key)


def format_bytes(n: int) -> str:
    """``n`` bytes in words: exact below 1 MiB, else GiB to three digits."""
    return f"{n} bytes" if n < 2**20 else f"{n / 2**30:.3g} GiB"


def pytree_dataclass(cls=None, *, meta: tuple[str, ...] = ()):
    """Frozen dataclass registered as a pytree; fields in ``meta`` are static.

    Unflattening bypasses ``__init__`` so validation in ``__post_init__`` runs
    only when a user builds the object, never on tracers JAX rebuilds it from.
    """

    def wrap(klass):
        klass = dataclasses.dataclass(frozen=True, eq=False)(klass)
        names = [f.name for f in dataclasses.fields(klass)]
        data = [n for n in names if n not in meta]

        def flatten(obj):
            children = tuple(getattr(obj, n) for n in data)
            aux = tuple(getattr(obj, n) for n in meta)
            return children, aux

        def unflatten(aux, children):
            obj = object.__new__(klass)
            for n, v in zip(data, children):
                object.__setattr__(obj, n, v)
            for n, v in zip(meta, aux):
                object.__setattr__(obj, n, v)
            return obj

        jax.tree_util.register_pytree_node(klass, flatten, unflatten)
        return klass

    return wrap if cls is None else wrap(cls)


def set_field(obj, name: str, value) -> None:
    """Assign a field of a frozen dataclass from its ``__post_init__``."""
    object.__setattr__(obj, name, value)
