"""Exact simulation of Grover iterations ``G = D·O_τ`` on the uniform superposition.

The oracle marks ``{s : L(s) < τ}`` (``t`` strings of ``N``); ``D = 2|u⟩⟨u| − I``.
For a diagonal oracle the state stays in the plane of the uniform states over
the marked and the unmarked set, so after ``r`` iterations

    P(marked) = sin²((2r + 1) θ),   sin²θ = t / N,

and within each set the outcome is uniform (DESIGN.md §2).  Two engines:

* ``"analytic"``: a table of the costs prepared once; each measurement costs
  ``O(log N)`` (count ``t`` by binary search, draw the set, draw a uniform
  member).  Exact for the ideal device.
* ``"statevector"``: applies ``O_τ`` and ``D`` ``r`` times to a length-``N``
  real state (``O(N·r)``); the general engine and the cross-check.

For ``N > 2**16`` the analytic table avoids sorting all ``N`` costs (XLA's CPU
sort is slow): it keeps nested levels, each holding every cost below a pivot
(a sample quantile), 16× smaller than the one above, and sorts only the
deepest.  Counting ``t`` for a threshold above the deepest pivot scans the
smallest level that holds every marked cost; draws from such a level, and
draws of unmarked strings, are by rejection from uniform proposals, which is
exactly uniform.  The pivots only affect speed, never the distribution.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

SORTED_CAP_BITS = 16   # a table of at most 2**16 costs is sorted whole
LEVEL_RATIO_BITS = 4   # each level is 2**4 = 16x smaller than the one above
PROPOSALS = 64         # candidates per rejection-sampling batch
ENGINES = ("analytic", "statevector")


def marked_probability(marked: jax.Array, total: int, rotations: jax.Array) -> jax.Array:
    """``sin²((2r+1)θ)`` with ``sin²θ = marked/total``."""
    theta = jnp.arcsin(jnp.sqrt(marked / total))
    return jnp.sin((2 * rotations + 1) * theta) ** 2


def statevector(costs: jax.Array, threshold, rotations) -> jax.Array:
    """Real amplitudes after ``r`` Grover iterations from the uniform state, ``(N,)``."""
    n_total = costs.shape[0]
    sign = jnp.where(costs < threshold, -1.0, 1.0)
    psi = jnp.full(n_total, 1.0 / jnp.sqrt(n_total))

    def iterate(_, psi):
        psi = sign * psi
        return 2.0 * jnp.mean(psi) - psi

    return jax.lax.fori_loop(0, rotations, iterate, psi)


def outcome_probabilities(costs: jax.Array, threshold, rotations, engine: str = "analytic") -> jax.Array:
    """Distribution of the measured string after ``r`` iterations, ``(N,)``."""
    costs = jnp.asarray(costs)
    if engine == "statevector":
        return statevector(costs, threshold, rotations) ** 2
    if engine != "analytic":
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    n_total = costs.shape[0]
    marked = costs < threshold
    t = jnp.sum(marked)
    p = marked_probability(t, n_total, rotations)
    p_marked = jnp.where(t > 0, p / jnp.maximum(t, 1), 0.0)
    p_unmarked = jnp.where(t < n_total, (1.0 - p) / jnp.maximum(n_total - t, 1), 0.0)
    uniform = jnp.full(n_total, 1.0 / n_total)
    out = jnp.where(marked, p_marked, p_unmarked)
    return jnp.where((t == 0) | (t == n_total), uniform, out)


class AnalyticTable(NamedTuple):
    """Costs prepared for ``O(log N)`` measurements (see the module docstring).

    ``levels`` are the intermediate unsorted levels ``(values, index, count)``,
    padded with ``+inf``; ``pivots`` ``(L,)`` the level bounds (non-increasing),
    the last for the sorted level; ``sorted_values``/``sorted_index`` the
    deepest level sorted (all ``N`` costs when ``N ≤ 2**16``).
    """

    costs: jax.Array
    pivots: jax.Array
    levels: tuple
    sorted_values: jax.Array
    sorted_index: jax.Array


def analytic_table(costs: jax.Array) -> AnalyticTable:
    """Prepare the analytic engine's table (one pass per level, one small sort)."""
    n_total = costs.shape[0]
    caps = _level_caps(n_total)
    if not caps:
        values, index = jax.lax.sort_key_val(costs, jnp.arange(n_total, dtype=jnp.int64))
        return AnalyticTable(costs, jnp.zeros((0,)), (), values, index)
    sample = jnp.sort(costs[jax.random.randint(jax.random.key(0), (2**14,), 0, n_total)])
    values, index, bound = costs, jnp.arange(n_total, dtype=jnp.int64), jnp.inf
    pivots, levels = [], []
    for cap in caps:
        pivot = _pivot(sample, values, cap, n_total, bound)
        (keep,) = jnp.nonzero(values < pivot, size=cap, fill_value=values.shape[0])
        padded_values = jnp.concatenate([values, jnp.array([jnp.inf])])
        padded_index = jnp.concatenate([index, jnp.array([-1], dtype=jnp.int64)])
        values, index = padded_values[keep], padded_index[keep]
        bound = pivot
        pivots.append(pivot)
        levels.append((values, index, jnp.sum(values < pivot)))
    sorted_values, sorted_index = jax.lax.sort_key_val(values, index)
    return AnalyticTable(costs, jnp.stack(pivots), tuple(levels[:-1]), sorted_values, sorted_index)


def _level_caps(n_total: int) -> list[int]:
    """Static sizes of the levels below the full table, the last one sorted."""
    caps, size = [], n_total
    while size > 2**SORTED_CAP_BITS:
        size = max(size >> LEVEL_RATIO_BITS, 2**SORTED_CAP_BITS)
        caps.append(size)
    return caps


def _pivot(sample, values, cap, n_total, bound):
    """Largest sample quantile near ``cap/2`` whose level holds at most ``cap`` costs."""
    rank0 = max(int(sample.shape[0] * cap / (2 * n_total)), 1)

    def too_many(state):
        rank, pivot = state
        return jnp.sum(values < pivot) > cap

    def lower(state):
        rank, _ = state
        rank = rank // 2
        return rank, jnp.where(rank > 0, jnp.minimum(sample[rank], bound), -jnp.inf)

    start = jnp.minimum(sample[rank0], bound)
    _, pivot = jax.lax.while_loop(too_many, lower, (jnp.int64(rank0), start))
    return pivot


def count_marked(table: AnalyticTable, threshold) -> jax.Array:
    """``t = #{s : L(s) < τ}`` from the smallest level that holds all of them."""
    depth = _depth(table, threshold)
    sorted_count = lambda: jnp.searchsorted(table.sorted_values, threshold, side="left").astype(jnp.int64)
    if table.pivots.shape[0] == 0:
        return sorted_count()
    scans = [table.costs] + [values for values, _, _ in table.levels]
    branches = [(lambda v=v: jnp.sum(v < threshold, dtype=jnp.int64)) for v in scans] + [sorted_count]
    return jax.lax.switch(depth, branches)


def _depth(table: AnalyticTable, threshold) -> jax.Array:
    return jnp.sum(threshold <= table.pivots)


def _reject(key, values, index, count, accept):
    """Uniform draw among the first ``count`` entries whose value passes ``accept``."""

    def missing(state):
        return state[1] < 0

    def propose(state):
        key, _ = state
        key, sub = jax.random.split(key)
        slots = jax.random.randint(sub, (PROPOSALS,), 0, count)
        ok = accept(values[slots])
        first = jnp.argmax(ok)
        return key, jnp.where(ok[first], index[slots[first]], -1)

    _, found = jax.lax.while_loop(missing, propose, (key, jnp.int64(-1)))
    return found


def analytic_sample(table: AnalyticTable, key, threshold, rotations) -> jax.Array:
    """Measure after ``r`` iterations: exact draw from ``outcome_probabilities``."""
    n_total = table.costs.shape[0]
    t = count_marked(table, threshold)
    p = marked_probability(t, n_total, rotations)
    k_set, k_member = jax.random.split(key)
    marked = (t == n_total) | ((t > 0) & (jax.random.uniform(k_set) < p))
    u = jax.random.uniform(k_member)
    whole = table.pivots.shape[0] == 0

    def draw_marked():
        rank = jnp.minimum((u * t).astype(jnp.int64), jnp.maximum(t - 1, 0))
        in_sorted = lambda: table.sorted_index[rank]
        if whole:
            return in_sorted()
        below = lambda v: v < threshold
        levels = [(table.costs, jnp.arange(n_total, dtype=jnp.int64), n_total)] + list(table.levels)
        branches = [(lambda lv=lv: _reject(k_member, lv[0], lv[1], lv[2], below)) for lv in levels]
        return jax.lax.switch(_depth(table, threshold), branches + [in_sorted])

    def draw_unmarked():
        if whole:
            rank = t + jnp.minimum((u * (n_total - t)).astype(jnp.int64), n_total - t - 1)
            return table.sorted_index[rank]
        return _reject(k_member, table.costs, jnp.arange(n_total, dtype=jnp.int64), n_total,
                       lambda v: ~(v < threshold))

    return jax.lax.cond(marked, draw_marked, draw_unmarked)


def statevector_sample(costs: jax.Array, key, threshold, rotations) -> jax.Array:
    """Measure the simulated state after ``r`` iterations (inverse-CDF draw, ``O(N)``)."""
    cdf = jnp.cumsum(statevector(costs, threshold, rotations) ** 2)
    x = jax.random.uniform(key) * cdf[-1]
    return jnp.minimum(jnp.searchsorted(cdf, x, side="right"), costs.shape[0] - 1).astype(jnp.int64)
