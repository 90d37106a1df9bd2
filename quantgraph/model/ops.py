"""The array namespace the model's equations are written on, so that each system
and cost is written once and serves JAX arrays and CasADi symbols alike.

A system's ``step(x, u, ops)`` and a cost's ``stage(x, u, k, ops)`` /
``terminal(x, ops)`` use only these operations and the usual arithmetic;
``JAX_OPS`` is the default, and ``references.continuous`` passes CasADi's with
the model's arrays as numpy (``numeric_twin``), so the CasADi optima optimise the
very equations the JAX kernels evaluate.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


class MathOps(NamedTuple):
    """The elementary operations an equation may use besides ``+ − * / **`` and indexing."""

    sin: Callable
    cos: Callable
    stack: Callable   # a list of scalars -> a vector (a CasADi column)
    matvec: Callable  # (M, v) -> M v
    quad: Callable    # (d, W) -> dᵀ W d


JAX_OPS = MathOps(jnp.sin, jnp.cos, jnp.stack, jnp.matmul, lambda d, W: d @ W @ d)


def numeric_twin(tree):
    """``tree`` (a system or cost pytree) with every array leaf as numpy and every
    scalar leaf as a Python float: leaves that mix with CasADi symbols."""
    def leaf(value):
        arr = np.asarray(value, dtype=np.float64)
        return float(arr) if arr.ndim == 0 else arr

    return jax.tree.map(leaf, tree)
