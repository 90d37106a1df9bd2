"""The compact path encoding: a DAG's source→target paths numbered by the counting bijection.

Let ``π(v)`` be the number of paths from ``v`` to the target (``π(target) = 1``,
``π(v) = Σ_{v→w} π(w)`` in reverse topological order) and ``P = π(source)``.
Path ``i ∈ [0, P)`` is decoded from the source: at node ``v`` with out-edges
``v→w_0, v→w_1, …`` in their given order, take the edge ``c`` with
``o_c ≤ i < o_c + π(w_c)``, ``o_c = Σ_{c'<c} π(w_{c'})``, set ``i ← i − o_c``
and go on from ``w_c`` until the target.  Every ``i < P`` is exactly one path
and every path one ``i``, so a window of ``⌈log₂ P⌉`` bits holds all paths;
strings at or above ``P`` cost ``+inf`` and are never marked.  The per-step
encoding (``dag.path_encoding``, the paper's layered view) needs
``L·⌈log₂ d_max⌉`` bits for the same paths.
"""

from __future__ import annotations

import math
import sys
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_window_size
from quantgraph.search import budgets
from quantgraph.search.engines.base import DEFAULT_TIME_BUDGET

MAX_PATHS = 2**62       # path indices are int64
CHUNK = 2**16           # strings decoded at once
BYTES_PER_STRING = 16   # the cost and its index (the walk's temporaries are per chunk)


class CompactEncoding(NamedTuple):
    """Tables of the compact encoding, per node ``v`` and out-edge slot ``c`` (``-1``/``0``/``inf``
    padding): ``successor[v, c]``, ``weight[v, c]``, ``via[v, c] = π(w_c)`` (0 where the head cannot
    reach the target) and ``offset[v, c] = Σ_{c'<c} via[v, c']``; ``n_paths = P``; ``steps``: the
    most edges on a source→target path."""

    successor: np.ndarray
    weight: np.ndarray
    via: np.ndarray
    offset: np.ndarray
    n_paths: int
    steps: int
    source: int
    target: int

    @property
    def n_bits(self) -> int:
        """``⌈log₂ P⌉`` (at least 1)."""
        return max(1, (self.n_paths - 1).bit_length())


def compact_encoding(graph, source, target) -> CompactEncoding:
    """The counting-bijection encoding of every ``source → target`` path of a ``WeightedDAG``."""
    from quantgraph.graphs.dag import _check_dag

    _check_dag(graph, "compact_encoding")
    s, g = graph.index(source), graph.index(target)
    if s == g:
        raise ValueError("source and target must differ")
    n = len(graph.nodes)
    heads = [graph.out_edges(v) for v in range(n)]
    reached = _reachable(heads, s)
    paths = [0] * n            # π(v), exact Python integers, for the nodes the source reaches
    paths[g] = 1
    for v in range(n - 1, -1, -1):   # nodes are in topological order
        if v != g and reached[v]:
            paths[v] = sum(paths[b] for b, _ in heads[v])
    if paths[s] == 0:
        raise ValueError(f"there is no path from {source!r} to {target!r}")
    if paths[s] > MAX_PATHS:
        raise ValueError(f"{source!r} → {target!r} has {paths[s]} paths, more than 2**62: too many to number "
                         "in one window")
    degree = max(1, max(len(h) for h in heads))
    successor = np.full((n, degree), -1, np.int64)
    weight = np.full((n, degree), np.inf)
    via = np.zeros((n, degree), np.int64)
    for v in range(n):
        if v == g or not reached[v]:
            continue   # the walk stops at the target and never visits the rest
        for c, (b, w) in enumerate(heads[v]):
            successor[v, c], weight[v, c], via[v, c] = b, w, paths[b]
    offset = np.cumsum(via, axis=1) - via
    check_path_costs(graph, s, g)
    return CompactEncoding(successor, weight, via, offset, paths[s], longest_path_edges(graph, s, g), s, g)


def longest_path_edges(graph, source: int, target: int) -> int:
    """The most edges on a ``source → target`` path of a ``WeightedDAG`` (edges taken in order of
    their tails, a topological order); ``-1`` if there is none."""
    longest = [-math.inf] * len(graph.nodes)
    longest[source] = 0
    for a, b, _ in sorted(graph.edges, key=lambda e: e[0]):
        if longest[a] + 1 > longest[b]:
            longest[b] = longest[a] + 1
    return int(longest[target]) if math.isfinite(longest[target]) else -1


def check_path_costs(graph, source: int, target: int) -> None:
    """Refuse a ``WeightedDAG`` on which a ``source → target`` path costs more than the largest float: its
    sum, added edge by edge from the source as every cost here is, overflows to ``+inf``, and a window
    cannot tell such a path from a string that is no path.  The costliest path by DP in topological
    order (each node's largest sum, the same additions as the paths' own)."""
    most = [-math.inf] * len(graph.nodes)
    most[source] = 0.0
    for a, b, w in sorted(graph.edges, key=lambda e: e[0]):
        if most[a] + w > most[b]:
            most[b] = most[a] + w
    if math.isinf(most[target]) and most[target] > 0:
        raise ValueError(f"a path from {graph.nodes[source]!r} to {graph.nodes[target]!r} costs more than the "
                         f"largest float ({sys.float_info.max:.3g}): its cost overflows to inf, which a window "
                         "cannot tell from a string that is no path; scale the weights down")


def _reachable(heads, source: int) -> list[bool]:
    seen, stack = [False] * len(heads), [source]
    seen[source] = True
    while stack:
        for b, _ in heads[stack.pop()]:
            if not seen[b]:
                seen[b] = True
                stack.append(b)
    return seen


def compact_costs(encoding: CompactEncoding, time_budget=DEFAULT_TIME_BUDGET,
                  unlimited: str = "time_budget=None") -> jax.Array:
    """Every string's path cost, ``(2^n,)`` with ``n = ⌈log₂ P⌉``; ``+inf`` at and above ``P``
    (decoded ``CHUNK`` strings at a time).  Refused before any work past the memory limit, or past
    ``time_budget`` seconds (``None``: no limit; ``solve_graph`` passes its engine's, the budget of the
    search that follows) at ``walk_estimate``'s time (``unlimited``: how to run it anyway)."""
    check_window_size(encoding.n_bits, BYTES_PER_STRING, "compact path costs",
                      "The graph has too many source→target paths for one window")
    tables = _tables(encoding)
    steps = _scan_steps(encoding.steps)
    check_walk_time(walk_estimate(encoding.n_bits, steps, int(tables[0].shape[1])), time_budget,
                    "compact path costs", f"walking the {encoding.n_paths} paths of a window of {encoding.n_bits} "
                    f"bits", unlimited)
    return _all_costs(*tables, encoding.n_paths, encoding.source, encoding.target, encoding.n_bits, steps)


def _scan_steps(steps: int) -> int:
    """The walk's scan length: ``steps`` up to a multiple of 4 (a walk stays at the target once
    there, so graphs of similar depth share one compilation)."""
    return -(-steps // 4) * 4


WALK_REFERENCE = (18, 16, 8)   # walk_rate's reference walk: 2^18 strings, 16 steps, 8 slots


def walk_estimate(n_bits: int, steps: int, slots: int, rate=None) -> budgets.Estimate:
    """A walk's work: ``2^n · L · (slots + 4)`` slot reads (each of ``L`` steps scans the node's
    ``slots`` padded out-edges, plus the gathers and carries: the compact walk measured 10 ns + 3.3 ns
    per slot per string-step on a loaded 2-core EPYC, about 3–6·10⁸ reads/s), at ``rate`` (default
    ``walk_rate``; the per-step encoding's is ``dag.per_step_rate``)."""
    return budgets.Estimate(2.0**n_bits * steps * (slots + 4), rate or walk_rate, "slot reads",
                            f"2**{n_bits} strings walked {steps} steps over {slots} out-edge slots",
                            "Use a graph with fewer source→target paths")


def walk_rate() -> float:
    """Slot reads per second of the compact walk on this machine: the median of three walks of
    ``WALK_REFERENCE`` (``budgets.measured_rate``: once per process, the first time an estimate
    needs it)."""
    n, steps, slots = WALK_REFERENCE

    def make():
        zeros = jnp.zeros((64, slots), jnp.int64)
        return lambda: _all_costs(zeros, jnp.zeros((64, slots)), zeros + 1, zeros, 2**n, 0, 1, n, steps)

    return budgets.measured_rate("compact walk", make, 2**n * steps * (slots + 4))


def check_walk_time(found: budgets.Estimate, time_budget, what: str, subject: str, unlimited: str) -> None:
    """Refuse, before any work, a walk over every string whose estimate ``found`` exceeds
    ``time_budget`` seconds (``None``: no limit), as the search engines refuse a search
    (``budgets.check_estimate``: the message names the estimate, the budget and how to raise it)."""
    budgets.check_estimate(found, budgets.check_budget(time_budget), what, subject, unlimited)


def decode_compact(encoding: CompactEncoding, index: int) -> list[int] | None:
    """The node indices of path ``index``, or ``None`` at or above ``P``."""
    index = int(index)
    return decode_compact_many(encoding, [index])[0] if 0 <= index < encoding.n_paths else None


def decode_compact_many(encoding: CompactEncoding, indices) -> list[list[int]]:
    """The node indices of the paths ``indices`` (each in ``[0, P)``) at once: ``path_walk``'s steps
    in numpy, at each node the slot with ``offset ≤ rest < offset + via``."""
    rest = np.asarray(indices, np.int64).reshape(-1)
    node = np.full(rest.shape, encoding.source, np.int64)
    visited = [node]
    for _ in range(encoding.steps):
        low, via = encoding.offset[node], encoding.via[node]
        slot = np.argmax((low <= rest[:, None]) & (rest[:, None] < low + via), axis=1)
        moving = node != encoding.target
        rest = np.where(moving, rest - low[np.arange(node.size), slot], rest)
        node = np.where(moving, encoding.successor[node, slot], node)
        visited.append(node)
    table = np.stack(visited, axis=1)   # each row stays at the target once there
    ends = np.argmax(table == encoding.target, axis=1)
    return [row[:end + 1].tolist() for row, end in zip(table, ends)]


def _tables(encoding: CompactEncoding):
    """The tables padded to powers of two (nodes, slots), so that graphs of similar size share one
    compiled walk; padding is never visited (``via = 0``)."""
    nodes, slots = encoding.successor.shape
    shape = (1 << max(nodes - 1, 1).bit_length(), 1 << max(slots - 1, 1).bit_length())
    pad = lambda a, fill: np.pad(a, [(0, shape[0] - nodes), (0, shape[1] - slots)], constant_values=fill)
    return (jnp.asarray(pad(encoding.successor, -1)), jnp.asarray(pad(encoding.weight, np.inf)),
            jnp.asarray(pad(encoding.via, 0)), jnp.asarray(pad(encoding.offset, np.iinfo(np.int64).max)))


@partial(jax.jit, static_argnums=(7, 8))
def _all_costs(successor, weight, via, offset, n_paths, source, target, n_bits, steps):
    size = min(CHUNK, 2**n_bits)
    chunks = jnp.arange(2**n_bits, dtype=jnp.int64).reshape(-1, size)
    walk = lambda index: path_walk(successor, weight, via, offset, index, n_paths, source, target, steps)[0]
    return jax.lax.map(walk, chunks).reshape(-1)


def path_walk(successor, weight, via, offset, index, n_paths, source, target, steps: int):
    """Costs and end nodes of the strings ``index`` (vectorised: every string walks ``steps`` edges
    at most, staying at the target once there; ``+inf`` at and above ``P``)."""

    def step(carry, _):
        node, rest, total = carry
        moving = node != target
        row = jnp.maximum(node, 0)
        low = offset[row]
        slot = jnp.argmax((low <= rest[:, None]) & (rest[:, None] < low + via[row]), axis=1)
        rest = jnp.where(moving, rest - offset[row, slot], rest)
        total = jnp.where(moving, total + weight[row, slot], total)
        return (jnp.where(moving, successor[row, slot], node), rest, total), None

    valid = index < n_paths
    start = (jnp.full(index.shape, source, jnp.int64), jnp.where(valid, index, 0), jnp.zeros(index.shape))
    (node, _, total), _ = jax.lax.scan(step, start, None, length=steps)
    return jnp.where(valid & (node == target), total, jnp.inf), node
