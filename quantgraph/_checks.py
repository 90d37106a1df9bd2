"""Argument checks shared by the public constructors, and the pytree helper.

Every check names the argument, the value it got and what is allowed.
Checks on values (finiteness, ranges) run only on concrete arrays, so that the
same constructors work inside ``jit``/``grad``, where leaves are tracers.
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np


def is_concrete(x: Any) -> bool:
    """True when ``x`` holds values (not a JAX tracer)."""
    return not isinstance(x, jax.core.Tracer)


def as_float_array(name: str, value: Any, ndim: int | tuple[int, ...] | None = None) -> jax.Array:
    """``value`` as a float64 JAX array; refuse NaN/inf, non-numbers, wrong ndim."""
    if is_concrete(value):
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise TypeError(f"{name} must be a real array, got {value!r}") from err
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite (no NaN or inf), got {arr!r}")
        out = jnp.asarray(arr)
    else:
        out = jnp.asarray(value, dtype=jnp.float64)
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if out.ndim not in allowed:
            raise ValueError(
                f"{name} must have {' or '.join(map(str, allowed))} dimensions, "
                f"got shape {tuple(out.shape)}")
    return out


def check_shape(name: str, arr: jax.Array, shapes: tuple[tuple[int, ...], ...]) -> None:
    if tuple(arr.shape) not in shapes:
        raise ValueError(
            f"{name} must have shape {' or '.join(map(str, shapes))}, got {tuple(arr.shape)}")


def check_int(name: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``; bools and floats are refused."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if value < low or (high is not None and value > high):
        upper = "" if high is None else f" and <= {high}"
        raise ValueError(f"{name} must be >= {low}{upper}, got {value}")
    return value


def check_window_options(prediction_horizon, terminal, control_horizon: int):
    """``(prediction_horizon, terminal)`` checked: ``None`` or an int ``≥ N_c``, and a bool."""
    if prediction_horizon is not None:
        prediction_horizon = check_int("prediction_horizon", prediction_horizon, control_horizon)
    if not isinstance(terminal, (bool, np.bool_)):
        raise TypeError(f"terminal must be True or False, got {terminal!r}")
    return prediction_horizon, bool(terminal)


def memory_limit_bytes() -> int:
    """Bytes a single window may occupy: ``QUANTGRAPH_MAX_BYTES`` or half of RAM."""
    env = os.environ.get("QUANTGRAPH_MAX_BYTES")
    if env:
        return int(float(env))
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # pragma: no cover - exotic OS
        total = 8 * 2**30
    return total // 2


def check_window_size(n_bits: int, bytes_per_string: int, what: str) -> None:
    """Refuse, before allocating, a window of ``2**n_bits`` strings that does not fit."""
    if n_bits > 62:
        raise ValueError(f"{what}: {n_bits} bits is more than the 62 an index can hold")
    need = (2**n_bits) * bytes_per_string
    limit = memory_limit_bytes()
    if need > limit:
        raise ValueError(
            f"{what}: a window of {n_bits} bits has 2**{n_bits} strings and needs "
            f"{_gib(need)} ({bytes_per_string} bytes per string); the limit is {_gib(limit)} "
            f"(half the RAM, or QUANTGRAPH_MAX_BYTES). Use fewer bits or a shorter "
            f"control horizon (at most {int(math.log2(max(limit // bytes_per_string, 1)))} bits fit)")


def _gib(n: int) -> str:
    return f"{n / 2**30:.3g} GiB"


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
