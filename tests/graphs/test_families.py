"""Graphs in bulk: the vectorised constructor, the study's random families, the landmark bound by
scipy, and the receding walk's fast window search, each against an independent computation."""

import math

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.graphs import families
from quantgraph.graphs import receding


def _random_arrays(rng, n, m):
    pairs = {(int(a), int(b)) for a, b in rng.integers(0, n, (m, 2)) if a != b}
    tails, heads = (np.array(c) for c in zip(*sorted(pairs, key=lambda p: rng.random())))
    return tails, heads, rng.integers(0, 10, tails.size).astype(float)


@pytest.mark.parametrize("kind", [qg.WeightedDigraph, qg.WeightedDAG])
def test_from_arrays_equals_from_edges(kind):
    rng = np.random.default_rng(0)
    for case in range(30):
        n = int(rng.integers(3, 30))
        tails, heads, weights = _random_arrays(rng, n, 3 * n)
        if kind is qg.WeightedDAG:   # orient every edge forward in a random order of the nodes
            rank = rng.permutation(n)
            forward = rank[tails] < rank[heads]
            tails, heads = np.where(forward, tails, heads), np.where(forward, heads, tails)
            _, first = np.unique(tails * n + heads, return_index=True)   # (a, b) and (b, a) became one pair
            first.sort()
            tails, heads, weights = tails[first], heads[first], weights[first]
        names = [f"v{i}" for i in range(n)]
        by_edges = kind.from_edges([(names[a], names[b], w) for a, b, w in zip(tails, heads, weights)])
        by_arrays = kind.from_arrays(tails, heads, weights, nodes=names)
        assert set(by_arrays.nodes) == set(names) and len(by_arrays.nodes) == n   # edgeless nodes kept
        assert len(by_edges.nodes) == len(set(tails) | set(heads))
        as_names = lambda g: [(g.nodes[a], g.nodes[b], w) for a, b, w in g.edges]
        assert as_names(by_arrays) == as_names(by_edges)   # the same edges in the same order
        np.testing.assert_array_equal(by_arrays.weights, weights)
        if kind is qg.WeightedDAG:
            position = {v: i for i, v in enumerate(by_arrays.nodes)}
            assert all(position[by_arrays.nodes[a]] < position[by_arrays.nodes[b]] for a, b, _ in by_arrays.edges)


def test_from_arrays_refusals():
    ok = (np.array([0, 1]), np.array([1, 2]), np.array([1.0, 2.0]))
    cases = [
        ((np.array([0, 1]), np.array([1, 2]), np.array([1.0, -2.0])), {}, ValueError, r"weights\[1\].*>= 0"),
        ((np.array([0, 1]), np.array([1, 2]), np.array([1.0, np.nan])), {}, ValueError, r"weights\[1\]"),
        ((np.array([0, 1]), np.array([1, 1]), np.array([1.0, 2.0])), {}, ValueError, "self-loop"),
        ((np.array([0, 0]), np.array([1, 1]), np.array([1.0, 2.0])), {}, ValueError, "given twice"),
        ((np.array([0, 5]), np.array([1, 2]), np.array([1.0, 2.0])), {"nodes": "abc"}, ValueError,
         r"tails\[1\] = 5 is not a node index in 0 … 2"),
        ((np.array([0, -1]), np.array([1, 2]), np.array([1.0, 2.0])), {}, ValueError, r"tails\[1\] = -1"),
        ((np.array([0.0, 1.0]), np.array([1, 2]), np.array([1.0, 2.0])), {}, TypeError, "integer node indices"),
        ((np.array([True, False]), np.array([1, 2]), np.array([1.0, 2.0])), {}, TypeError, "integer node indices"),
        ((np.array([0, 1]), np.array([1, 2, 0]), np.array([1.0, 2.0])), {}, ValueError, "one length"),
        ((np.array([], int), np.array([], int), np.array([])), {}, ValueError, "the graph has no edges"),
        (ok, {"nodes": ["a", "a", "b"]}, ValueError, "twice"),
        (ok, {"nodes": [0.5, 1, 2]}, TypeError, "hashable"),
        ((np.array([0, 1]), np.array([1, 2]), np.array(["x", "y"])), {}, TypeError, "numbers"),
    ]
    for args, kwargs, error, match in cases:
        with pytest.raises(error, match=match):
            qg.WeightedDigraph.from_arrays(*args, **kwargs)
    with pytest.raises(ValueError, match="cycle"):
        qg.WeightedDAG.from_arrays(np.array([0, 1, 2]), np.array([1, 2, 0]), np.ones(3))


def test_scipy_round_trip_keeps_edgeless_nodes():
    sparse = pytest.importorskip("scipy.sparse")
    matrix = sparse.csr_array((np.array([0.0, 2.0, 3.0]), (np.array([0, 0, 3]), np.array([1, 3, 1]))), shape=(5, 5))
    graph = qg.WeightedDigraph.from_scipy(matrix)
    back, nodes = graph.to_scipy()
    assert nodes == [0, 1, 2, 3, 4] and back.shape == (5, 5) and back.nnz == 3   # the explicit zero kept
    np.testing.assert_array_equal(back.toarray(), matrix.toarray())


def _scc_reaches(graph, a, b):
    return math.isfinite(qg.dijkstra(graph, a)[0][graph.index(b)])


@pytest.mark.parametrize("seed", range(3))
def test_random_dag_family(seed):
    inst = families.random_dag(200, seed)
    g = inst.graph
    assert isinstance(g, qg.WeightedDAG) and len(g.nodes) == 200
    edges = {(g.nodes[a], g.nodes[b]): w for a, b, w in g.edges}
    assert all((i, i + 1) in edges for i in range(199))                  # the backbone
    assert all(a < b for a, b in edges) and set(edges.values()) <= set(map(float, range(1, 10)))
    assert 3 * 199 < len(edges) < 4 * 199
    assert (inst.source, inst.target) == (0, 199) and _scc_reaches(g, 0, 199)
    assert families.random_dag(200, seed).graph == g                     # a pure function of the seed


@pytest.mark.parametrize("directed", [False, True])
def test_grid_family(directed):
    side = 7
    inst = families.grid_graph(side, 3, directed=directed)
    g = inst.graph
    undirected = 2 * side * (side - 1)
    assert len(g.nodes) == side**2 and len(g.edges) == (undirected if directed else 2 * undirected)
    for a, b, w in g.edges:
        (i, j), (k, l) = divmod(g.nodes[a], side), divmod(g.nodes[b], side)
        assert abs(i - k) + abs(j - l) == 1 and 1 <= w <= 9
        assert not directed or (k - i, l - j) in ((0, 1), (1, 0))
        np.testing.assert_array_equal(inst.positions[b] - inst.positions[a], [k - i, l - j])
    assert isinstance(g, qg.WeightedDAG) == directed
    assert _scc_reaches(g, inst.source, inst.target)


def test_geometric_family_and_the_euclidean_bound():
    inst = families.geometric_graph(400, 1)
    g = inst.graph
    p = inst.positions
    edges = {(a, b): w for a, b, w in g.edges}
    r = math.sqrt(6.0 / (math.pi * 400))
    assert all((b, a) in edges for a, b in edges)                          # both directions
    assert all(abs(w - np.linalg.norm(p[a] - p[b])) < 1e-12 and w < r for (a, b), w in edges.items())
    assert _scc_reaches(g, inst.source, inst.target) and _scc_reaches(g, inst.target, inst.source)
    for instance in (inst, families.grid_graph(9, 0)):
        h = families.euclidean_heuristic(instance)
        graph = instance.graph
        exact = qg.dijkstra(graph, instance.target, reverse=True)[0]
        assert h[graph.index(instance.target)] == 0
        assert np.all(h <= exact + 1e-12)                                   # a lower bound
        assert all(h[a] <= w + h[b] + 1e-12 for a, b, w in graph.edges)      # consistent
    with pytest.raises(ValueError, match="no node positions"):
        families.euclidean_heuristic(families.random_dag(10, 0))


def test_family_refusals():
    with pytest.raises(ValueError, match="n must be"):
        families.random_dag(2, 0)
    with pytest.raises(ValueError, match="side must be"):
        families.grid_graph(1, 0)
    with pytest.raises(ValueError, match="degree must be"):
        families.geometric_graph(100, 0, degree=0)
    with pytest.raises(TypeError, match="degree must be a number"):
        families.geometric_graph(100, 0, degree=True)
    assert len(families.geometric_graph(100, 0, degree=np.int64(6)).graph.nodes) == 100
    with pytest.raises(ValueError, match="degree must be"):
        families.random_dag(10, 0, degree=10**12)
    with pytest.raises(ValueError, match="family must be one of"):
        families.build("tree", 10, 0)
    for bad in (-5, 0, 2.5, float("nan"), True):
        with pytest.raises((TypeError, ValueError), match="nodes must be"):
            families.build("grid", bad, 0)
    with pytest.raises(ValueError, match="past any graph's nodes"):
        qg.WeightedDigraph.from_arrays(np.array([0, 2**64 - 1], np.uint64), np.array([1, 2]), np.ones(2))


def test_landmark_bound_is_admissible_and_consistent():
    rng = np.random.default_rng(5)
    for case in range(8):
        inst = families.build(("grid", "geometric", "random-dag")[case % 3], int(rng.integers(30, 300)), case)
        g = inst.graph
        h = qg.landmark_heuristic(g, inst.target, landmarks=4, seed=case)
        exact = qg.dijkstra(g, inst.target, reverse=True)[0]
        finite = np.isfinite(exact)
        assert np.all(h[finite] <= exact[finite] + 1e-9)
        assert all(h[a] <= w + h[b] + 1e-9 for a, b, w in g.edges if finite[b])
        assert h[g.index(inst.target)] == 0


# (family, control horizon, local stage): 150-node walks whose windows all hold 2, 4 or 8 strings, so that
# each of the two searches compiles 3 times (N_c = 1 and 3 on every family made 13 sizes, 26 compiles,
# 88 s of 123); the geometric graph's local stage would search 16 out-edge slots, so it runs without one
FAST_WINDOW_CASES = [("random-dag", 1, True), ("grid", 1, True), ("directed-grid", 2, True),
                     ("directed-grid", 3, True), ("geometric", 1, False)]


def test_fast_window_search_gives_the_public_searchs_walk(monkeypatch):
    """Every window after the first goes through one jitted search: the walks equal those of
    ``grover_min`` called for every window (paths, costs, queries, status), on every family, on
    horizons of 1 to 3 edges (the incumbent a plan's tail) and with and without the local stage."""
    walks, sizes = {}, set()
    fast = receding._window_search
    for mode in ("fast", "public"):
        if mode == "fast":
            monkeypatch.setattr(receding, "_window_search", lambda scores, *args: sizes.add(len(scores)) or fast(
                scores, *args))
        else:
            monkeypatch.setattr(receding, "_window_search", lambda scores, key, w, threshold, gas: qg.grover_min(
                scores, jax.random.fold_in(key, w), threshold=threshold, config=gas))
        out = []
        for case, (family, n_c, local) in enumerate(FAST_WINDOW_CASES):
            inst = families.build(family, 150, case)
            h = qg.landmark_heuristic(inst.graph, inst.target)
            w = qg.solve_graph(inst.graph, inst.source, inst.target, jax.random.key(case), mode="receding",
                               control_horizon=n_c, heuristic=h, local=local)
            out.append((w.path, w.cost, w.queries, w.local_queries, w.windows, w.status))
        walks[mode] = out
    assert walks["fast"] == walks["public"]
    assert sum(windows for *_, windows, _ in walks["fast"]) > 50 and sizes == {2, 4, 8}
