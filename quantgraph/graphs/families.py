"""Random graph families no one tuned for: the instances of the graph study.

Each builder is a pure function of its size and ``seed`` (a non-negative integer for numpy's
``default_rng``; the size is checked against the memory limit before anything is allocated), vectorised
(``WeightedDigraph.from_arrays``) so that a million nodes take seconds, and returns a
``GraphInstance``: the graph (node names ``0 … n−1``), a source and a target the source reaches,
and the nodes' positions where the family has them (for a Euclidean tail estimate).

- ``random_dag(n)``: nodes ``0 … n−1``; every node ``i < n−1`` has the edge ``i → i+1`` and
  ``degree`` more to heads drawn uniformly from ``i+1 … n−1`` (repeats dropped); integer weights
  uniform in ``1 … max_weight``; source ``0``, target ``n−1``.
- ``grid_graph(side)``: a ``side × side`` lattice, node ``i·side + j`` at ``(i, j)``, an edge each
  way between 4-neighbours (``directed=True``: only right and down, a DAG), each with its own
  integer weight uniform in ``1 … max_weight``; from corner ``(0, 0)`` to ``(side−1, side−1)``.
- ``geometric_graph(n)``: ``n`` points uniform in the unit square, an edge each way between
  points closer than ``r = √(degree/(π n))`` (mean degree ``degree``), weighed by their distance;
  from the point of the largest strongly connected component nearest ``(0, 0)`` to the one
  nearest ``(1, 1)``.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from quantgraph._checks import check_int, check_number
from quantgraph._extras import require
from quantgraph.graphs.dag import WeightedDAG, WeightedDigraph, check_graph_size
from quantgraph.graphs.receding import consistent_closure


class GraphInstance(NamedTuple):
    """A graph, a ``source`` and a ``target`` it reaches (node names), ``positions`` ``(n, 2)`` in
    node order (``None`` for a family without geometry) and ``min_weight``: the least weight per
    unit of distance (``h(v) = min_weight·|x_v − x_t|`` is then a consistent lower bound)."""

    graph: WeightedDigraph
    source: int
    target: int
    positions: np.ndarray | None
    min_weight: float
    family: str


FAMILIES = ("random-dag", "grid", "directed-grid", "geometric")


def random_dag(n: int, seed: int, degree: int = 3, max_weight: int = 9) -> GraphInstance:
    """A random DAG on ``n`` nodes with a Hamiltonian backbone (see the module docstring)."""
    n = check_int("n", n, 3)
    degree, max_weight = check_int("degree", degree, 0, n - 1), _max_weight(max_weight)
    check_graph_size(f"random_dag(n={n}, degree={degree}):", n, (n - 1) * (degree + 1))
    rng = np.random.default_rng(_seed(seed))
    tails = np.repeat(np.arange(n - 1), degree + 1)
    room = (n - 1 - tails).astype(float)                     # heads i+1 … n−1
    span = 1 + np.floor(rng.random(tails.size) * room).astype(np.int64)
    span[::degree + 1] = 1                                   # the backbone i → i+1
    heads = tails + span
    _, first = np.unique(tails * n + heads, return_index=True)
    first.sort()
    tails, heads = tails[first], heads[first]
    weights = rng.integers(1, max_weight + 1, tails.size).astype(float)
    graph = WeightedDAG.from_arrays(tails, heads, weights, nodes=range(n))
    return GraphInstance(graph, 0, n - 1, None, 1.0, "random-dag")


def grid_graph(side: int, seed: int, max_weight: int = 9, directed: bool = False) -> GraphInstance:
    """A ``side × side`` grid with random weights (see the module docstring)."""
    side, max_weight = check_int("side", side, 2), _max_weight(max_weight)
    if not isinstance(directed, (bool, np.bool_)):
        raise TypeError(f"directed must be True or False, got {directed!r}")
    check_graph_size(f"grid_graph(side={side}):", side * side, 4 * side * (side - 1))
    rng = np.random.default_rng(_seed(seed))
    i, j = np.divmod(np.arange(side * side), side)
    right, down = np.flatnonzero(j < side - 1), np.flatnonzero(i < side - 1)
    tails = np.concatenate([right, down])
    heads = np.concatenate([right + 1, down + side])
    if not directed:
        tails, heads = np.concatenate([tails, heads]), np.concatenate([heads, tails])
    weights = rng.integers(1, max_weight + 1, tails.size).astype(float)
    kind = WeightedDAG if directed else WeightedDigraph
    graph = kind.from_arrays(tails, heads, weights, nodes=range(side * side))
    positions = np.stack([i, j], axis=1).astype(float)
    return GraphInstance(graph, 0, side * side - 1,
                         positions[list(graph.nodes)], 1.0, "directed-grid" if directed else "grid")


def geometric_graph(n: int, seed: int, degree: float = 6.0) -> GraphInstance:
    """A random geometric graph on ``n`` points (see the module docstring)."""
    n = check_int("n", n, 3)
    degree = check_number("degree", degree, 0, n - 1, low_open=True)
    check_graph_size(f"geometric_graph(n={n}, degree={degree:g}):", n, math.ceil(degree * n))
    seed = _seed(seed)
    spatial = require("scipy.spatial", "graphs", "geometric_graph")
    csgraph = require("scipy.sparse.csgraph", "graphs", "geometric_graph")
    rng = np.random.default_rng(seed)
    points = rng.random((n, 2))
    pairs = spatial.cKDTree(points).query_pairs(math.sqrt(degree / (math.pi * n)), output_type="ndarray")
    if pairs.size == 0:
        raise ValueError(f"a geometric graph of {n} points at mean degree {degree} has no edge; raise degree")
    tails, heads = np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])
    weights = np.linalg.norm(points[tails] - points[heads], axis=1)
    graph = WeightedDigraph.from_arrays(tails, heads, weights, nodes=range(n))
    matrix, _ = graph.to_scipy()
    _, label = csgraph.connected_components(matrix, directed=True, connection="strong")
    giant = np.flatnonzero(label == np.bincount(label).argmax())
    source = int(giant[np.argmin(np.linalg.norm(points[giant], axis=1))])
    target = int(giant[np.argmin(np.linalg.norm(points[giant] - 1.0, axis=1))])
    if source == target:
        raise ValueError(f"a geometric graph of {n} points at mean degree {degree} has a single-node giant "
                         "component; raise n or degree")
    return GraphInstance(graph, source, target, points, 1.0, "geometric")


def _seed(seed) -> int:
    return check_int("seed", seed, 0)


def _max_weight(max_weight) -> int:
    return check_int("max_weight", max_weight, 1, 2**53)   # integers a float64 weight holds exactly


def euclidean_heuristic(instance: GraphInstance) -> np.ndarray:
    """``h(v) = min_weight·|x_v − x_target|`` in node order: a lower bound on the cost to the target
    (each edge weighs at least ``min_weight`` times the distance it spans), consistent in exact
    arithmetic and made so in floats, where the norms can miss the triangle inequality by rounding, by
    ``consistent_closure`` (which changes only the nodes where it misses)."""
    if instance.positions is None:
        raise ValueError(f"a {instance.family} instance has no node positions for a Euclidean estimate")
    t = instance.graph.index(instance.target)
    bound = instance.min_weight * np.linalg.norm(instance.positions - instance.positions[t], axis=1)
    return consistent_closure(instance.graph, bound)


def build(family: str, nodes: int, seed: int) -> GraphInstance:
    """The instance of ``family`` with about ``nodes`` nodes (a grid's side is ``round(√nodes)``)."""
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
    nodes = check_int("nodes", nodes, 4)
    seed = _seed(seed)
    if family == "random-dag":
        return random_dag(nodes, seed)
    if family in ("grid", "directed-grid"):
        return grid_graph(max(2, round(math.sqrt(nodes))), seed, directed=family == "directed-grid")
    if family == "geometric":
        return geometric_graph(nodes, seed)
    raise ValueError(f"family must be one of {FAMILIES}, got {family!r}")
