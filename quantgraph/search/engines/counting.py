"""The counting engine: exact ideal-device GroverMin without sorting (``search.chunked``).

The analytic process depends on the costs only through ``t = #{L < τ}`` and
through uniform draws inside the marked and the unmarked set.  This engine
keeps, per threshold, the cumulative counts of marked strings over rows of
``ROW`` strings (one counting pass, done once per improvement); the ``k``-th
marked (or unmarked) string in index order is then a binary search over the
rows and a scan of one row.  GroverMin runs it in chunks of rounds between
improvements (``search.chunked``), so a batch under ``vmap`` pays one counting
pass per improvement, not a sort per window or a pass per round.  Its outcome
distribution is the analytic engine's exactly; the strings it draws for the
same key are not (a rank among the marked strings in index order, not in cost
order).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from quantgraph.search.engines.base import Engine

ROW = 16  # strings per row of the cumulative counts


class MarkedSet(NamedTuple):
    """``{s : L(s) < τ}`` as cumulative counts over rows: ``cumulative[i]`` marked strings in rows ``0 … i``."""

    threshold: jax.Array
    cumulative: jax.Array

    @property
    def count(self) -> jax.Array:
        """``t``."""
        return self.cumulative[-1].astype(jnp.int64)


def _rows(costs):
    return costs.reshape(-1, min(ROW, costs.shape[0]))


def marked_set(costs: jax.Array, threshold) -> MarkedSet:
    """One counting pass: the row counts of ``costs < τ`` and their prefix sums."""
    threshold = jnp.asarray(threshold, jnp.float64)  # compared in float64, as in draw
    counts = jnp.sum(_rows(costs) < threshold, axis=1, dtype=jnp.int32)
    return MarkedSet(threshold, jnp.cumsum(counts, dtype=jnp.int64))  # t may pass 2**31


def draw(costs: jax.Array, marked: MarkedSet, ranks: jax.Array, inside: bool) -> jax.Array:
    """Indices of the strings of rank ``ranks`` (any shape, each in ``[0, t)`` for ``inside``, else
    in ``[0, N − t)``) among the marked (``inside``) or unmarked strings, in index order."""
    return CostTable(costs).draw(marked, ranks, inside)[0]


def draw_from_rows(marked: MarkedSet, width: int, row_costs, ranks: jax.Array, inside: bool):
    """``draw`` for strings grouped in rows of ``width``, ``row_costs(rows)`` giving each row's
    costs (``rows.shape + (width,)``): the indices drawn and their costs.  ``O(log rows + width)``
    per rank: a binary search over the cumulative counts (the unmarked ones computed at its probes)."""
    cumulative = marked.cumulative
    n_rows = cumulative.shape[0]
    ranks = ranks.astype(cumulative.dtype)

    def through(row):  # strings of the drawn kind in rows 0 … row
        return cumulative[row] if inside else (row + 1) * width - cumulative[row]

    low, high = jnp.zeros_like(ranks), jnp.full_like(ranks, n_rows - 1)
    for _ in range(max(n_rows - 1, 1).bit_length()):  # the first row whose count through it exceeds the rank
        middle = (low + high) // 2
        right = through(middle) <= ranks
        low, high = jnp.where(right, middle + 1, low), jnp.where(right, high, middle)
    row = low
    before = jnp.where(row > 0, through(jnp.maximum(row - 1, 0)), 0)
    costs = row_costs(row)
    hit = costs < marked.threshold
    hit = hit if inside else ~hit
    column = jnp.argmax(jnp.cumsum(hit, axis=-1) == (ranks - before + 1)[..., None], axis=-1)
    return row.astype(jnp.int64) * width + column, jnp.take_along_axis(costs, column[..., None], axis=-1)[..., 0]


class CostTable(NamedTuple):
    """The costs in memory as GroverMin's source of marked sets and draws (``search.chunked``)."""

    costs: jax.Array

    @property
    def n_total(self) -> int:
        return self.costs.shape[0]

    def marked_set(self, threshold, previous: MarkedSet | None = None) -> MarkedSet:
        return marked_set(self.costs, threshold)

    def draw(self, marked: MarkedSet, ranks: jax.Array, inside: bool):
        rows = _rows(self.costs)
        return draw_from_rows(marked, rows.shape[1], lambda row: rows[row], ranks, inside)

    def costs_at(self, index: jax.Array) -> jax.Array:
        return self.costs[index]

    def any_nan(self) -> jax.Array:
        return jnp.any(jnp.isnan(self.costs))

    def argmin(self) -> tuple[jax.Array, jax.Array]:
        """The first index of the least cost and that cost (a NaN, if any, is the least)."""
        best = jnp.argmin(self.costs)
        return best, self.costs[best]


@dataclasses.dataclass(frozen=True)
class Counting(Engine):
    """Exact for the ideal device: a counting pass per improvement, ``O(log N)`` per draw, no sort."""

    name = "counting"
    bytes_per_string = 24   # costs, the NaN-free copy, the pass's temporaries (row counts: 1/4 byte)
    vmap_bits = None        # branch-free: nothing runs twice under vmap

    def prepare(self, costs, extra=None):
        super().prepare(costs, extra)
        return costs

    def count(self, data, threshold):
        return marked_set(data, threshold).count

    def sample(self, data, key, threshold, rotations, marked_count):
        raise NotImplementedError("the counting engine measures inside search.chunked's rounds "
                                  "(GroverMin calls it there), not one round at a time")
