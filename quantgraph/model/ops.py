"""The array namespace the model's equations are written on, so that each system
and cost is written once and serves JAX arrays and CasADi symbols alike.

A system's ``step(x, u, ops)`` and a cost's ``stage(x, u, k, ops)`` /
``terminal(x, ops)`` use only these operations and the usual arithmetic;
``JAX_OPS`` is the default, and ``references.continuous`` passes CasADi's with
the model's arrays as numpy (``numeric_twin``), so the CasADi optima optimise the
very equations the JAX kernels evaluate.  ``trace_user`` traces such a user equation
once on abstract values, as the solver's ``jit`` will, and names it when it fails;
``check_indexing`` runs it once to refuse an index past the end of ``x`` or ``u``.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class MathOps(NamedTuple):
    """The elementary operations an equation may use besides ``+ − * / **`` and indexing:
    elementwise ``sin``, ``cos``, ``exp``, ``tanh``, ``sqrt``, ``abs``, ``atan2(y, x)``,
    ``clip(x, low, high)`` and ``where(condition, a, b)`` (the choice an ``if`` on a state would make,
    which a traced equation cannot); ``stack`` (a list of scalars to a vector), ``matvec(M, v) = M v``
    and ``quad(d, W) = dᵀ W d``.  ``JAX_OPS`` (``quantgraph.JAX_OPS``) holds JAX's; the CasADi
    reference passes CasADi's, so an equation written on ``ops`` serves both.

    Examples:
        An equation written on ``ops`` runs on JAX's operations by default and, unchanged, on
        any other set, here NumPy's:

        >>> import numpy as np
        >>> import quantgraph as qg
        >>> def swing(x, ops=qg.JAX_OPS):
        ...     return ops.stack([x[0] + 0.1 * x[1], x[1] - 0.1 * ops.sin(x[0])])
        >>> numpy_ops = qg.MathOps(sin=np.sin, cos=np.cos, stack=np.stack, matvec=np.matmul,
        ...                        quad=lambda d, W: d @ W @ d, exp=np.exp, tanh=np.tanh, sqrt=np.sqrt,
        ...                        abs=np.abs, atan2=np.arctan2, clip=np.clip, where=np.where)
        >>> [round(float(v), 6) for v in swing(np.array([0.5, 1.0]))]
        [0.6, 0.952057]
        >>> [round(float(v), 6) for v in swing(np.array([0.5, 1.0]), ops=numpy_ops)]
        [0.6, 0.952057]
        >>> float(qg.JAX_OPS.quad(np.array([1.0, 2.0]), np.eye(2)))   # dᵀ W d
        5.0
    """

    sin: Callable
    cos: Callable
    stack: Callable   # a list of scalars -> a vector (a CasADi column)
    matvec: Callable  # (M, v) -> M v
    quad: Callable    # (d, W) -> dᵀ W d
    exp: Callable
    tanh: Callable
    sqrt: Callable
    abs: Callable
    atan2: Callable   # (y, x) -> the angle of (x, y)
    clip: Callable    # (x, low, high) -> min(max(x, low), high)
    where: Callable   # (condition, a, b) -> a where condition holds, else b


JAX_OPS = MathOps(jnp.sin, jnp.cos, jnp.stack, jnp.matmul, lambda d, W: d @ W @ d,
                  jnp.exp, jnp.tanh, jnp.sqrt, jnp.abs, jnp.arctan2, jnp.clip, jnp.where)
"""JAX's operations: the default ``ops`` of every ``step`` and cost (``def step(self, x, u, ops=qg.JAX_OPS)``)."""


def numeric_twin(tree):
    """``tree`` (a system or cost pytree) with every array leaf as numpy and every
    scalar leaf as a Python float: leaves that mix with CasADi symbols."""
    def leaf(value):
        arr = np.asarray(value, dtype=np.float64)
        return float(arr) if arr.ndim == 0 else arr

    return jax.tree.map(leaf, tree)


TRACER_ERRORS = (jax.errors.ConcretizationTypeError, jax.errors.TracerIntegerConversionError,
                 jax.errors.TracerArrayConversionError)


def trace_user(where: str, fn: Callable, args: tuple, inputs: str):
    """``jax.eval_shape(fn, *args)``: a user's equation (``where``, e.g. ``"Pendulum.step"``)
    traced once on abstract values (shapes and dtypes, no values), as the solver's ``jit``
    traces it.  What it raises is re-raised naming ``where`` and its ``inputs`` (words),
    chained ``from`` the original: a Python ``if``/``bool()``/``float()``/numpy call on a
    traced value (JAX's ``TracerBoolConversionError``, ``ConcretizationTypeError``, …) as a
    ``TypeError`` with the advice to use ``ops.where``; anything else as a ``ValueError``
    (from a ``ValueError``, ``IndexError``/``KeyError`` or ``ArithmeticError``) or a ``TypeError``."""
    key = _abstract_key(fn, args)
    if key is not None and key in _TRACED:
        return _TRACED[key]
    try:
        out = jax.eval_shape(fn, *args)
    except TRACER_ERRORS as err:
        raise TypeError(
            f"{where} uses the value of a traced array in Python (an if, while, and/or, bool(), int(), "
            "float(), or a numpy/math function on it): the solver compiles it with jax.jit, where "
            f"{inputs} and the fields are traced and have no value. Choose with ops.where(condition, a, b) "
            "(jnp.where in JAX, if_else in CasADi) instead of an if, and compute with ops instead of numpy or "
            "math; "
            f"JAX said: {_first_line(err)}") from err
    except Exception as err:  # whatever the user's code raises while traced
        kind = ValueError if isinstance(err, (ValueError, LookupError, ArithmeticError)) else TypeError
        raise kind(f"{where} failed when traced on {inputs}: {type(err).__name__}: {_first_line(err)}") from err
    if key is not None:
        if len(_TRACED) >= 1024:
            _TRACED.clear()
        _TRACED[key] = out
    return out


_TRACED: dict = {}  # (fn, treedef, leaf avals) -> output shapes: a trace depends on nothing else


def _abstract_key(fn: Callable, args: tuple):
    """What ``jax.eval_shape(fn, *args)`` depends on: ``fn``, the pytree structure of ``args`` (the
    classes and static fields) and each leaf's shape, dtype and weak type; ``None`` when that is
    not hashable."""
    leaves, tree = jax.tree.flatten(args)
    try:
        key = (fn, tree, tuple(jax.typeof(leaf) for leaf in leaves))  # shape, dtype, weak type
        hash(key)
        return key
    except (TypeError, ValueError):
        return None


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


_INDEXED: dict = {}  # _abstract_key -> the compiled index-checked function


def check_indexing(where: str, fn: Callable, args: tuple, advice: str) -> None:
    """Run ``fn(*args)`` once, compiled with ``checkify``'s index checks, and refuse an index past
    the end of an array, which JAX clamps silently (``u[1]`` of a one-input ``u`` reads ``u[0]``):
    a ``ValueError`` naming ``where`` with ``advice``.  Traced leaves are replaced by zeros of
    their shape (a static index does not depend on the values); where ``checkify`` cannot
    instrument ``fn``, nothing is checked (``trace_user`` has traced it already)."""
    from jax.experimental import checkify

    args = jax.tree.map(lambda a: np.zeros(np.shape(a), jnp.result_type(a)) if isinstance(a, jax.core.Tracer) else a,
                        args)
    key = _abstract_key(fn, args)
    try:
        compiled = _INDEXED.get(key) if key is not None else None
        if compiled is None:
            compiled = jax.jit(checkify.checkify(fn, errors=checkify.index_checks)).lower(*args).compile()
            if key is not None:
                if len(_INDEXED) >= 256:
                    _INDEXED.clear()
                _INDEXED[key] = compiled
        message = compiled(*args)[0].get()
    except Exception:  # checkify's limits (an unsupported primitive): not the user's error
        return
    if message:
        detail = message.strip().split(": index")[0] if "Tracer" in message else message.strip()
        raise ValueError(f"{where} indexes past the end of an array ({detail}); JAX does not refuse that, it "
                         f"silently reads the last entry instead. {advice}")
