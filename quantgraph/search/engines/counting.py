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
    costs (``rows.shape + (width,)``): the indices drawn and their costs."""
    cumulative = marked.cumulative
    if not inside:
        cumulative = jnp.arange(1, cumulative.shape[0] + 1, dtype=cumulative.dtype) * width - cumulative
    ranks = ranks.astype(cumulative.dtype)
    row = jnp.minimum(jnp.searchsorted(cumulative, ranks, side="right", method="scan_unrolled"),
                      cumulative.shape[0] - 1)
    before = jnp.where(row > 0, cumulative[jnp.maximum(row - 1, 0)], 0)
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
