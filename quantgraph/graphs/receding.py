"""The receding-horizon graph mode: one GroverMin window per step of the walk, one edge taken.

At the current node ``v`` the window holds every *continuation*
``v → w_1 → … → w_k``: ``k = N_c`` edges, or fewer when it ends at the target,
no node twice.  A continuation scores ``Σ w + h(w_k)`` with ``h(target) = 0``;
the strings number the continuations in depth-first order (out-edges in their
given order) and the strings past them cost ``+inf``.  GroverMin picks one; the
walk takes its first edge and the next window starts there.

Visited nodes (the rule for cycles): a window's continuations avoid every
node the walk has entered, so the walk is a simple path.  At a dead end (no
continuation left) the walk steps back one edge and the dead node stays
excluded: a depth-first search whose every advance is a GroverMin window.  Each
node is entered at most once, so the walk ends after at most ``2n`` moves, and
it reaches the target whenever the target is reachable from the source (a
continuation exists exactly when some simple path avoiding the excluded nodes
has ``N_c`` edges or ends at the target).  The path reported is the walk's
final stack, a simple path; ``steps`` counts its moves, back-steps included.

Threshold (the trajectory solver's ``"shifted"`` policy): the incumbent is the
first continuation that begins with the previous window's choice less its first
edge; GroverMin starts from its score and, finding nothing better, keeps it.  The
first window's incumbent comes from the **local stage**, the greedy walk of
one-edge windows (the paper's one-step searches), whose path cost is ``τ₀``.

``h``: 0 by default (then the window's scores are only its edges), a user's
function of a node's name (e.g. a Euclidean distance on geometric graphs), an
array in node order, or ``"alt"``: the landmark lower bound
``max_ℓ max(d(v, ℓ) − d(t, ℓ), d(ℓ, t) − d(ℓ, v))`` (triangle inequality; exact
distances ``d`` from and to a few landmarks by Dijkstra; ``+inf`` where a node
cannot reach the target).  Every ``h`` is checked to be **consistent** (a consistency
check, not only admissibility): ``h(u) ≤ w + h(v)`` on every edge, with ``h(target) = 0``
(``check_potential``), which also makes it admissible; a ``+inf`` node therefore cannot
reach the target, and a continuation ending at one is dropped from its window (a
window left with none is a dead end).  With ``h`` the exact cost-to-go, and every window's
GroverMin finding its minimum, the walk follows a shortest path (tested) when every cycle costs more
than zero (a DAG, or positive weights): the best continuation then never needs
a node already entered.  Ties along a zero-cost cycle may lead the walk into
its own visited set and cost optimality, never the target.

Classical work is counted in edges: ``edges_scanned`` by the windows'
enumeration, against ``dijkstra``'s ``relaxed`` (every edge it relaxes).
"""

from __future__ import annotations

import heapq
import math
import sys
from fractions import Fraction
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import SMALLEST_NORMAL, check_int, check_key, real_values
from quantgraph._extras import require
from quantgraph.graphs.dag import WeightedDigraph, real_array, real_number
from quantgraph.search.gas import GasConfig, grover_min, grover_min_traced
from quantgraph.search.results import RESULTS

MAX_CONTINUATIONS = 2**20   # strings of one window


class GraphWalk(NamedTuple):
    """The receding-horizon walk: ``path`` (names, a simple path) and its ``cost``; ``reached``: the
    walk ended at the target (always, as a target the source cannot reach is refused before the
    walk); ``steps``: moves, back-steps from dead ends included;
    ``optimum``: Dijkstra's cost (``gap = cost − optimum``, exactly 0 on a shortest path: both are the
    path's weights added one by one from the source); ``queries``: oracle queries of every
    window; ``windows``: GroverMin searches; ``edges_scanned``: edges visited enumerating the windows;
    ``dijkstra_relaxed``: edges Dijkstra relaxed until it settled the target; the local stage's ``local_path``,
    ``local_cost`` (``τ₀``) and ``local_queries``; ``status``: the first window code that is not
    ``successful``."""

    path: list
    cost: float
    reached: bool
    steps: int
    optimum: float
    gap: float
    queries: int
    windows: int
    edges_scanned: int
    dijkstra_relaxed: int
    local_path: list
    local_cost: float
    local_queries: int
    status: int


def dijkstra(graph, source, reverse: bool = False, target=None, potential=None) -> tuple[np.ndarray, int]:
    """Distances, in node order, from the node named ``source`` (to it, along reversed edges, with
    ``reverse``) and the number of edges relaxed: a binary heap, ``O(E log n)``; ``+inf`` at the nodes
    it does not reach.  A distance is the path's weights added one by one from ``source``.  With
    ``target`` (a name) it stops once the target is settled (the work a single-pair query needs; other
    distances are then upper bounds).

    ``potential`` ``h`` (node order, an array or a function of a node's name; each value a real
    number ``>= 0`` or ``+inf``) makes it A*, keyed by ``d + h``.  ``h`` is checked to be
    **consistent** (a consistency check, not only admissibility) on every edge ``u → v`` of the
    search's direction: ``h(u) ≤ w + h(v)`` exactly, in the float64 sum the search adds
    (``check_potential``, no slack).  ``+inf`` at ``v`` imposes nothing; ``+inf`` at ``u`` with a
    finite ``h(v)`` is refused (``u`` would reach the target), so the ``+inf`` nodes are exactly nodes
    that cannot reach the target and only lead to one another: they are settled after every
    finite-keyed node, by distance alone.  A node whose distance drops after it was settled is settled
    again, so the distances without ``target`` are plain Dijkstra's, exactly.

    With ``target`` the distance returned there is Dijkstra's exactly too, float for float, although
    float sums are not additive (a rounding can make a path cheaper than its real sum, so an ``h``
    consistent in every sense can still rank a node too late; e.g. ``1 + 2⁻⁵⁴·1.5`` rounds back to
    1): the search stops only once the smallest key ``K`` left satisfies
    ``K·(1 − (2n − 1)·2⁻⁵³) ≥ d(target) + h(target)`` (``_stop_key``, exact; ``K ≥ d(target)``
    without a potential).  Proof: ``h(u) ≤ fl(w + h(v)) ≤ (w + h(v))(1 + ε)``, ``ε = 2⁻⁵³``, telescoped
    along the ``k ≤ n − 1`` edges of a simple path ``v → target`` gives
    ``Σw ≥ h(v)(1 + ε)^−k − h(target)``; its float cost from ``d`` is at least ``(d + Σw)(1 − ε)^k``;
    and ``K_v = fl(d + h(v)) ≤ (d + h(v))(1 + ε)``;
    so every completion through an open node costs at least ``K·(1 − ε)^(2k+1) − h(target)``, and a
    cheaper path would pass through an open node (label-correcting search).  The extra work over
    stopping at the target is the nodes keyed within that relative margin (about ``2n·10⁻¹⁶``).
    Raises ``ValueError`` when a reached node's distance (or ``d + h``) overflows ``inf``."""
    _check_graph(graph, "dijkstra")
    s = graph.index(source)
    if not isinstance(reverse, (bool, np.bool_)):
        raise TypeError(f"reverse must be True or False, got {reverse!r}")
    g = None if target is None else graph.index(target)
    h = None
    if potential is not None:
        h = _checked_values(graph, potential, "potential")
        if g is not None and not math.isfinite(h[g]):
            raise ValueError(f"the potential at the target {target!r} must be finite (it is the target's own "
                             f"estimate, usually 0), got {h[g]!r}")
        check_potential(graph, h, "potential", reverse=bool(reverse))
    return _dijkstra(graph, s, bool(reverse), g, h)


def check_potential(graph, h: np.ndarray, what: str = "potential", reverse: bool = False) -> None:
    """Refuse ``h`` (node order) unless it is consistent on every edge ``u → v`` (reversed with
    ``reverse``): ``h(u) ≤ fl(w + h(v))`` exactly, the float64 sum the search adds, no slack (one
    vectorised pass; ``consistent_closure`` lowers a lower bound that misses by rounding).  ``+inf`` at
    ``v``: no condition; ``+inf`` at ``u`` with ``h(v)`` finite: inconsistent.  With ``h(target) = 0``
    consistency implies admissibility (``h(v)`` at most the cost to the target, by induction along a
    shortest path, up to the rounding ``dijkstra``'s stopping rule allows for)."""
    tails, heads = (graph.heads, graph.tails) if reverse else (graph.tails, graph.heads)
    w = graph.weights
    with np.errstate(invalid="ignore", over="ignore"):
        left, right = h[tails], w + h[heads]
        bad = np.isfinite(h[heads]) & ((left > right) | np.isinf(left))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        u, v = graph.nodes[tails[k]], graph.nodes[heads[k]]
        arrow = f"{u!r}->{v!r}" + (" (a reversed edge)" if reverse else "")
        raise ValueError(
            f"the {what} is not consistent on the edge {arrow}: {what}[{u!r}] = {float(left[k])!r} is more than "
            f"the edge's weight {float(w[k])!r} plus {what}[{v!r}] = {float(h[heads[k]])!r}; A* and the walk need "
            f"h(u) <= w + h(v) on every edge, exactly in floats (an estimate above the true cost, or +inf at a "
            f"node that reaches the target, gives wrong distances; "
            f"quantgraph.consistent_closure(graph, h) lowers a lower bound that misses by rounding "
            f"until it holds)")


def _dijkstra(graph, source: int, reverse: bool = False, target: int | None = None, potential=None):
    """``dijkstra`` on node indices, the potential unchecked (see ``dijkstra`` for the rules)."""
    inf = math.inf
    n = len(graph.nodes)
    heads = _reversed(graph) if reverse else [graph.out_edges(v) for v in range(n)]
    h = None if potential is None else np.asarray(potential, float).tolist()
    dist = [inf] * n
    dist[source] = 0.0
    live, dead = [], []   # finite-keyed entries (d + h, node, d); then the +inf-potential nodes (d, node, d)
    heappush, heappop = heapq.heappush, heapq.heappop

    def push(v, d):
        if h is None:
            heappush(live, (d, v, d))
        elif h[v] == inf:
            heappush(dead, (d, v, d))
        else:
            key = d + h[v]
            if key == inf:
                raise ValueError(f"the distance {d!r} to {graph.nodes[v]!r} plus its potential {h[v]!r} overflows "
                                 "to inf; scale the weights and the potential down")
            heappush(live, (key, v, d))

    push(source, 0.0)
    relaxed, overflow = 0, False
    h_target = None if h is None or target is None else h[target]
    stop = inf if target is None else _stop_key(dist[target], h_target, n)
    while live or (dead and target is None):   # a +inf-potential node never leads to the target
        key, v, d = heappop(live) if live else heappop(dead)
        if key >= stop:
            break      # no open node can lead to a shorter distance to the target (see dijkstra)
        if d > dist[v]:
            continue   # a stale entry: a shorter distance was found since
        for w, weight in heads[v]:
            relaxed += 1
            nd = d + weight
            if nd < dist[w]:
                dist[w] = nd
                push(w, nd)
                if w == target:
                    stop = _stop_key(nd, h_target, n)
            elif nd == inf:
                overflow = True
    if overflow:
        _check_no_overflow(graph, heads, source, target, dist)
    return np.asarray(dist, float), relaxed


def _stop_key(distance: float, h_target: float | None, n: int) -> float:
    """The least float key ``K`` with ``K·(1 − (2n − 1)·2⁻⁵³) ≥ distance + h(target)`` (exact rational
    arithmetic; ``+inf`` past the largest float): A* may stop once every key left is at least this,
    and plain Dijkstra (``h_target`` ``None``) at ``distance`` itself (see ``dijkstra``)."""
    if h_target is None or distance == math.inf:
        return distance
    bound = (Fraction(distance) + Fraction(h_target)) / (1 - Fraction(2 * n - 1, 2**53))
    try:
        key = float(bound)
    except OverflowError:
        return math.inf
    return key if Fraction(key) >= bound else math.nextafter(key, math.inf)


def _check_no_overflow(graph, heads, source: int, target: int | None, dist) -> None:
    """After an addition overflowed: refuse if a node the source reaches (the target, when given) was
    left at ``inf``, which would read as unreachable."""
    seen, stack = {source}, [source]
    while stack:
        for w, _ in heads[stack.pop()]:
            if w not in seen:
                seen.add(w)
                stack.append(w)
    wanted = seen if target is None else {target} & seen
    lost = next((v for v in sorted(wanted) if math.isinf(dist[v])), None)
    if lost is not None:
        raise ValueError(f"the distance from {graph.nodes[source]!r} to {graph.nodes[lost]!r} overflows: every path's "
                         f"cost sums past the largest float ({sys.float_info.max:.3g}) to inf, which would read as "
                         "unreachable; scale the weights down")


def _check_graph(graph, what: str) -> None:
    if not isinstance(graph, WeightedDigraph):
        raise TypeError(f"{what} needs a WeightedDigraph or WeightedDAG, got {type(graph).__name__}")


def _reversed(graph) -> list[list[tuple[int, float]]]:
    back = [[] for _ in graph.nodes]
    for a, b, w in graph.edges:
        back[b].append((a, w))
    return back


DEFAULT_LANDMARKS = 4


def landmark_heuristic(graph, target, landmarks: int | None = None, seed: int = 0) -> np.ndarray:
    """ALT's lower bound on the cost to ``target`` for every node (node order): ``+inf`` at the nodes
    that cannot reach the target, ``0`` at the target, elsewhere
    ``max_ℓ max(d(v, ℓ) − d(t, ℓ), d(ℓ, t) − d(ℓ, v))`` over ``landmarks`` nodes (default
    ``DEFAULT_LANDMARKS``, or every node of a smaller graph; asking for more than the graph's nodes is
    refused) picked farthest-first (the first at random, ``seed``; a node already chosen is not chosen
    again), with the exact distances from and to each by scipy's Dijkstra.  The bound is consistent in
    exact arithmetic; in floating point its differences can miss by rounding, so it is then lowered
    to ``min(h(u), min_{u→v} w + h(v))`` closed over the graph (``consistent_closure``), which makes it
    exactly consistent (``h(u) ≤ w + h(v)`` in floats) and keeps it a lower bound."""
    _check_graph(graph, "landmark_heuristic")
    n = len(graph.nodes)
    if landmarks is None:
        landmarks = min(DEFAULT_LANDMARKS, n)
    elif check_int("landmarks", landmarks, 1) > n:
        raise ValueError(f"landmarks = {landmarks} is more than the graph's {n} nodes (each landmark is a "
                         f"different node); ask for at most {n}, or leave it out for min({DEFAULT_LANDMARKS}, n)")
    landmarks = int(landmarks)
    g = graph.index(target)
    seed = check_int("seed", seed, 0)
    csgraph = require("scipy.sparse.csgraph", "graphs", "landmark_heuristic")
    forward = graph.to_scipy()[0]
    backward = forward.T.tocsr()
    distances = lambda matrix, v: csgraph.dijkstra(matrix, directed=True, indices=v)   # explicit zeros are edges
    rng = np.random.default_rng(seed)
    chosen = [int(rng.integers(n))]
    spread = distances(forward, chosen[0])
    bound = np.zeros(n)
    for k in range(landmarks):
        ell = chosen[-1]
        from_ell, to_ell = distances(forward, ell), distances(backward, ell)
        with np.errstate(invalid="ignore"):
            terms = np.stack([to_ell - to_ell[g], from_ell[g] - from_ell])   # d(v,ℓ) − d(t,ℓ), d(ℓ,t) − d(ℓ,v)
        terms = np.where(np.isfinite(terms), terms, 0.0)
        bound = np.maximum(bound, terms.max(axis=0))
        if k + 1 < landmarks:
            spread = np.minimum(spread, from_ell)
            far = np.where(np.isfinite(spread), spread, -1.0)
            far[chosen] = -2.0
            chosen.append(int(np.argmax(far)))
    bound[g] = 0.0
    reaches = np.zeros(n, bool)
    reaches[csgraph.breadth_first_order(backward, g, directed=True, return_predecessors=False)] = True
    bound[~reaches] = np.inf
    return consistent_closure(graph, bound)


def consistent_closure(graph, bound) -> np.ndarray:
    """The largest potential below ``bound`` (node order, values ``>= 0`` or ``+inf``) that is exactly
    consistent in floats on every edge: ``h(u) = min(bound(u), min_{u→v} fl(w + h(v)))``, closed over
    the graph by one scipy Dijkstra from a super-source with an edge of weight ``bound(v)`` to every
    finite ``v``, on the reversed edges (scipy adds ``fl(d + w)``, the sum ``check_potential`` tests).
    A consistent ``bound`` comes back unchanged, and a lower bound on the cost to the target stays one;
    a formula that misses consistency by rounding (a Euclidean distance, ALT's differences) is lowered
    only where it misses.  A subnormal ``bound`` entry reads as 0 (the rule of every estimate,
    ``dag.real_number``: XLA flushes it to 0 in a window's scores), so the result is 0 or normal."""
    _check_graph(graph, "consistent_closure")
    csgraph = require("scipy.sparse.csgraph", "graphs", "consistent_closure")
    sparse = require("scipy.sparse", "graphs", "consistent_closure")
    n = len(graph.nodes)
    bound = _checked_bound(bound, n)
    bound = np.where(np.abs(bound) < SMALLEST_NORMAL, 0.0, bound)
    finite = np.flatnonzero(np.isfinite(bound))
    rows = np.concatenate([graph.heads, np.full(finite.size, n)])
    cols = np.concatenate([graph.tails, finite])
    data = np.concatenate([graph.weights, bound[finite]])
    closure = sparse.csr_array((data, (rows, cols)), shape=(n + 1, n + 1))
    return csgraph.dijkstra(closure, directed=True, indices=n)[:n]


def _checked_bound(bound, n: int) -> np.ndarray:
    """``consistent_closure``'s ``bound``: an array of ``n`` values in node order, each a real number by
    the weights' rule (``_checks.real_values``: no bools, strings or complex numbers) ``>= 0`` or
    ``+inf``, not NaN, as the potentials and heuristics are checked (``_checked_values``; a subnormal
    entry is read as 0 afterwards, not refused)."""
    if callable(bound) or isinstance(bound, (str, bytes, dict, set)):
        raise TypeError(f"bound must be an array of {n} numbers in node order (>= 0 or +inf), got "
                        f"{type(bound).__name__}")
    values = real_values("bound", bound)
    if values.shape != (n,):
        raise ValueError(f"bound must hold one value per node, shape ({n},), got shape {values.shape}")
    bad = np.isnan(values) | (values < 0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"bound must be >= 0 (or +inf) at every node; bound[{i}] is {float(values[i])!r}")
    return values


def _heuristic(graph, target: int, heuristic) -> np.ndarray:
    """The walk's tail estimate in node order, ``h(target) = 0``, checked consistent (``check_potential``)."""
    n = len(graph.nodes)
    if isinstance(heuristic, (bool, np.bool_)):
        raise TypeError(f"heuristic must be None, 'alt', a function of a node's name or an array of {n} values, "
                        f"got {heuristic!r}")
    if heuristic is None or (np.ndim(heuristic) == 0 and not isinstance(heuristic, str)
                             and not callable(heuristic) and _is_zero(heuristic)):
        return np.zeros(n)
    if isinstance(heuristic, str):
        if heuristic != "alt":
            raise ValueError(f"heuristic must be None, 'alt', a function of a node's name or an array of "
                             f"{n} values, got {heuristic!r}")
        values = landmark_heuristic(graph, graph.nodes[target])
    else:
        values = _checked_values(graph, heuristic, "heuristic", target)
        values[target] = 0.0
    check_potential(graph, values, "heuristic")
    return values


def _is_zero(value) -> bool:
    try:
        return bool(value == 0)
    except (TypeError, ValueError):
        return False


def _checked_values(graph, given, what: str, target: int | None = None) -> np.ndarray:
    """One value per node (an array in node order, or a function of a node's name), each a real
    number by the weights' rule (``dag.real_number``: none subnormal, which XLA would flush to 0 in a
    window's scores) ``>= 0`` and not NaN; ``+inf`` (a node that cannot reach the target) is allowed;
    ``target`` is not checked."""
    n = len(graph.nodes)
    if callable(given):
        values = np.empty(n)
        for i, name in enumerate(graph.nodes):
            got = given(name)
            try:
                values[i] = real_number(got, f"the {what} at {name!r}")
            except TypeError:
                raise TypeError(f"the {what} must return a real number for every node; at {name!r} it returned "
                                f"{got!r} ({type(got).__name__})") from None
    else:
        if isinstance(given, (str, bytes, dict, set)):
            raise TypeError(f"{what} must be an array of {n} numbers or a function of a node's name, "
                            f"got {type(given).__name__}")
        values = real_array(what, given)
        if values.shape != (n,):
            raise ValueError(f"a {what} array must hold one value per node, shape ({n},), got {values.shape}")
    bad = np.isnan(values) | (values < 0)
    if target is not None:
        bad[target] = False
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"the {what} must be >= 0 (or +inf) at every node; at {graph.nodes[i]!r} it is "
                         f"{float(values[i])!r}")
    return values


def continuations(graph, node: int, target: int, horizon: int, blocked) -> tuple[list, list, int]:
    """Every continuation of the window at ``node`` (depth first), its cost in edges, and the edges
    scanned: ``(paths as node lists, edge costs, scanned)``; a path that cannot be continued before
    ``horizon`` edges (a dead end, or every head already on it or ``blocked``) is not one.  More than
    ``MAX_CONTINUATIONS`` are refused before any is listed (``more_continuations_than``)."""
    limit = MAX_CONTINUATIONS
    if more_continuations_than(graph, node, target, horizon, blocked, limit):
        raise ValueError(f"the window at {graph.nodes[node]!r} has more than {limit} continuations of "
                         f"{horizon} edges (counted before listing them): use a shorter control_horizon")
    paths, costs, scanned = [], [], 0
    stack = [(node, [node], 0.0)]
    while stack:
        v, path, cost = stack.pop()
        if v == target or len(path) - 1 == horizon:
            paths.append(path)
            costs.append(cost)
            continue
        edges = graph.out_edges(v)
        scanned += len(edges)
        for w, weight in reversed(edges):   # reversed onto the stack: popped in the given order
            if not blocked[w] and w not in path:
                stack.append((w, path + [w], cost + weight))
    return paths, costs, scanned


def more_continuations_than(graph, node: int, target: int, horizon: int, blocked, limit: int) -> bool:
    """Whether the window at ``node`` has more than ``limit`` continuations (``continuations``' paths),
    decided without listing them.  Bounds first, each cheap: at most ``d^horizon`` (one of at most
    ``d`` out-edges per step, ``d`` the largest out-degree); at most the walks of that shape
    (``_shaped_walks`` over the free heads: a walk may repeat a node); at least the paths that climb a
    breadth-first ranking from ``node`` (the same count over the edges to a later-ranked node: such a
    walk is a simple path).  Only a window whose bounds straddle ``limit`` is counted, depth first,
    stopping past ``limit``."""
    if node == target:
        return limit < 1
    if "max out-degree" not in graph.memo:
        graph.memo["max out-degree"] = int(np.bincount(graph.tails).max())
    excluded = set(np.flatnonzero(blocked).tolist()) | {node}   # blocked, or on the path so far
    if graph.memo["max out-degree"] ** horizon <= limit \
            or _shaped_walks(graph, node, target, horizon, lambda v, w: w not in excluded, limit) <= limit:
        return False
    rank = {v: r for r, v in enumerate(_breadth_first(graph, node, excluded))}
    if _shaped_walks(graph, node, target, horizon, lambda v, w: w not in excluded and rank[w] > rank[v],
                     limit) > limit:
        return True
    count = 0

    def walk(v: int, depth: int) -> None:
        nonlocal count
        edges = graph.out_edges(v)
        if depth + 1 == horizon:
            count += sum(w not in excluded for w, _ in edges)
            return
        for w, _ in edges:
            if w in excluded:
                continue
            if w == target:
                count += 1
            else:
                excluded.add(w)
                walk(w, depth + 1)
                excluded.discard(w)
            if count > limit:
                return

    walk(node, 0)
    return count > limit


def _shaped_walks(graph, node: int, target: int, horizon: int, allowed, limit: int) -> int:
    """Walks from ``node`` over the edges ``allowed(v, w)`` of a continuation's shape (``horizon``
    edges, or fewer ending at the target, which they do not pass), by dynamic programming over the
    nodes reached after each step; counts saturate at ``limit + 1``."""
    ways, ends = {node: 1}, 0
    for _ in range(horizon):
        reached: dict = {}
        for v, k in ways.items():
            for w, _ in graph.out_edges(v):
                if allowed(v, w):
                    if w == target:
                        ends = min(ends + k, limit + 1)
                    else:
                        reached[w] = min(reached.get(w, 0) + k, limit + 1)
        ways = reached
    return min(ends + sum(ways.values()), limit + 1)


def _breadth_first(graph, node: int, excluded: set):
    """The nodes reached from ``node`` avoiding ``excluded``, in breadth-first order."""
    seen, queue = {node}, [node]
    for v in queue:
        for w, _ in graph.out_edges(v):
            if w not in seen and w not in excluded:
                seen.add(w)
                queue.append(w)
    return queue


def receding_walk(graph, source, target, key, control_horizon: int = 2, heuristic=None,
                  gas: GasConfig = GasConfig(), local: bool = True) -> GraphWalk:
    """The receding-horizon graph mode (see the module docstring) on a ``WeightedDigraph`` or
    ``WeightedDAG``."""
    s, g = graph.index(source), graph.index(target)
    if s == g:
        raise ValueError("source and target must differ")
    n_c = check_int("control_horizon", control_horizon, 1, 64)
    h = _heuristic(graph, g, heuristic)
    pair = ("dijkstra", s, g)   # the reference, once per graph and pair
    if pair not in graph.memo:
        graph.memo[pair] = _dijkstra(graph, s, target=g)
    distances, relaxed = graph.memo[pair]
    if not math.isfinite(distances[g]):
        raise ValueError(f"there is no path from {source!r} to {target!r}")
    key = check_key(key)
    key_local, key_global = jax.random.split(key)
    local_walk = _walk(graph, s, g, 1, h, key_local, GasConfig(), None) if local else None
    incumbent = local_walk.nodes[:n_c + 1] if local_walk is not None and local_walk.reached else None
    walk = _walk(graph, s, g, n_c, h, key_global, gas, incumbent)
    names = lambda nodes: [graph.nodes[v] for v in nodes]
    cost = walk.cost if walk.reached else math.inf
    return GraphWalk(
        path=names(walk.nodes), cost=cost, reached=walk.reached, steps=walk.steps, optimum=float(distances[g]),
        gap=cost - float(distances[g]), queries=walk.queries, windows=walk.windows,
        edges_scanned=walk.scanned, dijkstra_relaxed=relaxed,
        local_path=names(local_walk.nodes) if local_walk else [],
        local_cost=(local_walk.cost if local_walk.reached else math.inf) if local_walk else math.inf,
        local_queries=local_walk.queries if local_walk else 0, status=walk.status)


class _Walk(NamedTuple):
    nodes: list
    cost: float
    reached: bool
    steps: int
    queries: int
    windows: int
    scanned: int
    status: int


def _walk(graph, s, g, n_c, h, key, gas, incumbent) -> _Walk:
    """Windows from ``s`` until the target (or, the target unreachable, back past ``s``), stepping
    back from dead ends; ``incumbent``: the first window's plan."""
    nodes, steps, queries, windows, scanned = [s], 0, 0, 0, 0
    status = int(RESULTS.successful)
    blocked = np.zeros(len(graph.nodes), bool)
    blocked[s] = True
    while nodes and nodes[-1] != g:
        paths, edge_costs, seen = continuations(graph, nodes[-1], g, n_c, blocked)
        scanned += seen
        paths, scores = _scored(graph, paths, edge_costs, h)
        if not paths:   # a dead end: step back, the node stays excluded
            nodes.pop()
            steps += 1
            incumbent = None
            status = int(RESULTS.infeasible) if not nodes else status
            continue
        scores = np.concatenate([scores, np.full((1 << max(len(paths) - 1, 1).bit_length()) - len(paths), np.inf)])
        start = next((i for i, p in enumerate(paths) if incumbent is not None and p[:len(incumbent)] == incumbent),
                     None)
        threshold = scores[start] if start is not None else np.inf
        if windows == 0:   # the public entry checks the scores and the config once
            res = grover_min(scores, jax.random.fold_in(key, windows), threshold=threshold, config=gas)
        else:
            res = _window_search(scores, key, windows, threshold, gas)
        index, improved, used, code = (int(v) for v in jax.device_get((res.index, res.improved, res.queries,
                                                                        res.status)))
        windows += 1
        queries += used
        if status == RESULTS.successful and code != RESULTS.successful:
            status = code
        chosen = index if improved or start is None else start
        plan = paths[chosen]
        nodes.append(plan[1])
        blocked[plan[1]] = True
        steps += 1
        incumbent = plan[1:]
    reached = bool(nodes)
    cost = sum(_edge_weight(graph, a, b) for a, b in zip(nodes, nodes[1:])) if reached else math.inf
    if reached and math.isinf(cost):
        raise ValueError(f"the walk's path from {graph.nodes[s]!r} to {graph.nodes[g]!r} costs more than the largest "
                         f"float ({sys.float_info.max:.3g}): its cost overflows to inf; scale the weights down")
    return _Walk(nodes, cost, reached, steps, queries, windows, scanned, status)


def _scored(graph, paths, edge_costs, h) -> tuple[list, np.ndarray]:
    """The continuations worth a string and their scores ``Σ w + h(end)``: one ending where ``h = +inf``
    (a node that cannot reach the target, by the consistency check) is dropped; a cost that overflows
    to ``inf`` is refused."""
    ends = [p[-1] for p in paths]
    edge_costs = np.asarray(edge_costs, float)
    with np.errstate(over="ignore"):
        scores = edge_costs + h[ends]
    keep = np.flatnonzero(np.isfinite(h[ends]))
    lost = keep[np.isinf(scores[keep])]
    if lost.size:
        k = int(lost[0])
        raise ValueError(f"the continuation {[graph.nodes[v] for v in paths[k]]} costs {float(edge_costs[k])!r} in "
                         f"edges, plus the heuristic {float(h[ends[k]])!r} at its end: the score overflows the "
                         f"largest float ({sys.float_info.max:.3g}) to inf; scale the weights (and the heuristic) down")
    return [paths[k] for k in keep], scores[keep]


@partial(jax.jit, static_argnums=(4,))
def _window_search(scores, key, window, threshold, gas):
    """``grover_min`` of a checked window under ``fold_in(key, window)``: the same result without the
    per-call checks and dispatch (a walk runs thousands of windows)."""
    return grover_min_traced(jnp.asarray(scores, jnp.float64), jax.random.fold_in(key, window),
                             jnp.asarray(threshold, jnp.float64), gas)


def _edge_weight(graph, a: int, b: int) -> float:
    return next(w for head, w in graph.out_edges(a) if head == b)
