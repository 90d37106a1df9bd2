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
cannot reach the target).  With ``h`` the exact cost-to-go, and every window's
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
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_int, check_key
from quantgraph._extras import require
from quantgraph.search.gas import GasConfig, grover_min, grover_min_traced
from quantgraph.search.results import RESULTS

MAX_CONTINUATIONS = 2**20   # strings of one window


class GraphWalk(NamedTuple):
    """The receding-horizon walk: ``path`` (names, a simple path) and its ``cost``; ``reached``: the
    walk ended at the target (always, as a target the source cannot reach is refused before the
    walk); ``steps``: moves, back-steps from dead ends included;
    ``optimum``: Dijkstra's cost (``gap = cost − optimum``); ``queries``: oracle queries of every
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
    ``reverse``) and the number of edges relaxed: a binary heap, ``O(E log n)``.  With ``target`` (a
    name) it stops once the target is settled (the work a single-pair query needs; other distances
    are then upper bounds); with a ``potential`` ``h`` (node order, finite or ``+inf``, ``>= 0``,
    consistent: ``h(u) ≤ w + h(v)``, e.g. ``landmark_heuristic``) it is A*, keyed by ``d + h``."""
    s = graph.index(source)
    g = None if target is None else graph.index(target)
    h = None if potential is None else _checked_values(graph, potential, "potential")
    return _dijkstra(graph, s, reverse, g, h)


def _dijkstra(graph, source: int, reverse: bool = False, target: int | None = None, potential=None):
    """``dijkstra`` on node indices, unchecked."""
    heads = _reversed(graph) if reverse else [graph.out_edges(v) for v in range(len(graph.nodes))]
    h = np.zeros(len(graph.nodes)) if potential is None else np.asarray(potential, float)
    dist = np.full(len(graph.nodes), np.inf)
    dist[source] = 0.0
    heap, relaxed, done = [(h[source], source)], 0, np.zeros(len(graph.nodes), bool)
    while heap:
        _, v = heapq.heappop(heap)
        if done[v]:
            continue
        done[v] = True
        if v == target:
            break
        d = dist[v]
        for w, weight in heads[v]:
            relaxed += 1
            if d + weight < dist[w]:
                dist[w] = d + weight
                heapq.heappush(heap, (d + weight + h[w], w))
    return dist, relaxed


def _reversed(graph) -> list[list[tuple[int, float]]]:
    back = [[] for _ in graph.nodes]
    for a, b, w in graph.edges:
        back[b].append((a, w))
    return back


def landmark_heuristic(graph, target, landmarks: int = 4, seed: int = 0) -> np.ndarray:
    """ALT's lower bound on the cost to ``target`` for every node (node order), from ``landmarks``
    nodes picked farthest-first (the first at random, ``seed``; a node already chosen is not
    chosen again); the exact distances from and to each by scipy's Dijkstra."""
    landmarks = check_int("landmarks", landmarks, 1, len(graph.nodes))
    g = graph.index(target)
    csgraph = require("scipy.sparse.csgraph", "graphs", "landmark_heuristic")
    forward = graph.to_scipy()[0]
    backward = forward.T.tocsr()
    distances = lambda matrix, v: csgraph.dijkstra(matrix, directed=True, indices=v)   # explicit zeros are edges
    rng = np.random.default_rng(seed)
    chosen = [int(rng.integers(len(graph.nodes)))]
    spread = distances(forward, chosen[0])
    bound = np.zeros(len(graph.nodes))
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
    return bound


def _heuristic(graph, target: int, heuristic) -> np.ndarray:
    n = len(graph.nodes)
    if heuristic is None or (np.ndim(heuristic) == 0 and not isinstance(heuristic, str)
                             and not callable(heuristic) and heuristic == 0):
        return np.zeros(n)
    if isinstance(heuristic, str):
        if heuristic != "alt":
            raise ValueError(f"heuristic must be None, 'alt', a function of a node's name or an array of "
                             f"{n} values, got {heuristic!r}")
        return landmark_heuristic(graph, graph.nodes[target], landmarks=min(4, n))
    values = _checked_values(graph, heuristic, "heuristic", target)
    values[target] = 0.0
    return values


def _checked_values(graph, given, what: str, target: int | None = None) -> np.ndarray:
    """One value per node (an array in node order, or a function of a node's name), each ``>= 0``
    and not NaN; ``+inf`` (a node that cannot reach the target) is allowed; ``target`` is not checked."""
    n = len(graph.nodes)
    if callable(given):
        values = np.array([float(given(name)) for name in graph.nodes])
    else:
        try:
            values = np.array(given, float)
        except (TypeError, ValueError):
            raise TypeError(f"{what} must be an array of {n} numbers or a function of a node's name, "
                            f"got {type(given).__name__}") from None
        if values.shape != (n,):
            raise ValueError(f"a {what} array must hold one value per node, shape ({n},), got {values.shape}")
    bad = np.isnan(values) | (values < 0)
    if target is not None:
        bad[target] = False
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"the {what} must be >= 0 (or +inf) at every node; at {graph.nodes[i]!r} it is "
                         f"{values[i]!r}")
    return values


def continuations(graph, node: int, target: int, horizon: int, blocked) -> tuple[list, list, int]:
    """Every continuation of the window at ``node`` (depth first), its cost in edges, and the edges
    scanned: ``(paths as node lists, edge costs, scanned)``; a path that cannot be continued before
    ``horizon`` edges (a dead end, or every head already on it or ``blocked``) is not one.  More than
    ``MAX_CONTINUATIONS`` are refused as soon as they are found."""
    paths, costs, scanned, limit = [], [], 0, MAX_CONTINUATIONS
    stack = [(node, [node], 0.0)]
    while stack:
        v, path, cost = stack.pop()
        if v == target or len(path) - 1 == horizon:
            paths.append(path)
            costs.append(cost)
            if len(paths) > limit:
                raise ValueError(f"the window at {graph.nodes[node]!r} has more than {limit} continuations of "
                                 f"{horizon} edges: use a shorter control_horizon")
            continue
        edges = graph.out_edges(v)
        scanned += len(edges)
        for w, weight in reversed(edges):   # reversed onto the stack: popped in the given order
            if not blocked[w] and w not in path:
                stack.append((w, path + [w], cost + weight))
    return paths, costs, scanned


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
        if not paths:   # a dead end: step back, the node stays excluded
            nodes.pop()
            steps += 1
            incumbent = None
            status = int(RESULTS.infeasible) if not nodes else status
            continue
        scores = np.full(1 << max(len(paths) - 1, 1).bit_length(), np.inf)
        scores[:len(paths)] = np.asarray(edge_costs) + h[[p[-1] for p in paths]]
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
    return _Walk(nodes, cost, reached, steps, queries, windows, scanned, status)


@partial(jax.jit, static_argnums=(4,))
def _window_search(scores, key, window, threshold, gas):
    """``grover_min`` of a checked window under ``fold_in(key, window)``: the same result without the
    per-call checks and dispatch (a walk runs thousands of windows)."""
    return grover_min_traced(jnp.asarray(scores, jnp.float64), jax.random.fold_in(key, window),
                             jnp.asarray(threshold, jnp.float64), gas)


def _edge_weight(graph, a: int, b: int) -> float:
    return next(w for head, w in graph.out_edges(a) if head == b)
