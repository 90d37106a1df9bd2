"""Weighted DAGs: min-cost paths by QuantGraph, and the exact DP baseline.

**Path encoding.**  A path from ``source`` is a choice per step: with
``b = ⌈log₂ d_max⌉`` bits per step (``d_max`` the largest out-degree) and
``L`` steps (the most edges on any source→target path), a string of ``L·b``
bits picks, at step ``k``, out-edge ``c_k`` of the current node.  The target
is absorbing (only choice 0 stays there, at no cost), so every path is
exactly one string; a choice past a node's out-degree, a dead end or a walk
that has not reached the target after ``L`` steps costs ``+inf`` (never
marked).

**Compact encoding** (``graphs.compact``, the default): the paths numbered by
the counting bijection, a window of ``⌈log₂ P⌉`` bits for ``P`` paths.

**QuantGraph on a graph.**  Local stage: from ``source``, GroverMin over the
current node's out-edges (those whose head can still reach the target) picks
the cheapest, greedily, up to the target; its path cost is ``τ₀``.  Global
stage: GroverMin over every string of the encoding from ``τ₀``; if nothing beats
``τ₀`` the local path is kept.  ``pruned_fraction`` is the share of paths
that cost more than ``τ₀``: the threshold removes them from the marked set
(the local path itself, at ``τ₀``, is the incumbent).

The exact baseline is dynamic programming in topological order.
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import itertools
import math
import numbers
import sys
from functools import partial
from typing import Hashable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import (MEMORY_VARIABLE, SMALLEST_NORMAL, _scalar, _shown, check_key, check_normal,
                                check_window_size, format_bytes, memory_limit_bytes, set_field)
from quantgraph._extras import require
from quantgraph.graphs.compact import (check_path_costs, check_walk_time, compact_costs, compact_encoding,
                                      decode_compact, decode_compact_many, longest_path_edges, walk_estimate)
from quantgraph.model.encoding import fields_from_index
from quantgraph.search import budgets
from quantgraph.search.engines.base import DEFAULT_TIME_BUDGET
from quantgraph.search.gas import GasConfig, grover_min
from quantgraph.search.results import RESULTS, SolveError
from quantgraph.solver.results import failed_windows


@dataclasses.dataclass(frozen=True)
class WeightedDigraph:
    """A directed graph with non-negative edge weights, cycles allowed (``graphs.receding``).

    ``nodes`` in order of first appearance; ``edges`` as ``(tail, head, weight)``
    index triples in the order given (which fixes each node's choice numbering).  Built by
    ``from_edges``, ``from_arrays``, ``from_networkx`` or ``from_scipy``; ``WeightedDigraph(nodes,
    edges)`` directly is checked as they check (real weights, finite and ``>= 0``, at least one edge).
    """

    nodes: tuple
    edges: tuple

    @classmethod
    def from_edges(cls, edges, nodes=None):
        """Build from ``[(u, v, w), ...]``; node names are any hashable values but bools and floats
        (strings, ints, tuples such as a grid's ``(i, j)``); each weight by the one rule of every
        constructor (``edge_weights``: a real number, ``Fraction`` included and rounded to the nearest
        float64, finite and ``>= 0``).  ``nodes``: names kept even without an edge; they come first, in
        the order given, then the edges' other names in order of first appearance."""
        names, tails, heads, weights = _parse_edges(edges, cls.__name__, nodes)
        return cls._build(names, tails, heads, weights)

    @classmethod
    def from_arrays(cls, tails, heads, weights, nodes=None):
        """Build from three equal-length arrays, edge ``k`` being ``tails[k] → heads[k]`` of weight
        ``weights[k]`` (node indices in ``0 … n−1``; weights by the rule of every constructor,
        ``edge_weights``), checked vectorised: the way in for graphs of
        millions of edges.  ``nodes``: the names of indices ``0 … n−1`` (default the indices, ``n``
        one past the largest); nodes without edges are kept.  A graph needs at least one edge (every
        query asks for a path between two different nodes); the size is checked against the memory
        limit (``GRAPH_BYTES_PER_ITEM`` per node and per edge) before anything is allocated: from the
        arguments' shapes or lengths (``_length``), before a sequence such as ``range(10**10)`` is converted."""
        what = f"{cls.__name__}.from_arrays"
        edges = [_length(a, f"{what}: {name}") for name, a in (("tails", tails), ("heads", heads), ("weights", weights))]
        n_nodes = 0 if nodes is None else _length(nodes, f"{what}: nodes")
        check_graph_size(f"{what}:" if nodes is not None else f"{what}: from the shapes alone (no node index read yet),",
                         n_nodes or 0, max(n or 0 for n in edges))   # lengths of sequences too, before np.shape copies them
        if all(np.size(a) == 0 for a in (tails, heads, weights)):
            raise ValueError("tails, heads and weights are empty: the graph has no edges, and a graph needs at "
                             "least one (every query asks for a path between two different nodes)")
        return cls._from_arrays(tails, heads, weights, nodes, what)

    @classmethod
    def _from_arrays(cls, tails, heads, weights, nodes, what: str, twice: str = ""):
        """``from_arrays``, errors prefixed ``what``; ``twice`` ends the message of an edge given twice."""
        shapes = [np.shape(a) for a in (tails, heads, weights)]
        if len(shapes[0]) != 1 or not shapes[0] == shapes[1] == shapes[2]:
            raise ValueError(f"tails, heads and weights must be 1-d arrays of one length, got shapes "
                             f"{shapes[0]}, {shapes[1]} and {shapes[2]}")
        n_names = None if nodes is None else _length(nodes, f"{what}: nodes")
        if nodes is not None and n_names is None:
            raise TypeError(f"nodes must be a sequence of node names, got {type(nodes).__name__} {_shown(nodes)}")
        size = shapes[0][0]   # sized from the shapes, before any array is converted or copied
        check_graph_size(f"{what}:" if nodes is not None else f"{what}: from the shapes alone (no node index read yet),",
                         n_names or 0, size)
        tails, heads = (_index_array(name, a) for name, a in (("tails", tails), ("heads", heads)))
        if nodes is None:
            largest = int(max(tails.max(), heads.max()))
            check_graph_size(f"{what}: the largest node index is {largest}, so", largest + 1, size)
        n = largest + 1 if nodes is None else n_names
        names = list(range(n)) if nodes is None else list(nodes)
        _check_edge_arrays(cls.__name__, names, tails, heads, twice)
        weights = edge_weights(weights, lambda k: f"the weight of edge {names[tails[k]]!r}->{names[heads[k]]!r} "
                                                  f"(weights[{k}])")
        return cls._build(names, tails, heads, weights)

    def __post_init__(self):
        """A graph built directly, ``WeightedDigraph(nodes, edges)``, is checked as ``from_arrays``
        checks its arrays, weights by ``edge_weights`` (the ``from_*`` constructors check once, and skip
        this)."""
        kind = type(self).__name__
        if not isinstance(self.nodes, tuple) or not isinstance(self.edges, tuple):
            raise TypeError(f"{kind}(nodes, edges) takes a tuple of node names and a tuple of (tail index, head "
                            f"index, weight) triples, got {type(self.nodes).__name__} and {type(self.edges).__name__}; "
                            "from_edges, from_arrays, from_networkx and from_scipy build one from names")
        if not self.edges:
            raise ValueError(f"edges is empty: the graph has no edges, and a {kind} needs at least one")
        check_graph_size(f"{kind}(nodes, edges):", len(self.nodes), len(self.edges))
        bad = next((e for e in self.edges if not isinstance(e, tuple) or len(e) != 3), None)
        if bad is not None:
            raise ValueError(f"each edge of a {kind} must be a (tail index, head index, weight) triple, got {bad!r}")
        tails, heads, weights = (list(c) for c in zip(*self.edges))
        tails, heads = _index_array("edge tails", tails), _index_array("edge heads", heads)
        names = list(self.nodes)
        _check_edge_arrays(kind, names, tails, heads)
        weights = edge_weights(weights, lambda k: f"the weight of edge {names[tails[k]]!r}->{names[heads[k]]!r} "
                                                  f"(edges[{k}])")
        set_field(self, "edges", tuple(zip(tails.tolist(), heads.tolist(), weights.tolist())))

    @classmethod
    def _trusted(cls, nodes: tuple, edges: tuple):
        """The graph of checked fields, without ``__post_init__``'s second check."""
        graph = object.__new__(cls)
        set_field(graph, "nodes", nodes)
        set_field(graph, "edges", edges)
        return graph

    @classmethod
    def _build(cls, names, tails, heads, weights):
        """The graph of checked names and edge arrays (a ``WeightedDAG`` reorders them)."""
        return cls._trusted(tuple(names), tuple(zip(tails.tolist(), heads.tolist(), weights.astype(float).tolist())))

    @classmethod
    def from_networkx(cls, graph, weight: str = "weight"):
        """From a ``networkx.DiGraph``: every node kept under its name (isolated ones too, in
        networkx's order), each edge's ``weight`` attribute (an edge without it weighs 1, as in
        networkx's own shortest-path functions; a weight must be a real number, finite and ``>= 0``)."""
        nx = require("networkx", "graphs", f"{cls.__name__}.from_networkx")
        if not isinstance(graph, nx.DiGraph) or graph.is_multigraph():
            raise TypeError(f"graph must be a networkx.DiGraph (directed, no parallel edges), got "
                            f"{type(graph).__name__}")
        if not isinstance(weight, str):
            raise TypeError(f"weight must be the name of an edge attribute, got {weight!r}")
        if graph.number_of_edges() == 0:
            raise ValueError(f"graph has no edges ({graph.number_of_nodes()} nodes): a graph needs at least one "
                             "(every query asks for a path between two different nodes)")
        check_graph_size(f"{cls.__name__}.from_networkx:", graph.number_of_nodes(), graph.number_of_edges())
        return cls.from_edges(((u, v, data.get(weight, 1.0)) for u, v, data in graph.edges(data=True)),
                              nodes=list(graph.nodes))

    def to_networkx(self, weight: str = "weight"):
        """A ``networkx.DiGraph`` with these nodes and edges (the weight as ``weight``)."""
        nx = require("networkx", "graphs", "to_networkx")
        out = nx.DiGraph()
        out.add_nodes_from(self.nodes)
        out.add_weighted_edges_from(((self.nodes[a], self.nodes[b], w) for a, b, w in self.edges), weight=weight)
        return out

    @classmethod
    def from_scipy(cls, matrix, nodes=None):
        """From a square weight matrix (``scipy.sparse`` or dense numpy): entry ``(i, j)`` is the edge
        ``i → j``, explicit zeros of a sparse matrix included (zero weight); a dense matrix's zeros
        are no edge.  ``nodes``: the names of rows ``0 … n−1`` (default their indices); rows without
        edges stay nodes, so ``to_scipy`` gives the same matrix back (edges in row-major order).  The
        matrix must hold real numbers (complex and boolean matrices are refused; a dense object matrix,
        of ``Fraction`` say, entry by entry) and at least one edge, its weights by the rule of every
        constructor (``edge_weights``); its size (rows, then stored entries or nonzeros) is checked against the
        memory limit before it is converted, and a dense one of more than ``DENSE_ENTRIES`` entries is refused
        unscanned.  A sparse matrix that stores an entry twice is refused (scipy would sum the two)."""
        sparse = require("scipy.sparse", "graphs", f"{cls.__name__}.from_scipy")
        if sparse.issparse(matrix):
            shape, dtype = tuple(matrix.shape), matrix.dtype
        else:
            dense = np.asarray(matrix)
            shape, dtype = dense.shape, dense.dtype
            if dense.ndim != 2 or not (np.issubdtype(dtype, np.number) or dtype == object):
                raise TypeError(f"matrix must be a square numeric matrix, got {type(matrix).__name__} "
                                f"of shape {dense.shape} and dtype {dtype}")
        if np.issubdtype(dtype, np.complexfloating):
            raise TypeError(f"matrix must be real, got dtype {dtype}: an edge weight has no imaginary part "
                            "(pass matrix.real if that is meant)")
        if dtype == bool or not (np.issubdtype(dtype, np.number) or dtype == object):
            raise TypeError(f"matrix must hold real numbers (the weights), got dtype {dtype}")
        if len(shape) != 2 or shape[0] != shape[1]:
            raise ValueError(f"matrix must be square (n × n), got shape {tuple(shape)}")
        n_names = None if nodes is None else _length(nodes, f"{cls.__name__}.from_scipy: nodes")
        if nodes is not None and n_names is None:
            raise TypeError(f"nodes must be a sequence of node names, got {type(nodes).__name__} {_shown(nodes)}")
        if nodes is not None and n_names != shape[0]:
            raise ValueError(f"nodes must name the {shape[0]} rows, got {n_names} names")
        what = f"{cls.__name__}.from_scipy: a {shape[0]} × {shape[0]} matrix"
        check_graph_size(f"{what}:", shape[0], 0)   # its rows, before any entry is read
        if sparse.issparse(matrix):
            check_graph_size(f"{what} of {matrix.nnz} stored entries:", shape[0], matrix.nnz)
            coo = sparse.coo_array(matrix)
            rows, cols, data = coo.row, coo.col, coo.data
        else:
            if dense.size > DENSE_ENTRIES:
                raise ValueError(f"{what} is dense, {dense.size} entries to scan for its edges, past the "
                                 f"{DENSE_ENTRIES} (2**{DENSE_ENTRIES.bit_length() - 1}) a dense matrix may have: pass "
                                 "a scipy.sparse matrix (e.g. scipy.sparse.csr_array), which stores only the edges")
            count = int(np.count_nonzero(dense))
            check_graph_size(f"{what} of {count} nonzeros:", shape[0], count)
            rows, cols = np.nonzero(dense)
            data = dense[rows, cols]
        if rows.size == 0:
            raise ValueError("matrix has no edges (no stored entry of a sparse matrix, no nonzero of a dense one): a "
                             "graph needs at least one")
        names = list(range(shape[0])) if nodes is None else list(nodes)
        return cls._from_arrays(rows, cols, data, names, f"{cls.__name__}.from_scipy",
                                twice=": the matrix stores that entry more than once, and scipy would sum the "
                                      "copies (tocsr, toarray, sum_duplicates); a graph has one weight per edge, "
                                      "so it is refused rather than summed (call matrix.sum_duplicates() first if "
                                      "the sum is meant)")

    def to_scipy(self):
        """``(matrix, nodes)``: a ``scipy.sparse.csr_array`` of the weights (zeros stored) in
        ``self.nodes`` order."""
        sparse = require("scipy.sparse", "graphs", "to_scipy")
        n = len(self.nodes)
        return sparse.csr_array((self.weights, (self.tails, self.heads)), shape=(n, n)), list(self.nodes)

    @functools.cached_property
    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        tails, heads, weights = zip(*self.edges)
        return np.asarray(tails, np.int64), np.asarray(heads, np.int64), np.asarray(weights, float)

    @property
    def tails(self) -> np.ndarray:
        """Edge tails (node indices), in edge order."""
        return self._arrays[0]

    @property
    def heads(self) -> np.ndarray:
        """Edge heads (node indices), in edge order."""
        return self._arrays[1]

    @property
    def weights(self) -> np.ndarray:
        """Edge weights, in edge order."""
        return self._arrays[2]

    @functools.cached_property
    def memo(self) -> dict:
        """Per-graph results worth keeping (the exact distances of a source–target pair)."""
        return {}

    @functools.cached_property
    def _positions(self) -> dict:
        return {name: i for i, name in enumerate(self.nodes)}

    @functools.cached_property
    def _heads(self) -> list[list[tuple[int, float]]]:
        heads = [[] for _ in self.nodes]
        for a, b, w in self.edges:
            heads[a].append((b, w))
        return heads

    def index(self, name: Hashable) -> int:
        try:
            return self._positions[name]
        except (KeyError, TypeError):
            shown = list(self.nodes[:20]) + (["…"] if len(self.nodes) > 20 else [])
            raise ValueError(f"node {name!r} is not in the graph (nodes: {shown})") from None

    def out_edges(self, node: int) -> list[tuple[int, float]]:
        """``(head, weight)`` of ``node``'s out-edges, in their given order."""
        return self._heads[node]


@dataclasses.dataclass(frozen=True)
class WeightedDAG(WeightedDigraph):
    """A directed acyclic graph: ``nodes`` in topological order (Kahn's, first in first out; built
    directly, any topological order, checked), ``edges`` in the order given.  The monolithic search
    (every path in one window), ``dag_shortest_path`` and the encodings need one.

    Examples:
        Nodes are put in topological order; edges keep the order given, as
        ``(tail index, head index, weight)``; a node's out-edges, in that order, are its choices:

        >>> import quantgraph as qg
        >>> dag = qg.WeightedDAG.from_edges([("a", "t", 1.0), ("s", "a", 1.0), ("s", "t", 3.0)])
        >>> dag.nodes
        ('s', 'a', 't')
        >>> dag.edges
        ((1, 2, 1.0), (0, 1, 1.0), (0, 2, 3.0))
        >>> dag.out_edges(dag.index("s"))   # (head index, weight)
        [(1, 1.0), (2, 3.0)]
        >>> qg.WeightedDAG.from_edges([("a", "b", 1.0), ("b", "a", 1.0)])
        Traceback (most recent call last):
        ...
        ValueError: the edges contain a cycle; a WeightedDAG must be acyclic (a WeightedDigraph takes cycles, with solve_graph(..., mode='receding'))
    """

    def __post_init__(self):
        super().__post_init__()
        back = np.flatnonzero(self.tails >= self.heads)
        if back.size:
            a, b = self.tails[back[0]], self.heads[back[0]]
            raise ValueError(f"the nodes of a WeightedDAG must be in a topological order (every edge from an earlier "
                             f"node to a later one), but the edge {self.nodes[a]!r}->{self.nodes[b]!r} goes back; "
                             "WeightedDAG.from_edges or from_arrays orders them (and refuses a cycle)")

    @classmethod
    def _build(cls, names, tails, heads, weights):
        order = _topological_order(len(names), zip(tails.tolist(), heads.tolist()))
        if order is None:
            raise ValueError("the edges contain a cycle; a WeightedDAG must be acyclic "
                             "(a WeightedDigraph takes cycles, with solve_graph(..., mode='receding'))")
        rank = np.empty(len(names), np.int64)
        rank[order] = np.arange(len(names))
        return super()._build([names[i] for i in order], rank[tails], rank[heads], weights)


def _parse_edges(edges, kind: str, nodes=None):
    """Names (``nodes`` first, then by first appearance), tails, heads (index arrays) and weights
    (``edge_weights``), checked."""
    if isinstance(edges, (str, bytes)) or not hasattr(edges, "__iter__"):
        raise TypeError(f"edges must be an iterable of (tail, head, weight), got {type(edges).__name__}")
    if nodes is not None and not hasattr(nodes, "__iter__"):
        raise TypeError(f"nodes must be an iterable of node names, got {type(nodes).__name__}")
    what = f"{kind}.from_edges:"   # the edges' 2 names each counted as new nodes
    nodes = [] if nodes is None else _listed(nodes, f"{what} nodes", lambda k: (k, 0), 1)
    edges = _listed(edges, f"{what} edges", lambda k: (len(nodes) + 2 * k, k), 3, len(nodes))
    if not edges:
        raise ValueError("edges must not be empty: the graph has no edges, and a graph needs at least one (every "
                         "query asks for a path between two different nodes)")
    names: list = []
    seen: dict = {}
    for name in nodes:
        _check_name(name)
        if name in seen:
            raise ValueError(f"nodes must not name a node twice, got {name!r} twice")
        seen[name] = len(names)
        names.append(name)
    triples = []
    for item in edges:
        try:
            u, v, w = item
        except (TypeError, ValueError):
            raise ValueError(f"each edge must be (tail, head, weight), got {item!r}") from None
        for name in (u, v):
            _check_name(name)
            if name not in seen:
                seen[name] = len(names)
                names.append(name)
        if u == v:
            raise ValueError(f"edge {u!r}->{v!r} is a self-loop; a {kind} has none (it never shortens a path)")
        triples.append((seen[u], seen[v], w))
    pairs = [(a, b) for a, b, _ in triples]
    weights = edge_weights([w for _, _, w in triples],
                           lambda k: f"the weight of edge {names[pairs[k][0]]!r}->{names[pairs[k][1]]!r}")
    if len(set(pairs)) != len(pairs):
        once: set = set()
        dup = next(p for p in pairs if p in once or once.add(p))
        raise ValueError(f"edge {names[dup[0]]!r}->{names[dup[1]]!r} is given twice")
    tails, heads = (np.array(c, np.int64) for c in zip(*pairs))
    return names, tails, heads, weights


def _listed(items, what: str, size, per: int, base: int = 0) -> list:
    """``items`` as a list, refused by ``check_graph_size`` (of ``size(count)``: nodes and edges) before it
    is read whole: by ``len`` of a sized one, else on the first items of a stream up to one past the most
    that fit (``per`` items each, after ``base``), so a stream past the limit, endless or not, is refused
    without reading it on."""
    count = _length(items, what)
    if count is not None:
        check_graph_size(what, *size(count))
        return list(items)
    try:
        stream = iter(items)
    except TypeError:   # e.g. a 0-d array, which has __iter__ but cannot be iterated
        raise TypeError(f"{what} must be an iterable, got {type(items).__name__} {_shown(items)}") from None
    most = max((max(memory_limit_bytes(), GRAPH_FLOOR_BYTES) // GRAPH_BYTES_PER_ITEM - base) // per, 0)
    out = list(itertools.islice(stream, most + 1))
    check_graph_size(what if len(out) <= most else f"{what} read until past the limit,", *size(len(out)))
    return out


def _length(items, what: str) -> int | None:
    """How many items a sized argument holds, without reading or converting it: ``shape[0]`` of an
    array, else ``len``; ``None`` for one with neither (a number, a 0-d array, a generator: the
    callers refuse or stream it).  One whose length a Python int index cannot hold (``len`` raises
    ``OverflowError``: ``range(10**20)``) is refused as past the memory limit."""
    shape = getattr(items, "shape", None)
    if shape is not None and not callable(shape):
        shape = tuple(shape)
        return int(shape[0]) if shape else None
    if not hasattr(items, "__len__"):
        return None
    try:
        return len(items)
    except OverflowError:
        limit = max(memory_limit_bytes(), GRAPH_FLOOR_BYTES)
        raise ValueError(f"{what} holds more than {sys.maxsize} (2**63 - 1) items, too many "
                         f"for len(), far past the limit of {format_bytes(limit)} ({GRAPH_BYTES_PER_ITEM} bytes per node and "
                         f"per edge: half the RAM, or {MEMORY_VARIABLE})") from None
    except TypeError:   # an unsized object (a 0-d array)
        return None


GRAPH_BYTES_PER_ITEM = 400   # a graph's Python objects and tables, per node and per edge (measured: about 270)
GRAPH_FLOOR_BYTES = 2**20    # a graph this small is never refused (the limit guards against runaway sizes)
DENSE_ENTRIES = 2**28        # a dense from_scipy matrix is scanned up to this many entries (0.1 s of floats)


def check_graph_size(what: str, n_nodes: int, n_edges: int) -> None:
    """Refuse, before anything is allocated, a graph of ``n_nodes`` nodes and ``n_edges`` edges that does
    not fit in the memory limit (``GRAPH_BYTES_PER_ITEM`` bytes each; half the RAM or
    ``QUANTGRAPH_MAX_BYTES``; never below ``GRAPH_FLOOR_BYTES``)."""
    need, limit = GRAPH_BYTES_PER_ITEM * (int(n_nodes) + int(n_edges)), max(memory_limit_bytes(), GRAPH_FLOOR_BYTES)
    if need > limit:
        raise ValueError(f"{what} the graph has {n_nodes} nodes and {n_edges} edges and needs about "
                         f"{format_bytes(need)} ({GRAPH_BYTES_PER_ITEM} bytes per node and per edge); the limit is "
                         f"{format_bytes(limit)} (half the RAM, or {MEMORY_VARIABLE}; never below {format_bytes(GRAPH_FLOOR_BYTES)})")


def real_number(value, subject: str) -> float:
    """One real number as a float64, the rule of every weight and estimate: a ``numbers.Real``
    (Python and numpy ints and floats, ``fractions.Fraction``; a 0-d array is unwrapped) that is not a
    bool, stored as ``float(value)``: the nearest float64 (an int or a ``Fraction`` that a float64 cannot
    hold exactly is rounded, as ``float`` rounds it; one past the largest float is a ``ValueError``).
    Complex numbers, strings, ``Decimal`` and other non-numbers are a ``TypeError`` naming ``subject``;
    a positive value below float64's smallest normal is a ``ValueError`` (``_check_small``; a negative one
    is left to the callers, which all refuse it as ``< 0``)."""
    value = _scalar(value)
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        why = ": it has no imaginary part" if isinstance(value, (complex, np.complexfloating)) else ""
        raise TypeError(f"{subject} must be real (an int, a float or a Fraction; not a bool), got "
                        f"{_shown(value)}{why}")
    try:
        out = float(value)
    except OverflowError:
        raise ValueError(f"{subject} is {_shown(value)}, too large for a float64 (above about 1.8e308)") from None
    if value > 0 and out < SMALLEST_NORMAL:
        _check_small(subject, value, out)
    return out


def _check_small(subject: str, given, out: float) -> None:
    """Refuse a positive ``given`` whose float64 ``out`` is below ``SMALLEST_NORMAL``: a
    subnormal (``check_normal``), which XLA flushes to 0 on CPU wherever path costs are computed, so a
    path through it would tie with a 0-weight one; or a number that rounded to 0 on the way in."""
    check_normal(subject, out)
    if out == 0:
        raise ValueError(f"{subject} is {_shown(given)}: positive, but below float64's smallest subnormal, so it "
                         f"rounds to 0 (no weight or estimate may be positive below the smallest normal "
                         f"{SMALLEST_NORMAL:.3g}, which XLA flushes to 0 on CPU): rescale the problem (every entry by "
                         "one factor) or write 0")


def real_array(name: str, values, subject=None) -> np.ndarray:
    """``values`` as a float64 numpy array, entry ``k`` by ``real_number`` (named ``subject(k)``,
    default ``name[k]``): a list, a tuple or an object array entry by entry; a numeric array at once
    (the same rounding: ``astype(float64)``).  Arrays of complex numbers, booleans or strings are
    refused as a whole, naming ``name``; so is, naming ``subject(k)``, a positive entry below float64's
    smallest normal (``_check_small``, vectorised)."""
    subject = subject or (lambda k: f"{name}[{k}]")
    if isinstance(values, (list, tuple)):
        out = np.array([real_number(v, subject(k)) if not _plain(v) else v for k, v in enumerate(values)],
                       dtype=np.float64).reshape(len(values))
        return _normal_entries(out, out, subject)
    raw = np.asarray(values)
    if np.iscomplexobj(raw):
        raise TypeError(f"{name} must be real, got a complex array (dtype {raw.dtype}): an edge weight or a "
                        "cost estimate has no imaginary part (pass .real if that is meant)")
    if raw.dtype == bool:
        raise TypeError(f"{name} must be real numbers, got booleans (dtype bool)")
    if raw.dtype == object:
        flat = raw.reshape(-1)
        out = np.array([real_number(v, subject(k)) for k, v in enumerate(flat)], np.float64).reshape(raw.shape)
        return _normal_entries(out, out, subject)
    if not (np.issubdtype(raw.dtype, np.integer) or np.issubdtype(raw.dtype, np.floating)):
        raise TypeError(f"{name} must be an array of real numbers, got dtype {raw.dtype}")
    with np.errstate(over="ignore"):
        out = raw.astype(np.float64)
    lost = np.flatnonzero(np.isinf(out).reshape(-1) & np.isfinite(raw).reshape(-1))   # a long double past float64
    if lost.size:
        k = int(lost[0])
        raise ValueError(f"{subject(k)} is {raw.reshape(-1)[k]!r}, too large for a float64 (above about 1.8e308)")
    return _normal_entries(raw, out, subject)


def _normal_entries(given: np.ndarray, out: np.ndarray, subject) -> np.ndarray:
    """``out`` (the float64 of ``given``), refusing its first entry ``k`` positive as given and below
    ``SMALLEST_NORMAL`` in float64 (``_check_small``, naming ``subject(k)``)."""
    with np.errstate(invalid="ignore"):
        small = np.flatnonzero(((given > 0) & (out < SMALLEST_NORMAL)).reshape(-1))
    if small.size:
        k = int(small[0])
        _check_small(subject(k), given.reshape(-1)[k], float(out.reshape(-1)[k]))
    return out


def _plain(value) -> bool:
    """A Python float or int already safe for ``np.array`` (the fast path of a long list)."""
    return type(value) is float or (type(value) is int and -2**63 <= value < 2**63)


def edge_weights(values, edge) -> np.ndarray:
    """The weights of every constructor, one rule (``real_array``, then finite and ``>= 0``): each a
    real number (``real_number``: Python and numpy ints and floats and ``fractions.Fraction``, stored as
    the nearest float64, e.g. ``Fraction(1, 3)`` as ``float(Fraction(1, 3))``; bools, complex numbers,
    strings and ``Decimal`` refused), finite and ``>= 0`` as given (``-0.0`` is 0; a negative
    ``Fraction`` that rounds to ``-0.0`` is refused), and 0 or at least float64's smallest normal
    ``2.2e-308`` (``_check_small``: XLA flushes a subnormal to 0 where it adds path costs).  ``edge(k)``
    names entry ``k``'s edge in errors: ``"the weight of edge 'a'->'b'"``."""
    out = real_array("weights", values, edge)
    bad = ~np.isfinite(out) | (out < 0)
    for k in np.flatnonzero((out == 0) & np.signbit(out)):   # -0.0 given, or a negative number rounded to it
        bad[k] = _entry(values, k) < 0
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{edge(k)} is {_shown(_entry(values, k))}: weights must be >= 0 and finite (a path's "
                         "cost is the sum of its weights)")
    return out


def _entry(values, k: int):
    """Entry ``k`` of a list or array, as given (a 0-d array unwrapped)."""
    return _scalar(values[k]) if isinstance(values, (list, tuple)) else np.asarray(values).reshape(-1)[k]


def _check_dag(graph, what: str) -> None:
    """``graph`` is a ``WeightedDAG`` (its nodes in a topological order, which the DP and the
    encodings walk): a ``WeightedDigraph`` is refused, cycles or not."""
    if not isinstance(graph, WeightedDAG):
        raise TypeError(f"{what} needs a WeightedDAG (nodes in a topological order), got {type(graph).__name__}: "
                        "build it with WeightedDAG.from_edges (or use dijkstra, or solve_graph(..., mode='receding'), "
                        "on a WeightedDigraph)")


def _check_edge_arrays(kind: str, names: list, tails: np.ndarray, heads: np.ndarray, twice: str = "") -> None:
    """Node names hashable and distinct; edge ends node indices; no self-loop, no edge twice (``twice``
    ends that message; the weights: ``edge_weights``)."""
    for name in names:
        _check_name(name)
    if len(set(names)) != len(names):
        raise ValueError("nodes must not name a node twice")
    n = len(names)
    for what, idx in (("tails", tails), ("heads", heads)):
        if idx.min() < 0 or idx.max() >= n:
            k = int(np.flatnonzero((idx < 0) | (idx >= n))[0])
            raise ValueError(f"{what}[{k}] = {int(idx[k])} is not a node index in 0 … {n - 1}")
    loops = tails == heads
    if loops.any():
        k = int(np.flatnonzero(loops)[0])
        raise ValueError(f"edge {k} ({names[tails[k]]!r}->{names[heads[k]]!r}) is a self-loop; a "
                         f"{kind} has none (it never shortens a path)")
    pair = tails * n + heads
    order = np.argsort(pair, kind="stable")
    repeated = np.flatnonzero(pair[order][1:] == pair[order][:-1])
    if repeated.size:
        k = int(order[repeated[0] + 1])
        raise ValueError(f"edge {names[tails[k]]!r}->{names[heads[k]]!r} is given twice{twice}")


def _check_name(name) -> None:
    if isinstance(name, (bool, np.bool_, float, np.floating)) or not _hashable(name):
        raise TypeError(f"node names must be hashable values other than bools and floats (strings, ints or tuples "
                        f"of them), got {name!r}")


def _hashable(name) -> bool:
    try:
        hash(name)
    except TypeError:
        return False
    return True


def _index_array(name: str, values) -> np.ndarray:
    array = np.asarray(values)
    if array.dtype == bool or not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"{name} must be an array of integer node indices, got dtype {array.dtype}")
    if isinstance(values, (list, tuple)) and any(isinstance(v, (bool, np.bool_)) for v in values):
        raise TypeError(f"{name} must be integer node indices, got a boolean")
    if array.size and np.issubdtype(array.dtype, np.unsignedinteger) and array.max() > np.iinfo(np.int64).max:
        raise ValueError(f"{name} holds the index {int(array.max())}, past any graph's nodes")
    return array.astype(np.int64).reshape(array.shape)


def _topological_order(n: int, pairs) -> list[int] | None:
    """Kahn's order (first in, first out; out-edges in their given order), ``O(n + E)``;
    ``None`` if there is a cycle."""
    heads = [[] for _ in range(n)]
    indeg = [0] * n
    for a, b in pairs:
        heads[a].append(b)
        indeg[b] += 1
    ready = collections.deque(i for i in range(n) if indeg[i] == 0)
    order = []
    while ready:
        i = ready.popleft()
        order.append(i)
        for b in heads[i]:
            indeg[b] -= 1
            if indeg[b] == 0:
                ready.append(b)
    return order if len(order) == n else None


def dag_shortest_path(graph: WeightedDAG, source, target) -> tuple[list, float]:
    """Exact minimum-cost path by DP in topological order: ``(node names, cost)``.  The cost is the
    path's weights added one by one from the source (``((0 + w₁) + w₂) + …``), the sum every path cost
    of this package is, so that a path found by search equals it exactly when it is a cheapest one.
    Raises ``ValueError`` when there is no path, or when every path's cost overflows to ``inf``.

    Examples:
        >>> import quantgraph as qg
        >>> qg.dag_shortest_path(qg.paper_static_graph(), "a", "h")
        (['a', 'd', 'e', 'f', 'g', 'h'], 18.0)
        >>> qg.dag_shortest_path(qg.paper_static_graph(), "h", "a")
        Traceback (most recent call last):
        ...
        ValueError: there is no path from 'h' to 'a'
    """
    _check_dag(graph, "dag_shortest_path")
    s, g = graph.index(source), graph.index(target)
    best = [math.inf] * len(graph.nodes)
    parent = [-1] * len(graph.nodes)
    best[s] = 0.0
    for a, b, w in sorted(graph.edges, key=lambda e: e[0]):
        if best[a] + w < best[b]:
            best[b], parent[b] = best[a] + w, a
    if not math.isfinite(best[g]):
        if _reaches(graph, g)[s]:
            raise ValueError(f"every path from {source!r} to {target!r} costs more than the largest float "
                             f"({sys.float_info.max:.3g}): the cost overflows to inf; scale the weights down")
        raise ValueError(f"there is no path from {source!r} to {target!r}")
    path, node = [g], g
    while node != s:
        node = parent[node]
        path.append(node)
    return [graph.nodes[i] for i in reversed(path)], best[g]


class PathEncoding(NamedTuple):
    """Tables of the path encoding: ``successor[v, c]`` (-1 invalid), ``weight[v, c]``."""

    successor: np.ndarray
    weight: np.ndarray
    steps: int
    bits_per_step: int
    source: int
    target: int

    @property
    def n_bits(self) -> int:
        return self.steps * self.bits_per_step


def path_encoding(graph: WeightedDAG, source, target) -> PathEncoding:
    """The choice-per-step encoding of all ``source → target`` paths."""
    _check_dag(graph, "path_encoding")
    s, g = graph.index(source), graph.index(target)
    if s == g:
        raise ValueError("source and target must differ")
    reach = _reaches(graph, g)
    if not reach[s]:
        raise ValueError(f"there is no path from {source!r} to {target!r}")
    steps = longest_path_edges(graph, s, g)
    degree = max(len(graph.out_edges(v)) for v in range(len(graph.nodes)))
    bits = max(1, math.ceil(math.log2(degree)))
    successor = np.full((len(graph.nodes), 2**bits), -1, dtype=np.int64)
    weight = np.full((len(graph.nodes), 2**bits), np.inf)
    for v in range(len(graph.nodes)):
        for c, (b, w) in enumerate(graph.out_edges(v)):
            successor[v, c], weight[v, c] = b, w
    successor[g], weight[g] = -1, np.inf
    successor[g, 0], weight[g, 0] = g, 0.0
    check_path_costs(graph, s, g)
    return PathEncoding(successor, weight, steps, bits, s, g)


def _reaches(graph: WeightedDAG, target: int) -> list[bool]:
    reach = [False] * len(graph.nodes)
    reach[target] = True
    for a, b, _ in sorted(graph.edges, key=lambda e: -e[0]):
        reach[a] = reach[a] or reach[b]
    return reach


def per_step_bytes(steps: int) -> int:
    """Peak bytes per string of ``path_costs`` with ``L = steps``: ``16·(L + 2)``.  It holds every
    string's ``L`` choices twice (``(2^n, L)`` int64 and the scan's transposed copy: ``16·L``), its
    index, its cost and the walk's carries; XLA's memory analysis of the compiled walk gives
    ``16·L + 16`` (plus a few KiB) at ``L = 4 … 26``, and the measured peak RSS ``375`` bytes per string at
    ``L = n = 22`` (formula: 384)."""
    return 16 * (steps + 2)


def path_costs(encoding: PathEncoding, time_budget=DEFAULT_TIME_BUDGET, unlimited: str = "time_budget=None"
               ) -> jax.Array:
    """Every string's path cost, ``(2**(L·b),)``; ``+inf`` for invalid strings.  Refused, before
    anything is allocated, past the memory limit at ``per_step_bytes(L)`` per string, or past
    ``time_budget`` seconds (``None``: no limit; ``solve_graph`` passes its engine's) at
    ``compact.walk_estimate``'s work and ``per_step_rate`` (measured 40–70 ns per string-step)."""
    check_window_size(encoding.n_bits, per_step_bytes(encoding.steps), "path_costs (the per-step encoding)",
                      "Use encoding='compact' (16 bytes per string, fewer strings), or a graph with fewer steps "
                      "from source to target or fewer successors per node")
    found = walk_estimate(encoding.n_bits, encoding.steps, 2**encoding.bits_per_step, per_step_rate)
    check_walk_time(found._replace(instead="Use encoding='compact'"), time_budget, "path_costs (the per-step encoding)",
                    f"walking the 2**{encoding.n_bits} strings of the per-step encoding", unlimited)
    return _path_costs(jnp.asarray(encoding.successor), jnp.asarray(encoding.weight),
                       encoding.steps, encoding.bits_per_step, encoding.source, encoding.target)


PER_STEP_REFERENCE = (9, 2)   # per_step_rate's reference walk: 9 steps of 2 bits (2^18 strings)


def per_step_rate() -> float:
    """Slot reads per second (``compact.walk_estimate``'s unit) of the per-step walk on this machine:
    the median of three walks of ``PER_STEP_REFERENCE`` (``budgets.measured_rate``: once per process)."""
    steps, bits = PER_STEP_REFERENCE

    def make():
        successor, weight = jnp.zeros((64, 2**bits), jnp.int64), jnp.zeros((64, 2**bits))
        return lambda: _path_costs(successor, weight, steps, bits, 0, 1)

    return budgets.measured_rate("per-step walk", make, 2 ** (steps * bits) * steps * (2**bits + 4))


def _walk(successor, weight, choices, source, target):
    def step(carry, c):
        node, total = carry
        valid = node >= 0
        nxt = jnp.where(valid, successor[jnp.maximum(node, 0), c], -1)
        total = total + jnp.where(valid, weight[jnp.maximum(node, 0), c], jnp.inf)
        return (nxt, total), None

    (node, total), _ = jax.lax.scan(step, (source, jnp.float64(0.0)), choices)
    return jnp.where(node == target, total, jnp.inf)


@partial(jax.jit, static_argnums=(2, 3))
def _path_costs(successor, weight, steps, bits, source, target):
    choices = fields_from_index(jnp.arange(2 ** (steps * bits), dtype=jnp.int64), steps, bits)
    return jax.vmap(lambda ch: _walk(successor, weight, ch, source, target))(choices)


def decode_path(encoding: PathEncoding, index: int) -> list[int] | None:
    """The node indices of string ``index``'s path, or ``None`` if it is invalid."""
    return decode_paths(encoding, [int(index)])[0]


def decode_paths(encoding: PathEncoding, indices) -> list[list[int] | None]:
    """``decode_path`` of many strings at once (the choices ``(s >> k·b) & (2^b − 1)`` walked in
    numpy); the target's self-loop adds no node."""
    index = np.asarray(indices, np.int64).reshape(-1)
    node = np.full(index.shape, encoding.source, np.int64)
    visited = [node]
    for k in range(encoding.steps):
        choice = (index >> (k * encoding.bits_per_step)) & (2**encoding.bits_per_step - 1)
        node = np.where(node >= 0, encoding.successor[np.maximum(node, 0), choice], -1)
        visited.append(node)
    table = np.stack(visited, axis=1)
    ends = np.argmax(table == encoding.target, axis=1)
    return [row[:end + 1].tolist() if last == encoding.target else None
            for row, end, last in zip(table, ends, node)]


class GraphSolution(NamedTuple):
    """QuantGraph on a graph: the path found and what the local stage contributed.

    ``paths``: every ``source → target`` path as ``(names, cost)`` in string
    order (``None`` past ``PATHS_LISTED`` paths); ``queries``/``rounds``: of the global search; ``local_queries``:
    of all local searches; ``optimal``: ``cost`` equals the DP optimum exactly (both are the path's
    weights added one by one from the source, so a cheapest path gives the same float);
    ``status``: the global search's ``RESULTS`` code; without a local stage a search whose budget ran
    out before it measured any path reports ``path = []`` and ``cost = inf`` (``throw=True`` raises
    then, whatever the stopping rule); ``local_status``: the first local search's code
    that is not ``successful`` (``successful`` if none, or no local stage).
    """

    path: list
    cost: float
    local_path: list
    local_cost: float
    pruned_fraction: float
    queries: int
    rounds: int
    local_queries: int
    improved: bool
    optimal: bool
    paths: list | None
    status: int = int(RESULTS.successful)
    local_status: int = int(RESULTS.successful)


ENCODINGS = ("compact", "per-step")
PATHS_LISTED = 2**12   # GraphSolution.paths lists every path up to this many


MODES = ("monolithic", "receding")


def solve_graph(graph: WeightedDAG, source, target, key, gas: GasConfig = GasConfig(),
                local: bool = True, throw: bool = False, encoding: str = "compact", mode: str = "monolithic",
                control_horizon: int = 2, heuristic=None):
    """Min-cost ``source → target`` path by QuantGraph.

    ``mode="monolithic"`` (a ``WeightedDAG``): local greedy stage, then one GroverMin over every
    path (a ``GraphSolution``); ``encoding``: ``"compact"`` (``⌈log₂ P⌉`` bits for ``P`` paths,
    ``graphs.compact``) or ``"per-step"`` (the paper's layered view, ``L·⌈log₂ d_max⌉`` bits: its
    Table I).  ``mode="receding"`` (a ``WeightedDigraph`` or ``WeightedDAG``, cycles allowed): one
    window of the continuations of up to ``control_horizon`` edges per step, scored with the tail
    estimate ``heuristic`` (``graphs.receding``; a ``GraphWalk``).  ``throw=True`` raises
    ``SolveError`` when a search did not succeed (a spent budget counts only without
    ``stop="budget"``).  A graph on which a ``source → target`` path's cost overflows to ``inf`` is
    refused (monolithic: any path, as its string would look like no path; receding: the optimum,
    a window's continuation or the walk).  The monolithic window's costs (a walk of every string) are
    refused before any work past the engine's ``time_budget`` (``search.budgets``), as its search is.
    A ``networkx.DiGraph`` is taken as it is, through ``WeightedDAG.from_networkx`` (monolithic) or
    ``WeightedDigraph.from_networkx`` (receding), its edges' ``"weight"`` attributes the weights.

    Examples:
        The paper's static graph: the greedy local stage's path sets the threshold, and one
        GroverMin over the table of every path finds the cheapest:

        >>> import jax
        >>> import quantgraph as qg
        >>> solution = qg.solve_graph(qg.paper_static_graph(), "a", "h", jax.random.key(0))
        >>> solution.local_path, solution.local_cost   # greedy: the cheapest edge at each node
        (['a', 'b', 'c', 'f', 'g', 'h'], 22.0)
        >>> solution.path, solution.cost, solution.optimal   # optimal: equals dag_shortest_path's cost
        (['a', 'd', 'e', 'f', 'g', 'h'], 18.0, True)
        >>> len(solution.paths)   # every a → h path, with its cost
        5
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
    if _is_networkx(graph):
        graph = (WeightedDigraph if mode == "receding" else WeightedDAG).from_networkx(graph)
    if mode == "receding":
        return _solve_receding(graph, source, target, key, gas, local, throw, encoding, control_horizon, heuristic)
    if not isinstance(graph, WeightedDAG):
        made = ("an acyclic one is WeightedDAG.from_edges(graph.edges, nodes=graph.nodes) (it refuses a cycle); "
                "use mode='receding' for a graph with cycles" if isinstance(graph, WeightedDigraph) else
                "build one with WeightedDAG(nodes, edges), WeightedDAG.from_networkx, .from_scipy or .from_arrays, "
                "or pass a networkx.DiGraph")
        raise TypeError(f"graph must be a WeightedDAG for mode='monolithic' (every path in one window), got "
                        f"{type(graph).__name__}: {made}")
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
    if control_horizon != 2 or heuristic is not None:
        raise ValueError("control_horizon and heuristic belong to mode='receding'; the monolithic search "
                         "takes every path in one window")
    for name, flag in (("local", local), ("throw", throw)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {flag!r}")
    local, throw = bool(local), bool(throw)
    if not isinstance(gas, GasConfig):
        raise TypeError(f"gas must be a GasConfig, got {type(gas).__name__}")
    key = check_key(key)
    engine = gas.base_engine   # the window's costs are timed against the search's budget
    budget = (getattr(engine, "time_budget", None), f"GasConfig(engine={budgets.engine_call(engine)})")
    if encoding == "compact":
        compact = compact_encoding(graph, source, target)
        costs, decode, many = compact_costs(compact, *budget), partial(decode_compact, compact), \
            partial(decode_compact_many, compact)
        s, g, steps = compact.source, compact.target, compact.steps
    else:
        enc = path_encoding(graph, source, target)
        costs, decode, many = path_costs(enc, *budget), partial(decode_path, enc), partial(decode_paths, enc)
        s, g, steps = enc.source, enc.target, enc.steps
    key_local, key_global = jax.random.split(key)
    local_nodes, local_cost, local_queries, local_status = [s], math.inf, 0, int(RESULTS.successful)
    if local:
        local_nodes, local_cost, local_queries, local_status = _local_stage(graph, s, g, steps, key_local)

    res = grover_min(costs, key_global, threshold=local_cost, config=gas)
    improved = bool(res.improved)
    if improved or not local:   # a search that measured no path at all (its budget spent) reports none
        nodes, cost = (decode(int(res.index)), float(res.cost)) if math.isfinite(float(res.cost)) else (None, math.inf)
    else:
        nodes, cost = local_nodes, local_cost
    values = np.asarray(costs)
    valid = np.flatnonzero(np.isfinite(values))
    paths = ([([graph.nodes[i] for i in walk], float(values[string])) for walk, string in zip(many(valid), valid)]
             if valid.size <= PATHS_LISTED else None)
    pruned = float(np.mean(values[valid] > local_cost)) if local else 0.0
    _, optimum = dag_shortest_path(graph, source, target)
    status = int(res.status) if math.isfinite(cost) or res.status != RESULTS.successful else int(RESULTS.infeasible)
    if throw and (not math.isfinite(cost) or failed_windows(np.asarray([status]), gas.stop).any()):
        raise SolveError(RESULTS(status), f"the global search of the path {source!r} → {target!r}"
                         + ("" if math.isfinite(cost) else ", which measured no path"))
    return GraphSolution(
        path=[graph.nodes[i] for i in nodes] if nodes is not None else [], cost=cost,
        local_path=[graph.nodes[i] for i in local_nodes], local_cost=local_cost,
        pruned_fraction=pruned, queries=int(res.queries), rounds=int(res.rounds),
        local_queries=local_queries, improved=improved, optimal=cost == optimum,
        paths=paths, status=status, local_status=local_status)


def _local_stage(graph: WeightedDAG, s: int, g: int, steps: int, key) -> tuple[list, float, int, int]:
    """The greedy walk of one-step searches: at each node GroverMin over its out-edges whose head
    reaches the target (``2^⌈log₂ d_max⌉`` slots, the rest ``+inf``), at most ``steps`` edges:
    ``(nodes, cost τ₀, queries, first status that is not successful)``."""
    reach = _reaches(graph, g)
    degree = max(len(graph.out_edges(v)) for v in range(len(graph.nodes)))
    slots = 2 ** max(1, math.ceil(math.log2(degree)))
    nodes, total, queries, status = [s], 0.0, 0, int(RESULTS.successful)
    node = s
    for k in range(steps):
        if node == g:
            break
        options = np.full(slots, np.inf)
        edges = graph.out_edges(node)
        for c, (head, weight) in enumerate(edges):
            if reach[head]:
                options[c] = weight
        res = grover_min(jnp.asarray(options), jax.random.fold_in(key, k))
        queries += int(res.queries)
        if status == RESULTS.successful:
            status = int(res.status)
        if not math.isfinite(float(res.cost)):  # a dead end: no admissible edge
            return nodes, math.inf, queries, int(RESULTS.infeasible)
        total += float(res.cost)
        node = edges[int(res.index)][0]
        nodes.append(node)
    return nodes, total, queries, status


def _is_networkx(graph) -> bool:
    """Whether ``graph`` is a networkx graph (checked without importing networkx)."""
    return type(graph).__module__.split(".")[0] == "networkx"


def _solve_receding(graph, source, target, key, gas, local, throw, encoding, control_horizon, heuristic):
    from quantgraph.graphs.receding import receding_walk

    if not isinstance(graph, WeightedDigraph):
        raise TypeError(f"graph must be a WeightedDigraph or WeightedDAG, got {type(graph).__name__}")
    if encoding != "compact":
        raise ValueError("encoding belongs to mode='monolithic'; a receding window numbers its continuations")
    for name, flag in (("local", local), ("throw", throw)):
        if not isinstance(flag, (bool, np.bool_)):
            raise TypeError(f"{name} must be True or False, got {flag!r}")
    walk = receding_walk(graph, source, target, key, control_horizon, heuristic, gas, bool(local))
    if throw and (not walk.reached or failed_windows(np.asarray([walk.status]), gas.stop).any()):
        raise SolveError(RESULTS(walk.status), f"the receding walk {source!r} → {target!r}")
    return walk


def paper_static_graph() -> WeightedDAG:
    """The static graph of the paper's Table I (docs/paper.md): source ``a``, target ``h``.

    Examples:
        >>> import quantgraph as qg
        >>> graph = qg.paper_static_graph()
        >>> graph.nodes, len(graph.edges)
        (('a', 'b', 'c', 'd', 'e', 'f', 'g', 'h'), 10)
        >>> [(graph.nodes[head], weight) for head, weight in graph.out_edges(graph.index("c"))]
        [('f', 7.0), ('d', 8.0)]
    """
    return WeightedDAG.from_edges([
        ("a", "b", 2), ("a", "d", 8), ("b", "c", 9), ("c", "f", 7), ("c", "d", 8),
        ("d", "e", 5), ("e", "h", 10), ("e", "f", 1), ("f", "g", 2), ("g", "h", 2)])
