"""Graphs: the paper's Table I, and random DAGs against exact dynamic programming."""


import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.graphs.compact import compact_costs, compact_encoding, decode_compact
from quantgraph.graphs.dag import decode_path, path_costs, path_encoding


def _all_paths(edges, source, target):
    """Independent enumeration of every path by depth-first search."""
    out = {}
    for u, v, w in edges:
        out.setdefault(u, []).append((v, w))
    found = []

    def walk(node, path, cost):
        if node == target:
            found.append((tuple(path), cost))
            return
        for v, w in out.get(node, []):
            walk(v, path + [v], cost + w)

    walk(source, [source], 0.0)
    return found


@pytest.mark.parametrize("encoding", ["per-step", "compact"])
def test_paper_static_graph_reproduces_table_one(encoding):
    sol = qg.solve_graph(qg.paper_static_graph(), "a", "h", jax.random.key(0), encoding=encoding)
    costs = sorted(c for _, c in sol.paths)
    assert costs == [18, 22, 23, 29, 34]
    table = {tuple(p): c for p, c in sol.paths}
    assert table[("a", "d", "e", "h")] == 23
    assert table[("a", "d", "e", "f", "g", "h")] == 18
    assert table[("a", "b", "c", "f", "g", "h")] == 22
    assert table[("a", "b", "c", "d", "e", "h")] == 34
    assert table[("a", "b", "c", "d", "e", "f", "g", "h")] == 29
    assert sol.local_path == ["a", "b", "c", "f", "g", "h"] and sol.local_cost == 22
    assert sol.pruned_fraction == pytest.approx(0.6)
    assert sol.path == ["a", "d", "e", "f", "g", "h"] and sol.cost == 18 and sol.optimal


def _random_dag(rng, n, max_degree=None):
    names = list(rng.permutation([f"n{i}" for i in range(n // 2)] + list(range(n - n // 2))))
    names = [str(x) if isinstance(x, str) else int(x) for x in names]
    max_degree = int(rng.integers(1, 4)) if max_degree is None else max_degree
    edges = []
    for i in range(n - 1):
        heads = rng.choice(np.arange(i + 1, n), size=min(int(rng.integers(1, max_degree + 1)), n - 1 - i),
                           replace=False)
        edges += [(names[i], names[int(j)], float(rng.integers(1, 20))) for j in heads]
    return edges, names[0], names[-1]


PAD_STEPS, PAD_NODES = 8, 24   # every padded graph: 8 steps of 2 bits, 24 nodes


def _padded(edges, source, target):
    """The same paths on shared shapes: a chain of zero-weight edges into ``source`` brings the longest
    path to ``PAD_STEPS`` edges (``0 + w`` is ``w``, so every path keeps its cost bit for bit), and an
    unreachable star of out-degree 3 (2 bits per step, 4 slots) and isolated nodes make ``PAD_NODES``
    nodes, so that each encoding's walk compiles once per window size, not once per graph.
    Returns ``(edges, source, nodes)``."""
    longest = max(len(p) - 1 for p, _ in _all_paths(edges, source, target))
    chain = [("pad", k) for k in range(PAD_STEPS - longest)] + [source]
    star = [(("x", 0), ("x", k), 1.0) for k in (1, 2, 3)]
    edges = [(a, b, 0.0) for a, b in zip(chain, chain[1:])] + edges + star
    named = {u for u, _, _ in edges} | {v for _, v, _ in edges}
    return edges, chain[0], [("iso", k) for k in range(PAD_NODES - len(named))]


def test_random_dags_agree_with_dynamic_programming(rng):
    """Random DAGs of 3 to 9 nodes (out-degrees 1 to 2 or 3, random weights), padded to shared
    shapes (``_padded``): the DP, the per-step encoding's strings (one per path) and QuantGraph's
    answer agree with an independent enumeration of the paths; the reversed pair has no path."""
    agree, cases = 0, 60
    for case in range(cases):
        core, s0, t = _random_dag(rng, int(rng.integers(3, 10)), max_degree=int(rng.integers(2, 4)))
        edges, s, isolated = _padded(core, s0, t)
        graph = qg.WeightedDAG.from_edges(edges, nodes=isolated)
        assert len(graph.nodes) == PAD_NODES
        truth, paths = min(c for _, c in _all_paths(core, s0, t)), _all_paths(edges, s, t)
        assert min(c for _, c in paths) == truth
        path, cost = qg.dag_shortest_path(graph, s, t)
        assert cost == truth
        enc = path_encoding(graph, s, t)
        assert (enc.steps, enc.bits_per_step) == (PAD_STEPS, 2)
        costs = np.asarray(path_costs(enc))
        valid = np.isfinite(costs)
        assert valid.sum() == len(paths)   # one string per path
        assert costs[valid].min() == truth
        sol = qg.solve_graph(graph, s, t, jax.random.key(case))
        assert sol.cost >= truth and sol.local_cost >= truth
        assert sum(w for (u, v, w) in edges for a, b in zip(sol.path, sol.path[1:]) if (u, v) == (a, b)) == sol.cost
        agree += sol.cost == truth
        if case % 10 == 0:   # refused before any search
            with pytest.raises(ValueError, match="no path"):
                qg.solve_graph(graph, t, s, jax.random.key(case))
    assert agree >= cases - 1, agree


def test_decode_path_inverts_the_walk():
    enc = path_encoding(qg.paper_static_graph(), "a", "h")
    costs = np.asarray(path_costs(enc))
    for s in np.flatnonzero(np.isfinite(costs)):
        assert decode_path(enc, s) is not None
    assert all(decode_path(enc, s) is None for s in np.flatnonzero(~np.isfinite(costs)))


@pytest.mark.parametrize("edges,match", [
    ([], "must not be empty"),
    ([("a", "b", 1), ("b", "a", 1)], "cycle"),
    ([("a", "a", 1)], "self-loop"),
    ([("a", "b", float("nan"))], "finite"),
    ([("a", "b", 1), ("a", "b", 2)], "given twice"),
    ([("a", "b")], "tail, head, weight"),
    ([(1.5, "b", 1)], "hashable"),
    ([("a", "b", -1.0)], "must be >= 0"),
])
def test_bad_graphs(edges, match):
    with pytest.raises((ValueError, TypeError), match=match):
        qg.WeightedDAG.from_edges(edges)


def test_bad_endpoints():
    g = qg.paper_static_graph()
    with pytest.raises(ValueError, match="not in the graph"):
        qg.solve_graph(g, "a", "z", jax.random.key(0))
    with pytest.raises(ValueError, match="no path"):
        qg.solve_graph(g, "h", "a", jax.random.key(0))


def test_graph_solutions_carry_result_codes_and_throw_raises():
    from quantgraph.search.results import RESULTS, SolveError

    graph = qg.paper_static_graph()
    sol = qg.solve_graph(graph, "a", "h", jax.random.key(0))
    assert (sol.status, sol.local_status) == (RESULTS.successful, RESULTS.successful) and sol.optimal
    tight = qg.GasConfig(max_queries=1)
    short = qg.solve_graph(graph, "a", "h", jax.random.key(0), gas=tight)
    assert short.status == RESULTS.budget_spent and short.cost <= sol.local_cost  # still a path
    with pytest.raises(SolveError, match="budget_spent"):
        qg.solve_graph(graph, "a", "h", jax.random.key(0), gas=tight, throw=True)
    budget = qg.GasConfig(max_queries=1, stop="budget")
    assert qg.solve_graph(graph, "a", "h", jax.random.key(0), gas=budget, throw=True).status == RESULTS.budget_spent
    with pytest.raises(TypeError, match="throw must be True or False"):
        qg.solve_graph(graph, "a", "h", jax.random.key(0), throw="yes")


def _sparse_dag(rng, n, most_paths=2**16):
    """A random DAG on ``n`` nodes (names mixed ints, strings and tuples) from node 0 to node n−1,
    every node on some path, with at most ``most_paths`` paths: one edge forward of 1–3 nodes each,
    a second with a probability set by ``n``."""
    names = [i if i % 3 == 0 else (f"v{i}" if i % 3 == 1 else (i, "t")) for i in range(n)]
    while True:
        extra = min(1.0, 30.0 / n)
        edges = {}
        for i in range(n - 1):
            heads = {min(n - 1, i + int(rng.integers(1, 4)))}
            if rng.random() < extra:
                heads.add(min(n - 1, i + int(rng.integers(1, 6))))
            for j in heads:
                edges[(i, j)] = float(rng.integers(0, 20))
        listed = [(names[i], names[j], w) for (i, j), w in edges.items()]
        graph = qg.WeightedDAG.from_edges(listed)
        if compact_encoding(graph, names[0], names[-1]).n_paths <= most_paths:
            return listed, names[0], names[-1]


def test_compact_encoding_is_a_bijection_onto_the_paths(rng):
    """On 200 random DAGs: the strings below P decode to the DFS paths, each once, with their costs
    (host decode on all, the vectorised JAX walk on every tenth), and nothing at or above P."""
    for case in range(200):
        edges, s, t = _random_dag(rng, int(rng.integers(3, 14))) if case % 2 else _sparse_dag(rng, 12)
        truth = _all_paths(edges, s, t)
        if not truth:
            continue
        graph = qg.WeightedDAG.from_edges(edges)
        enc = compact_encoding(graph, s, t)
        assert enc.n_paths == len(truth) and 2 ** (enc.n_bits - 1) < max(enc.n_paths, 2) <= 2**enc.n_bits
        decoded = [tuple(graph.nodes[v] for v in decode_compact(enc, i)) for i in range(enc.n_paths)]
        assert sorted(decoded, key=repr) == sorted((p for p, _ in truth), key=repr)
        assert decode_compact(enc, enc.n_paths) is None and decode_compact(enc, -1) is None
        if case % 10 == 0:
            costs = np.asarray(compact_costs(enc))
            by_path = dict(truth)
            np.testing.assert_allclose(costs[:enc.n_paths], [by_path[p] for p in decoded], rtol=0, atol=1e-12)
            assert np.isinf(costs[enc.n_paths:]).all()


def test_compact_solve_graph_equals_dynamic_programming_on_6_to_40_nodes(rng):
    """solve_graph (compact, the default) against DP on random DAGs of 6, 18, 30 and 40 nodes
    (windows of up to 16 bits), 30 keys each: at most 1 % of the 120 searches miss the optimum
    (GroverMin's measured failure rate is below 0.5 % at these sizes), and the path reported always
    costs what it says.  One graph per size: four window shapes to compile, not one per search."""
    misses, runs, widths = 0, 0, set()
    for n in (6, 18, 30, 40):
        edges, s, t = _sparse_dag(rng, n)
        graph = qg.WeightedDAG.from_edges(edges)
        _, truth = qg.dag_shortest_path(graph, s, t)
        weights = {(u, v): w for u, v, w in edges}
        widths.add(compact_encoding(graph, s, t).n_bits)
        for case in range(30):
            sol = qg.solve_graph(graph, s, t, jax.random.key(100 * n + case))
            assert sol.path[0] == s and sol.path[-1] == t
            assert sum(weights[a, b] for a, b in zip(sol.path, sol.path[1:])) == sol.cost >= truth
            misses += sol.cost != truth
            runs += 1
    assert max(widths) >= 10 and len(widths) >= 3, widths
    assert misses <= runs // 100, misses


def test_networkx_and_scipy_round_trips(rng):
    nx = pytest.importorskip("networkx")
    sparse = pytest.importorskip("scipy.sparse")
    for _ in range(20):
        edges, s, t = _sparse_dag(rng, int(rng.integers(4, 30)))
        graph = qg.WeightedDAG.from_edges(edges)
        as_nx = graph.to_networkx()
        assert isinstance(as_nx, nx.DiGraph) and set(as_nx.nodes) == set(graph.nodes)
        assert {(u, v, d["weight"]) for u, v, d in as_nx.edges(data=True)} == set(edges)
        back = qg.WeightedDAG.from_networkx(as_nx)
        assert set(back.nodes) == set(graph.nodes)
        assert {(back.nodes[a], back.nodes[b], w) for a, b, w in back.edges} == set(edges)
        assert qg.dag_shortest_path(back, s, t)[1] == nx.dijkstra_path_length(as_nx, s, t)
        matrix, nodes = graph.to_scipy()
        assert sparse.issparse(matrix) and nodes == list(graph.nodes)
        again = qg.WeightedDAG.from_scipy(matrix, nodes)
        assert set(again.nodes) == set(graph.nodes)   # zero weights kept by the sparse matrix
        assert {(again.nodes[a], again.nodes[b], w) for a, b, w in again.edges} == set(edges)
    relabelled = nx.DiGraph()
    relabelled.add_edge("x", "y", cost=2.5)
    relabelled.add_edge("y", "z")   # no attribute: weight 1, as networkx's shortest paths read it
    dag = qg.WeightedDAG.from_networkx(relabelled, weight="cost")
    assert qg.dag_shortest_path(dag, "x", "z") == (["x", "y", "z"], 3.5)
    dense = np.array([[0, 2.0, 0], [0, 0, 3.0], [0, 0, 0]])   # a dense matrix's zeros are no edge
    assert qg.dag_shortest_path(qg.WeightedDAG.from_scipy(dense), 0, 2) == ([0, 1, 2], 5.0)


def test_bad_graphs_from_the_ecosystem():
    nx = pytest.importorskip("networkx")
    sparse = pytest.importorskip("scipy.sparse")
    with pytest.raises(TypeError, match="networkx.DiGraph"):
        qg.WeightedDAG.from_networkx(nx.path_graph(3))
    with pytest.raises(TypeError, match="no parallel edges"):
        qg.WeightedDAG.from_networkx(nx.MultiDiGraph([(0, 1), (0, 1)]))
    with pytest.raises(ValueError, match="cycle"):
        qg.WeightedDAG.from_networkx(nx.DiGraph([(0, 1), (1, 2), (2, 0)]))
    with pytest.raises(ValueError, match="must be >= 0"):
        qg.WeightedDAG.from_networkx(nx.DiGraph([(0, 1, {"weight": -1.0})]))
    with pytest.raises(ValueError, match="finite"):
        qg.WeightedDAG.from_scipy(np.array([[0, np.inf], [0, 0]]))
    with pytest.raises(ValueError, match="square"):
        qg.WeightedDAG.from_scipy(sparse.csr_array(np.ones((2, 3))))
    with pytest.raises(ValueError, match="name the 2 rows"):
        qg.WeightedDAG.from_scipy(np.array([[0, 1.0], [0, 0]]), nodes=["a"])
    with pytest.raises(TypeError, match="hashable"):
        qg.WeightedDAG.from_edges([(["a"], "b", 1.0)])
    graph = qg.WeightedDAG.from_edges([("a", "b", 1.0), ("c", "d", 1.0)])
    for encoding in ("compact", "per-step"):
        with pytest.raises(ValueError, match="no path"):
            qg.solve_graph(graph, "a", "d", jax.random.key(0), encoding=encoding)
        with pytest.raises(ValueError, match="must differ"):
            qg.solve_graph(graph, "a", "a", jax.random.key(0), encoding=encoding)
    with pytest.raises(ValueError, match="encoding must be one of"):
        qg.solve_graph(graph, "a", "b", jax.random.key(0), encoding="layered")


def _random_digraph(rng, n, p=0.25):
    """A random digraph with cycles and positive weights (names ints), every node reaching every other."""
    edges = {}
    for i in range(n):
        for j in range(n):
            if i != j and rng.random() < p:
                edges[(i, j)] = float(rng.integers(1, 10))
    for i in range(n - 1):   # a ring keeps every node connected to every other
        edges.setdefault((i, i + 1), float(rng.integers(1, 10)))
    edges.setdefault((n - 1, 0), 1.0)
    return [(a, b, w) for (a, b), w in edges.items()]


def test_receding_mode_with_the_exact_cost_to_go_is_dijkstra(rng):
    """h = the exact cost-to-go (Dijkstra on the reversed graph): the walk's cost is the optimum at
    every control horizon, on digraphs with cycles (positive weights) and on DAGs (zero weights
    too); the path is simple and costs what it says."""
    for case in range(12):
        edges = _random_digraph(rng, int(rng.integers(5, 25))) if case % 3 else _sparse_dag(rng, 20)[0]
        graph = qg.WeightedDigraph.from_edges(edges)
        s, t = edges[0][0], (edges[-1][1] if case % 3 == 0 else max(graph.nodes, key=repr))
        if s == t:
            continue
        exact, _ = qg.dijkstra(graph, t, reverse=True)
        weights = {(u, v): w for u, v, w in edges}
        for n_c in (1, 2, 3):
            walk = qg.solve_graph(graph, s, t, jax.random.key(case), mode="receding", control_horizon=n_c,
                                  heuristic=exact)
            assert walk.reached and walk.cost == pytest.approx(walk.optimum, abs=1e-9) and walk.gap == pytest.approx(0)
            assert walk.path[0] == s and walk.path[-1] == t and len(set(walk.path)) == len(walk.path)
            assert sum(weights[a, b] for a, b in zip(walk.path, walk.path[1:])) == pytest.approx(walk.cost)
            assert walk.windows >= 1 and walk.queries > 0 and walk.edges_scanned > 0 and walk.dijkstra_relaxed > 0


def test_receding_mode_reaches_the_target_with_any_heuristic(rng):
    """With h = 0 or ALT, every control horizon: the walk reaches the target of every connected
    instance (depth first, stepping back from dead ends), and ALT never overestimates."""
    for case in range(8):
        edges = _random_digraph(rng, int(rng.integers(8, 30)), p=0.1)
        graph = qg.WeightedDigraph.from_edges(edges)
        t = graph.nodes[-1]
        exact, _ = qg.dijkstra(graph, t, reverse=True)
        alt = qg.landmark_heuristic(graph, t, landmarks=3, seed=case)
        assert (alt <= exact + 1e-9).all() and alt[graph.index(t)] == 0
        for heuristic in (None, "alt"):
            for n_c in (1, 2):
                walk = qg.solve_graph(graph, graph.nodes[0], t, jax.random.key(case), mode="receding",
                                      control_horizon=n_c, heuristic=heuristic)
                assert walk.reached and walk.path[-1] == t and walk.cost >= walk.optimum - 1e-9
                assert walk.steps >= len(walk.path) - 1 and len(set(walk.path)) == len(walk.path)


def test_dijkstra_equals_networkx():
    nx = pytest.importorskip("networkx")
    rng = np.random.default_rng(3)
    graph = qg.WeightedDigraph.from_edges(_random_digraph(rng, 40, p=0.1))
    dist, relaxed = qg.dijkstra(graph, graph.nodes[0])
    want = nx.single_source_dijkstra_path_length(graph.to_networkx(), graph.nodes[0])
    assert relaxed == len(graph.edges)   # every edge of reachable nodes relaxed once
    for name, d in want.items():
        assert dist[graph.index(name)] == pytest.approx(d)


def test_receding_mode_refuses_what_it_cannot_do():
    cyclic = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "a", 1.0), ("b", "c", 2.0), ("d", "a", 1.0)])
    key = jax.random.key(0)
    with pytest.raises(TypeError, match="use mode='receding'"):
        qg.solve_graph(cyclic, "a", "c", key)
    with pytest.raises(ValueError, match="no path"):
        qg.solve_graph(cyclic, "a", "d", key, mode="receding")
    with pytest.raises(ValueError, match="control_horizon"):
        qg.solve_graph(cyclic, "a", "c", key, mode="receding", control_horizon=0)
    with pytest.raises(ValueError, match="one value per node"):
        qg.solve_graph(cyclic, "a", "c", key, mode="receding", heuristic=[0.0, 1.0])
    with pytest.raises(ValueError, match=r">= 0 \(or \+inf\) at every node"):
        qg.solve_graph(cyclic, "a", "c", key, mode="receding", heuristic=lambda name: -1.0)
    with pytest.raises(ValueError, match="heuristic must be None, 'alt'"):
        qg.solve_graph(cyclic, "a", "c", key, mode="receding", heuristic="euclid")
    with pytest.raises(ValueError, match="mode must be one of"):
        qg.solve_graph(cyclic, "a", "c", key, mode="astar")
    with pytest.raises(ValueError, match="belong to mode='receding'"):
        qg.solve_graph(qg.paper_static_graph(), "a", "h", key, control_horizon=3)
    with pytest.raises(ValueError, match="encoding belongs to mode='monolithic'"):
        qg.solve_graph(cyclic, "a", "c", key, mode="receding", encoding="per-step")
    walk = qg.solve_graph(cyclic, "a", "c", key, mode="receding", control_horizon=4)
    assert walk.reached and walk.path == ["a", "b", "c"] and walk.cost == 3.0 == walk.optimum


def test_single_pair_dijkstra_and_a_star_settle_the_target_with_less_work(rng):
    """Stopping at the target, and A* with a consistent potential (the exact cost-to-go, and ALT),
    give the same target distance with no more relaxations than the full single-source run."""
    for case in range(6):
        graph = qg.WeightedDigraph.from_edges(_random_digraph(rng, 60, p=0.05))
        s, t = graph.nodes[0], graph.nodes[-1]
        at = graph.index(t)
        full, everything = qg.dijkstra(graph, s)
        early, some = qg.dijkstra(graph, s, target=t)
        exact, _ = qg.dijkstra(graph, t, reverse=True)
        for potential in (exact, qg.landmark_heuristic(graph, t, landmarks=2, seed=case)):
            star, fewer = qg.dijkstra(graph, s, target=t, potential=potential)
            assert star[at] == pytest.approx(full[at]) and fewer <= some
        assert early[at] == pytest.approx(full[at]) and some <= everything == len(graph.edges)


def test_receding_mode_edge_cases(monkeypatch):
    """The exact cost-to-go of a DAG with a branch that cannot reach the target (+inf there), ALT on
    a 3-node graph, a window with too many continuations refused before it is enumerated, a
    heuristic array given to the monolithic mode, and dijkstra's names."""
    from quantgraph.graphs import receding

    key = jax.random.key(0)
    dag = qg.WeightedDigraph.from_edges([("s", "a", 1.0), ("s", "x", 0.5), ("a", "t", 1.0), ("x", "y", 1.0)])
    exact, _ = qg.dijkstra(dag, "t", reverse=True)
    assert np.isinf(exact[dag.index("x")])
    walk = qg.solve_graph(dag, "s", "t", key, mode="receding", heuristic=exact)
    assert walk.path == ["s", "a", "t"] and walk.cost == 2.0 == walk.optimum
    small = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 1.0)])
    assert qg.solve_graph(small, "a", "c", key, mode="receding", heuristic="alt").cost == 2.0
    complete = qg.WeightedDigraph.from_edges([(i, j, 1.0) for i in range(14) for j in range(i + 1, 14)])
    monkeypatch.setattr(receding, "MAX_CONTINUATIONS", 100)
    with pytest.raises(ValueError, match="more than 100 continuations"):
        qg.solve_graph(complete, 0, 13, key, mode="receding", control_horizon=12)
    with pytest.raises(ValueError, match="belong to mode='receding'"):
        qg.solve_graph(qg.paper_static_graph(), "a", "h", key, heuristic=np.zeros(8))
    with pytest.raises(ValueError, match="not in the graph"):
        qg.dijkstra(dag, "q")
    with pytest.raises(ValueError, match=r"potential must be >= 0 \(or \+inf\)"):
        qg.dijkstra(dag, "s", potential=[0.0, -1.0, 0.0, 0.0, 0.0])
