"""Integer QUBOs: the scaled, rounded windows the arithmetic oracles compute exactly.

``to_integer`` scales ``L(b) = bᵀQb + qᵀb + c`` by ``s`` and rounds:
``L̃(b) = Σ_{i<j} U_ij b_i b_j + Σ_j v_j b_j + w`` with integers
``U_ij = round(s (Q_ij + Q_ji))``, ``v_j = round(s (Q_jj + q_j))``, ``w = round(s c)``;
it reports ``s``, the worst rounding error ``max_b |L̃(b)/s − L(b)|`` and whether
the argmin set survives (by enumeration up to 24 bits; above that both are
reported as unchecked: NaN and ``None``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quantgraph.model.encoding import bits_from_index

class IntegerQubo(NamedTuple):
    """``L̃(b) = Σ_{i<j} U_ij b_i b_j + vᵀb + w`` (integers) with ``L̃ ≈ s·L``."""

    U: np.ndarray
    v: np.ndarray
    w: int
    scale: float
    max_error: float            # NaN when not checked (more than 24 bits)
    argmin_preserved: bool | None   # the rounded and exact minimisers are the same set; None: not checked

    @property
    def n_bits(self) -> int:
        return self.v.shape[0]

    def costs(self) -> np.ndarray:
        """Every string's integer cost (exact integer arithmetic)."""
        bits = _every_string(self.n_bits)
        return np.einsum("si,ij,sj->s", bits, self.U, bits) + bits @ self.v + self.w

    def bounds(self) -> tuple[int, int]:
        """Lower and upper bounds of ``L̃`` from the signs of its coefficients."""
        coeffs = np.concatenate([self.U[np.triu_indices(self.n_bits, 1)], self.v])
        return int(self.w + coeffs[coeffs < 0].sum()), int(self.w + coeffs[coeffs > 0].sum())


def _every_string(n: int) -> np.ndarray:
    """``(2**n, n)`` int64 bits of every string (``model.encoding``'s decoding)."""
    return np.asarray(bits_from_index(np.arange(2**n), n), dtype=np.int64)


def to_integer(qubo, scale: float | None = None, max_coefficient: int = 2**8) -> IntegerQubo:
    """Scale and round a real QUBO to integers.

    Args:
      qubo: a ``quantgraph.Qubo`` (or ``(Q, q, c)``).
      scale: ``s``; ``None`` picks ``max_coefficient / max |coefficient|``.
      max_coefficient: the largest integer coefficient when ``scale`` is ``None``.
    """
    Q, q, c = (np.asarray(x, dtype=np.float64) for x in qubo)
    n = q.shape[0]
    pair = np.triu(Q + Q.T, 1)
    lin = q + np.diag(Q)
    if scale is None:
        biggest = max(np.abs(pair).max(initial=0.0), np.abs(lin).max(initial=0.0))
        scale = max_coefficient / biggest if biggest > 0 else 1.0
    if not (math.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a finite number > 0, got {scale}")
    U = np.rint(scale * pair).astype(np.int64)
    v = np.rint(scale * lin).astype(np.int64)
    w = int(np.rint(scale * c))
    result = IntegerQubo(U, v, w, float(scale), math.nan, None)
    if n <= 24:
        bits = _every_string(n)
        exact = np.einsum("si,ij,sj->s", bits, Q, bits) + bits @ q + c
        rounded = result.costs()
        error = float(np.max(np.abs(rounded / scale - exact)))
        # the same minimisers, exactly: rounding that moves the argmin, or makes a tie, is not preserved
        # (exact ties are equal costs up to the einsum's rounding, 1e-12 of the costs' size)
        tie = 1e-12 * max(1.0, float(np.max(np.abs(exact))))
        preserved = set(np.flatnonzero(rounded == rounded.min())) == set(
            np.flatnonzero(exact <= exact.min() + tie))
        result = result._replace(max_error=error, argmin_preserved=bool(preserved))
    return result


def value_register_width(qubo: IntegerQubo, threshold: int) -> int:
    """Qubits that hold every ``L̃(b) − τ`` in two's complement without wrapping."""
    low, high = qubo.bounds()
    low, high = low - threshold, high - threshold
    width = 1
    while not (-(2 ** (width - 1)) <= low and high <= 2 ** (width - 1) - 1):
        width += 1
    return width
