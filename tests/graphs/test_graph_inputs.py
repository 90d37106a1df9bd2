"""Hostile inputs to the graphs room (issue 27): exact optimality flags, checked potentials and
heuristics, nodes kept, weights refused, overflow, empty graphs and sizes, each against an
independent truth (enumeration, scipy's Dijkstra, hand-computed values)."""

import itertools
import math
import time

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.graphs import families
from quantgraph.graphs.compact import compact_encoding
from quantgraph.graphs.dag import path_encoding
from quantgraph.search.results import RESULTS

KEY = jax.random.key(0)
KINDS = [qg.WeightedDigraph, qg.WeightedDAG]


# --- optimality flags compare exactly --------------------------------------------------------------

def _fold(weights):
    """A path's cost as every cost in the package: its weights added one by one from 0."""
    total = 0.0
    for w in weights:
        total = total + w
    return total


@pytest.mark.parametrize("encoding", ["compact", "per-step"])
def test_optimal_is_exact_on_near_ties(encoding):
    """64 two-edge paths costing 1 + k·1e-10 (the issue's case): a one-query search misses the
    cheapest path on most keys, and a miss is never flagged optimal (math.isclose flagged 13 of 20)."""
    edges = [e for k in range(64) for e in (("s", ("m", k), 0.5), (("m", k), "t", 0.5 + k * 1e-10))]
    graph = qg.WeightedDAG.from_edges(edges)
    truth = min(_fold([0.5, 0.5 + k * 1e-10]) for k in range(64))
    assert truth == 1.0
    misses = 0
    for seed in range(20):
        sol = qg.solve_graph(graph, "s", "t", jax.random.key(seed), gas=qg.GasConfig(max_queries=1), local=False,
                             encoding=encoding)
        assert sol.optimal == (sol.cost == truth), (seed, sol.cost)
        misses += sol.cost != truth
    assert misses >= 10   # the case is a real test: most searches miss


def test_optimal_equals_brute_force_on_float_weights():
    """The complete DAG on 5 nodes (8 paths) with random float weights whose sums round: ``optimal``
    is exactly ``cost == min`` over an independent enumeration of the paths' sums, for one-query
    searches, which sometimes find the cheapest path (then bit for bit) and mostly do not."""
    rng = np.random.default_rng(7)
    pairs = list(itertools.combinations(range(5), 2))
    paths = [[0, *inner, 4] for r in range(4) for inner in itertools.combinations(range(1, 4), r)]
    flagged = empty = 0
    for case in range(40):
        weight = {e: float(rng.random() * 10.0 ** int(rng.integers(-3, 3))) for e in pairs}
        graph = qg.WeightedDAG.from_edges([(a, b, w) for (a, b), w in weight.items()])
        truth = min(_fold([weight[e] for e in zip(p, p[1:])]) for p in paths)
        assert qg.dag_shortest_path(graph, 0, 4)[1] == truth
        for encoding in ("compact", "per-step"):
            for gas in (qg.GasConfig(max_queries=1),):
                sol = qg.solve_graph(graph, 0, 4, jax.random.key(case), gas=gas, local=False, encoding=encoding)
                if sol.path:
                    assert sol.cost == _fold([weight[e] for e in zip(sol.path, sol.path[1:])])
                else:   # the one query measured a string that is no path: no path is reported, nor a cost
                    assert sol.cost == math.inf and sol.status == RESULTS.budget_spent
                    empty += 1
                assert sol.optimal == (sol.cost == truth)
                flagged += sol.optimal
    assert flagged >= 3 and empty >= 1


def test_a_search_that_measured_no_path_reports_none():
    """One query, no local stage, and the string measured is no path (per-step strings past a node's
    out-degree): the solution used to pair string 0's path with cost inf and status infeasible, and
    ``throw`` named a window whose every string is infeasible."""
    from quantgraph.search.results import SolveError

    graph = qg.WeightedDAG.from_edges([(a, b, 1.0 + a) for a, b in itertools.combinations(range(5), 2)])
    one = qg.GasConfig(max_queries=1)
    seen = 0
    for seed in range(6):
        sol = qg.solve_graph(graph, 0, 4, jax.random.key(seed), gas=one, local=False, encoding="per-step")
        if math.isinf(sol.cost):
            seen += 1
            assert sol.path == [] and sol.status == RESULTS.budget_spent and not sol.optimal
            with pytest.raises(SolveError, match="budget_spent.*measured no path"):
                qg.solve_graph(graph, 0, 4, jax.random.key(seed), gas=one, local=False, encoding="per-step",
                               throw=True)
    assert seen >= 1


def test_receding_gap_is_exact_and_the_study_counts_it_exactly():
    """With the exact cost-to-go on float weights the walk's gap is exactly 0 (the same sums as
    Dijkstra's); the study counts a gap of one ulp as not optimal (it used 1e-9 · optimum)."""
    from quantgraph.studies.graph_scaling import _walk_optimal

    rng = np.random.default_rng(4)
    edges = [(a, b, float(rng.random() * 10.0 ** int(rng.integers(-3, 3)))) for a in range(12) for b in (a + 1, a + 2)
             if b < 12]
    graph = qg.WeightedDigraph.from_edges(edges + [(5, 2, 0.5)])   # a cycle too
    exact, _ = qg.dijkstra(graph, 11, reverse=True)
    walk = qg.solve_graph(graph, 0, 11, KEY, mode="receding", heuristic=exact, control_horizon=1)
    assert walk.gap == 0.0 and walk.cost == walk.optimum
    assert _walk_optimal({"gap": 0.0}) and not _walk_optimal({"gap": math.ulp(1.0)})
    assert not _walk_optimal({"gap": 1e-10}) and not _walk_optimal({"gap": None})


def test_warm_start_compares_the_loops_decisions():
    """The warm-start study's "closed loop = exhaustive loop" compares the controls (rounding passes,
    one level of the 10-bit grid does not), not the cost to a relative 1e-9."""
    from quantgraph.studies.warm_start import _same_loop

    us = np.linspace(-5, 5, 12)[:, None]
    assert _same_loop({"us": (us + 1e-14).tolist(), "cost": 2.0}, us, 1.0, 10.0)
    assert not _same_loop({"us": (us + 10 / 1023).tolist(), "cost": 1.0}, us, 1.0, 10.0)
    assert not _same_loop({"cost": 1.0 + 1e-12}, us, 1.0, 10.0) and _same_loop({"cost": 1.0}, us, 1.0, 10.0)


# --- potentials and heuristics are checked, and +inf nodes are settled right -----------------------

def test_dijkstra_potential_with_inf_nodes_and_no_target():
    """+inf at the nodes that cannot reach T: z's distance is 3 (s→y→x→z), not 11 (s→x→z)."""
    graph = qg.WeightedDigraph.from_edges([("s", "T", 1.0), ("s", "x", 10.0), ("s", "y", 1.0), ("y", "x", 1.0),
                                           ("x", "z", 1.0)])
    h = [1.0, 0.0, math.inf, math.inf, math.inf]
    dist, _ = qg.dijkstra(graph, "s", potential=h)
    np.testing.assert_array_equal(dist, [0.0, 1.0, 2.0, 1.0, 3.0])


def test_dijkstra_refuses_an_overestimating_potential():
    """h(a) = 10 on a path s→a→t of cost 2 (s→t costs 6): refused, naming the edge a→t."""
    graph = qg.WeightedDigraph.from_edges([("s", "a", 1.0), ("a", "t", 1.0), ("s", "t", 6.0)])
    with pytest.raises(ValueError, match=r"not consistent on the edge 'a'->'t'.*potential\['a'\] = 10\.0"):
        qg.dijkstra(graph, "s", target="t", potential=[0.0, 10.0, 0.0])


def _random_instance(rng, n):
    """A random digraph on ``n`` nodes with integer weights 0–9 and cycles, whose last quarter
    (``cut`` on) has no edge back: a region with cycles of its own that no earlier node is reached from."""
    cut = 3 * n // 4
    edges = {}
    for i in range(n):
        for j in range(n):
            if i != j and rng.random() < (0.3 if min(i, j) >= cut else 3.0 / n) and not (i >= cut > j):
                edges[(i, j)] = float(rng.integers(0, 10))
    edges.setdefault((0, 1), 1.0)
    edges.setdefault((cut - 1, cut), 1.0)
    graph = qg.WeightedDigraph.from_arrays(np.array([i for i, _ in edges]), np.array([j for _, j in edges]),
                                           np.array(list(edges.values())), nodes=range(n))
    return graph


def _scipy_distances(graph, source, reverse=False):
    from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

    matrix = graph.to_scipy()[0]
    return scipy_dijkstra(matrix.T.tocsr() if reverse else matrix, directed=True, indices=source)


def _consistent_potential(rng, to_target):
    """A random consistent potential from exact integer costs-to-go: ``⌊c·d⌋``, the max of two such
    (``+inf`` where the target is out of reach); integer weights keep every sum exact."""
    a, b = rng.random(2)
    with np.errstate(invalid="ignore"):
        h = np.maximum(np.floor(a * to_target), np.floor(b * to_target))
    return np.where(np.isinf(to_target), np.inf, h)


@pytest.mark.parametrize("reverse", [False, True])
def test_a_star_equals_scipy_dijkstra_with_random_consistent_potentials(reverse):
    rng = np.random.default_rng(11 + reverse)
    infinite = 0
    for case in range(25):
        n = int(rng.integers(6, 40))
        graph = _random_instance(rng, n)
        source, target = int(rng.integers(n)), int(rng.integers(3 * n // 4))
        truth = _scipy_distances(graph, source, reverse)
        to_target = _scipy_distances(graph, target, not reverse)   # the cost to the target along the search
        h = _consistent_potential(rng, to_target)
        infinite += int(np.isinf(h).sum())
        for potential in (h, lambda name, h=h: h[name]):
            dist, _ = qg.dijkstra(graph, source, reverse=reverse, potential=potential)
            np.testing.assert_array_equal(dist, truth)
            single, _ = qg.dijkstra(graph, source, reverse=reverse, target=target, potential=potential)
            assert single[target] == truth[target]
    assert infinite > 50   # +inf potentials were exercised


@pytest.mark.parametrize("entry", ["dijkstra", "receding-array", "receding-function"])
@pytest.mark.parametrize("case", ["overestimate", "inf-tail"])
def test_inconsistent_potentials_are_refused_everywhere(entry, case):
    """h(a) too large, or +inf at a node that reaches the target, fails the consistency check at every
    entry point and names the edge; +inf at a node that cannot reach the target passes."""
    graph = qg.WeightedDigraph.from_edges([("s", "a", 1.0), ("a", "t", 1.0), ("s", "t", 6.0), ("s", "x", 1.0)])
    bad = {"overestimate": [0.0, 10.0, 0.0, math.inf], "inf-tail": [0.0, math.inf, 0.0, math.inf]}[case]
    good = [2.0, 1.0, 0.0, math.inf]
    call = {"dijkstra": lambda h: qg.dijkstra(graph, "s", target="t", potential=h),
            "receding-array": lambda h: qg.solve_graph(graph, "s", "t", KEY, mode="receding", heuristic=h),
            "receding-function": lambda h: qg.solve_graph(graph, "s", "t", KEY, mode="receding",
                                                          heuristic=lambda name: h[graph.index(name)])}[entry]
    with pytest.raises(ValueError, match=r"not consistent on the edge 'a'->'t'"):
        call(bad)
    out = call(good)
    assert (out[0][graph.index("t")] if entry == "dijkstra" else out.cost) == 2.0


def test_landmark_bound_is_exactly_consistent_with_inf_at_dead_ends():
    """ALT on float-weighted geometric graphs (its differences used to miss consistency by up to 78
    ulps) and on graphs with dead ends: ``h(u) ≤ w + h(v)`` in floats on every edge, a lower bound
    on scipy's cost-to-go, ``+inf`` exactly where the target is out of reach, 0 at the target."""
    rng = np.random.default_rng(2)
    graphs = [(inst.graph, inst.target) for inst in (families.geometric_graph(800, s) for s in range(2))]
    graphs += [(g, int(rng.integers(len(g.nodes)))) for g in (_random_instance(rng, 30) for _ in range(6))]
    dead_seen = 0
    for graph, target in graphs:
        h = qg.landmark_heuristic(graph, target)
        to_target = _scipy_distances(graph, graph.index(target), reverse=True)
        assert h[graph.index(target)] == 0.0
        np.testing.assert_array_equal(np.isinf(h), np.isinf(to_target))
        assert np.all(h <= to_target)
        right = graph.weights + h[graph.heads]
        assert np.all((h[graph.tails] <= right) | np.isinf(right))
        dead_seen += int(np.isinf(h).sum())
        source = int(np.flatnonzero(np.isfinite(to_target))[0])
        np.testing.assert_array_equal(qg.dijkstra(graph, source, potential=h)[0], _scipy_distances(graph, source))
    assert dead_seen > 0


def test_landmark_counts():
    """The default is min(4, n); more than the graph's nodes, when asked for, is refused clearly."""
    two = qg.WeightedDigraph.from_edges([("a", "b", 1.0)])
    three = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 2.0)])
    np.testing.assert_array_equal(qg.landmark_heuristic(two, "b"), [1.0, 0.0])
    np.testing.assert_array_equal(qg.landmark_heuristic(three, "c"), [3.0, 2.0, 0.0])
    assert qg.solve_graph(three, "a", "c", KEY, mode="receding", heuristic="alt").cost == 3.0
    with pytest.raises(ValueError, match="landmarks = 4 is more than the graph's 3 nodes"):
        qg.landmark_heuristic(three, "c", landmarks=4)
    for bad in (0, -1):
        with pytest.raises(ValueError, match="landmarks must be >= 1"):
            qg.landmark_heuristic(three, "c", landmarks=bad)
    for bad in (2.0, True, "4"):
        with pytest.raises(TypeError, match="landmarks must be an integer"):
            qg.landmark_heuristic(three, "c", landmarks=bad)


@pytest.mark.parametrize("value", ["1.5", 1 + 0j, True, None, [1.0]])
def test_a_heuristic_function_returning_a_non_number_is_named(value):
    graph = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 1.0)])
    with pytest.raises(TypeError, match=r"heuristic must return a real number for every node; at 'a' it returned"):
        qg.solve_graph(graph, "a", "c", KEY, mode="receding", heuristic=lambda name: value)
    with pytest.raises(TypeError, match=r"potential must return a real number.*at 'a'"):
        qg.dijkstra(graph, "a", potential=lambda name: value)


@pytest.mark.parametrize("values", [["0", "1", "0"], [1j, 0, 0], np.array([True, False, False]), [0.0, True, 0.0],
                                    {"a": 1}])
def test_heuristic_arrays_of_non_numbers_are_refused(values):
    graph = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 1.0)])
    with pytest.raises(TypeError, match="heuristic"):
        qg.solve_graph(graph, "a", "c", KEY, mode="receding", heuristic=values)
    with pytest.raises(TypeError, match="potential"):
        qg.dijkstra(graph, "a", potential=values)


def test_alt_dead_ends_are_never_entered_by_the_walk():
    """A branch s→x→y that cannot reach t: ALT is +inf there, and the walk's windows drop it."""
    graph = qg.WeightedDigraph.from_edges([("s", "x", 0.1), ("x", "y", 0.1), ("s", "a", 1.0), ("a", "t", 1.0)])
    h = qg.landmark_heuristic(graph, "t")
    assert np.isinf(h[graph.index("x")]) and np.isinf(h[graph.index("y")])
    for n_c in (1, 2):
        walk = qg.solve_graph(graph, "s", "t", KEY, mode="receding", heuristic="alt", control_horizon=n_c)
        assert walk.path == ["s", "a", "t"] and walk.steps == 2


# --- networkx nodes kept ----------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_from_networkx_keeps_isolated_nodes(kind):
    nx = pytest.importorskip("networkx")
    graph = nx.DiGraph()
    graph.add_nodes_from(["p", "q", "r"])
    graph.add_edge("p", "q", weight=2.0)
    ours = kind.from_networkx(graph)
    assert sorted(ours.nodes) == ["p", "q", "r"]
    back = ours.to_networkx()
    assert set(back.nodes) == set(graph.nodes) and list(back.edges(data="weight")) == [("p", "q", 2.0)]
    again = kind.from_networkx(back)
    assert set(again.nodes) == {"p", "q", "r"} and len(again.edges) == 1
    with pytest.raises(ValueError, match="graph has no edges"):
        kind.from_networkx(nx.DiGraph([]))


# --- edge weights: complex, bool, strings, NaN, inf, negative refused at every entry point ---------

def _entry(kind, how, weight):
    """Build a two-edge graph a→b→c whose second weight is ``weight``, through entry point ``how``."""
    nx = pytest.importorskip("networkx") if how == "networkx" else None
    sparse = pytest.importorskip("scipy.sparse") if how.startswith("scipy") else None
    if how == "edges":
        return kind.from_edges([("a", "b", 1.0), ("b", "c", weight)])
    if how == "arrays-list":
        return kind.from_arrays([0, 1], [1, 2], [1.0, weight])
    if how == "arrays":
        return kind.from_arrays(np.array([0, 1]), np.array([1, 2]), np.array([1.0, weight]))
    if how == "scipy-dense":
        dense = np.zeros((3, 3), dtype=np.asarray([1.0, weight]).dtype)
        dense[0, 1], dense[1, 2] = 1.0, weight
        return kind.from_scipy(dense)
    if how == "scipy-sparse":
        data = np.array([1.0, weight])
        return kind.from_scipy(sparse.csr_array((data, (np.array([0, 1]), np.array([1, 2]))), shape=(3, 3)))
    graph = nx.DiGraph()
    graph.add_edge("a", "b", weight=1.0)
    graph.add_edge("b", "c", weight=weight)
    return kind.from_networkx(graph)


ENTRIES = ["edges", "arrays-list", "arrays", "scipy-dense", "scipy-sparse", "networkx"]
NAMES = {"edges": "the weight of edge 'b'->'c'", "arrays-list": r"the weight of edge 1->2 \(weights\[1\]\)",
         "arrays": "weights",
         "scipy-dense": "matrix", "scipy-sparse": "matrix", "networkx": "the weight of edge 'b'->'c'"}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("how", ENTRIES)
@pytest.mark.parametrize("weight", [2 + 1j, np.complex128(2.0)])
def test_complex_weights_are_refused_at_every_entry_point(kind, how, weight):
    with pytest.raises(TypeError, match=rf"{NAMES[how]} must be real"):
        _entry(kind, how, weight)


@pytest.mark.parametrize("how", ENTRIES)
def test_boolean_and_string_weights_are_refused_at_every_entry_point(how):
    kind = qg.WeightedDigraph
    if how == "scipy-sparse":   # a boolean sparse matrix: a 0/1 adjacency without weights
        sparse = pytest.importorskip("scipy.sparse")
        matrix = sparse.csr_array((np.array([True, True]), (np.array([0, 1]), np.array([1, 2]))), shape=(3, 3))
        with pytest.raises(TypeError, match="matrix must hold real numbers"):
            kind.from_scipy(matrix)
        return
    if how == "scipy-dense":
        with pytest.raises(TypeError, match="matrix must be a square numeric matrix"):
            kind.from_scipy(np.array([[False, True], [False, False]]))
        return
    if how == "arrays":   # np.array([1.0, True]) is the caller's own float array: a bool array is refused
        with pytest.raises(TypeError, match="weights must be real numbers, got booleans"):
            kind.from_arrays(np.array([0, 1]), np.array([1, 2]), np.array([True, True]))
        with pytest.raises(TypeError, match="weights must be an array of real numbers"):
            kind.from_arrays(np.array([0, 1]), np.array([1, 2]), np.array(["1.0", "2.0"]))
        return
    with pytest.raises(TypeError, match=NAMES[how]):
        _entry(kind, how, True)
    with pytest.raises(TypeError, match=NAMES[how]):
        _entry(kind, how, "2.0")


@pytest.mark.parametrize("how", ENTRIES)
@pytest.mark.parametrize("weight,match", [(float("nan"), "finite|nan"), (float("inf"), "finite|inf"),
                                          (-1.0, ">= 0")])
def test_nan_inf_and_negative_weights_are_refused_at_every_entry_point(how, weight, match):
    with pytest.raises(ValueError, match=match):
        _entry(qg.WeightedDigraph, how, weight)


# --- overflow is named, not "no path" ---------------------------------------------------------------

OVERFLOW = [("a", "b", 1e308), ("b", "c", 1e308)]


@pytest.mark.parametrize("call", ["dag_shortest_path", "dijkstra", "dijkstra-target", "compact", "per-step",
                                  "receding"])
def test_an_overflowing_path_cost_is_named(call):
    graph = qg.WeightedDAG.from_edges(OVERFLOW)
    run = {"dag_shortest_path": lambda: qg.dag_shortest_path(graph, "a", "c"),
           "dijkstra": lambda: qg.dijkstra(graph, "a"),
           "dijkstra-target": lambda: qg.dijkstra(graph, "a", target="c"),
           "compact": lambda: qg.solve_graph(graph, "a", "c", KEY),
           "per-step": lambda: qg.solve_graph(graph, "a", "c", KEY, encoding="per-step"),
           "receding": lambda: qg.solve_graph(graph, "a", "c", KEY, mode="receding")}[call]
    with pytest.raises(ValueError, match="overflows") as info:
        run()
    assert "there is no path" not in str(info.value)


def test_overflow_only_off_the_shortest_path():
    """s→a→t overflows, s→t costs 1: the exact answers stand (DP, Dijkstra); the monolithic window,
    which must score every path, and a receding window that holds s→a→t refuse; an unreachable
    node is still unreachable, not an overflow."""
    graph = qg.WeightedDAG.from_edges([("s", "a", 1e308), ("a", "t", 1e308), ("s", "t", 1.0), ("u", "s", 1.0)])
    assert qg.dag_shortest_path(graph, "s", "t") == (["s", "t"], 1.0)
    dist, _ = qg.dijkstra(graph, "s")
    assert dist[graph.index("t")] == 1.0 and np.isinf(dist[graph.index("u")])
    for encoding in ("compact", "per-step"):
        with pytest.raises(ValueError, match="overflows"):
            qg.solve_graph(graph, "s", "t", KEY, encoding=encoding)
    with pytest.raises(ValueError, match="overflows"):
        qg.solve_graph(graph, "s", "t", KEY, mode="receding", control_horizon=2)
    with pytest.raises(ValueError, match="no path"):
        qg.dag_shortest_path(graph, "t", "s")


def test_a_potential_that_overflows_the_key_is_refused():
    graph = qg.WeightedDigraph.from_edges([("s", "a", 1e308), ("a", "t", 0.0)])
    with pytest.raises(ValueError, match="plus its potential 1e.308 overflows"):
        qg.dijkstra(graph, "s", potential=[0.0, 1e308, 1e308])


# --- empty graphs -------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", KINDS)
def test_empty_graphs_say_there_are_no_edges(kind):
    sparse = pytest.importorskip("scipy.sparse")
    for build in (lambda: kind.from_arrays([], [], []), lambda: kind.from_arrays([], [], [], nodes=["a", "b"]),
                  lambda: kind.from_arrays(np.array([], int), np.array([], int), np.array([])),
                  lambda: kind.from_edges([]), lambda: kind.from_edges([], nodes=["a"]),
                  lambda: kind.from_scipy(np.zeros((3, 3))), lambda: kind.from_scipy(sparse.csr_array((3, 3)))):
        with pytest.raises(ValueError, match="no edges"):
            build()


def test_from_edges_keeps_named_nodes():
    graph = qg.WeightedDigraph.from_edges([("a", "b", 1.0)], nodes=["z", "a"])
    assert graph.nodes == ("z", "a", "b") and graph.edges == ((1, 2, 1.0),)
    with pytest.raises(ValueError, match="twice"):
        qg.WeightedDigraph.from_edges([("a", "b", 1.0)], nodes=["z", "z"])


# --- sizes from the user are checked before anything is allocated ---------------------------------

SIZES = [
    ("arrays-index", lambda: qg.WeightedDigraph.from_arrays([0], [10**12], [1.0])),
    ("arrays-nodes", lambda: qg.WeightedDigraph.from_arrays([0], [1], [1.0], nodes=range(10**12))),
    ("scipy-shape", lambda: qg.WeightedDigraph.from_scipy(
        __import__("scipy.sparse").sparse.coo_array((np.ones(1), (np.zeros(1, int), np.ones(1, int))),
                                                    shape=(10**12, 10**12)))),
    ("random_dag", lambda: families.random_dag(10**10, 0)),
    ("grid_graph", lambda: families.grid_graph(10**6, 0)),
    ("geometric_graph", lambda: families.geometric_graph(10**10, 0)),
    ("build", lambda: families.build("directed-grid", 10**13, 0)),
]


@pytest.mark.parametrize("name,build", SIZES, ids=[s[0] for s in SIZES])
def test_huge_graphs_are_refused_with_their_memory(name, build):
    with pytest.raises(ValueError, match=r"needs about .* GiB .*the limit is"):
        build()


@pytest.mark.parametrize("build", [lambda: families.random_dag(2000, 0), lambda: families.grid_graph(40, 0),
                                   lambda: families.geometric_graph(2000, 0),
                                   lambda: qg.WeightedDigraph.from_arrays(np.arange(3000), np.arange(1, 3001),
                                                                          np.ones(3000))])
def test_graph_sizes_follow_the_memory_limit(monkeypatch, build):
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "100000")
    with pytest.raises(ValueError, match="QUANTGRAPH_MAX_BYTES"):
        build()
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "1e9")
    assert len(build().graph.nodes if hasattr(build(), "graph") else build().nodes) > 0


def _view(value, shape):
    """A read-only array of ``shape`` holding one value and no memory."""
    return np.lib.stride_tricks.as_strided(np.full(1, value), shape, (0,) * len(shape))


HUGE_VIEWS = [   # sized from their shapes: a copy of any would take GiB, a scan minutes
    ("arrays", lambda kind: kind.from_arrays(*(np.broadcast_to(v, (10**10,)) for v in (np.int64(0), np.int64(1), 1.0))),
     "from the shapes alone"),
    ("arrays-nodes", lambda kind: kind.from_arrays(*(np.broadcast_to(v, (10**10,)) for v in (0, 1, 1.0)), nodes="ab"),
     "2 nodes and 10000000000 edges"),
    ("edge-rows", lambda kind: kind.from_edges(_view(1, (10**10, 3))), "10000000000 edges"),
    ("nodes-range", lambda kind: kind.from_edges([(0, 1, 1.0)], nodes=range(10**13)), "10000000000000 nodes"),
    ("dense-rows", lambda kind: kind.from_scipy(_view(1.0, (10**9, 10**9))), "1000000000 nodes and 0 edges"),
    ("dense-scan", lambda kind: kind.from_scipy(_view(1.0, (10**6, 10**6))), r"dense, 1000000000000 entries.*scipy\.sparse"),
]


@pytest.mark.parametrize("kind", [qg.WeightedDigraph, qg.WeightedDAG])
@pytest.mark.parametrize("name,build,match", HUGE_VIEWS, ids=[v[0] for v in HUGE_VIEWS])
def test_huge_inputs_are_sized_before_they_are_copied_or_scanned(kind, name, build, match):
    start = time.perf_counter()
    with pytest.raises(ValueError, match=match):
        build(kind)
    # scanning or copying any of these views takes hours; a size check takes microseconds (plus scipy's
    # import on a first call, 0.2 s idle and 0.6 s measured on a loaded machine): 5 s tells them apart
    assert time.perf_counter() - start < 5.0


@pytest.mark.parametrize("kind", [qg.WeightedDigraph, qg.WeightedDAG])
def test_a_stream_past_the_limit_is_refused_without_reading_it_on(monkeypatch, kind):
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "1")   # the 1 MiB floor: 2621 items, 873 edges of new names
    counter = itertools.count()
    with pytest.raises(ValueError, match="edges read until past the limit, the graph has 1748 nodes and 874 edges"):
        kind.from_edges((i, i + 1, 1.0) for i in counter)
    assert next(counter) == 874
    assert len(kind.from_edges((i, i + 1, 1.0) for i in range(873)).edges) == 873
    with pytest.raises(ValueError, match="nodes read until past the limit"):
        kind.from_edges([(0, 1, 1.0)], nodes=itertools.count())
    with pytest.raises(ValueError, match=r"WeightedD\w+\(nodes, edges\): the graph has 2 nodes and 3000 edges"):
        kind(("a", "b"), ((0, 1, 1.0),) * 3000)
    with pytest.raises(ValueError, match="of 3600 nonzeros"):   # counted before they are listed
        kind.from_scipy(np.ones((60, 60)))


@pytest.mark.parametrize("kind", [qg.WeightedDigraph, qg.WeightedDAG])
@pytest.mark.parametrize("fmt", ["coo", "csr"])
def test_a_sparse_entry_stored_twice_says_scipy_would_sum_it(kind, fmt):
    sparse = pytest.importorskip("scipy.sparse")
    data = [1.0, 2.0, 1.0]
    matrix = (sparse.coo_array((data, ([0, 0, 1], [1, 1, 2])), shape=(3, 3)) if fmt == "coo"
              else sparse.csr_array((data, [1, 1, 2], [0, 2, 3, 3]), shape=(3, 3)))   # indptr: both in row 0
    assert matrix.nnz == 3
    with pytest.raises(ValueError, match="0->1 is given twice: .* scipy would sum the copies .* sum_duplicates"):
        kind.from_scipy(matrix)


@pytest.mark.parametrize("call,error,match", [
    (lambda: families.random_dag(10, -1), ValueError, "seed must be >= 0"),
    (lambda: families.grid_graph(4, 1.5), TypeError, "seed must be an integer"),
    (lambda: families.geometric_graph(50, True), TypeError, "seed must be an integer"),
    (lambda: families.build("grid", 16, "0"), TypeError, "seed must be an integer"),
    (lambda: families.random_dag(10, 0, max_weight=2**60), ValueError, "max_weight must be"),
    (lambda: families.grid_graph(4, 0, directed="yes"), TypeError, "directed must be True or False"),
    (lambda: qg.dijkstra(qg.paper_static_graph(), "a", reverse="no"), TypeError, "reverse must be True or False"),
    (lambda: qg.dijkstra(qg.paper_static_graph(), "a", target="h", potential=[math.inf] * 8), ValueError,
     "potential at the target"),
])
def test_other_user_arguments_are_checked(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_encodings_refuse_overflow_directly():
    graph = qg.WeightedDAG.from_edges(OVERFLOW)
    for encode in (compact_encoding, path_encoding):
        with pytest.raises(ValueError, match="overflows"):
            encode(graph, "a", "c")


# --- graphs built directly, and a digraph where a DAG is needed -------------------------------------

@pytest.mark.parametrize("kind,nodes,edges,error,match", [
    (qg.WeightedDigraph, ("a", "b"), ((0, 1, -1.0),), ValueError, ">= 0"),
    (qg.WeightedDigraph, ("a", "b"), ((0, 1, 1 + 1j),), TypeError, r"edge 'a'->'b' \(edges\[0\]\) must be real"),
    (qg.WeightedDigraph, ("a", "b"), ((0, 1, True),), TypeError, r"'a'->'b' \(edges\[0\]\) must be real .*got True"),
    (qg.WeightedDigraph, ("a", "b"), ((0, 2, 1.0),), ValueError, "not a node index"),
    (qg.WeightedDigraph, ("a", "b"), (), ValueError, "no edges"),
    (qg.WeightedDigraph, ["a", "b"], ((0, 1, 1.0),), TypeError, "takes a tuple"),
    (qg.WeightedDigraph, ("a", "a"), ((0, 1, 1.0),), ValueError, "twice"),
    (qg.WeightedDAG, ("a", "b"), ((1, 0, 1.0),), ValueError, "topological order"),
])
def test_graphs_built_directly_are_checked(kind, nodes, edges, error, match):
    with pytest.raises(error, match=match):
        kind(nodes, edges)


def test_a_dag_routine_refuses_a_digraph():
    """An acyclic WeightedDigraph whose nodes are not in topological order: DP in node order used to
    answer "no path" for a→b→c."""
    graph = qg.WeightedDigraph.from_edges([("b", "c", 1.0), ("a", "b", 1.0)])
    for call in (lambda: qg.dag_shortest_path(graph, "a", "c"), lambda: compact_encoding(graph, "a", "c"),
                 lambda: path_encoding(graph, "a", "c")):
        with pytest.raises(TypeError, match="needs a WeightedDAG"):
            call()
    assert qg.dag_shortest_path(qg.WeightedDAG.from_edges(graph.to_networkx().edges(data="weight")), "a", "c") == \
        (["a", "b", "c"], 2.0)
    with pytest.raises(TypeError, match="needs a WeightedDigraph"):
        qg.dijkstra({"a": {"b": 1}}, "a")
    with pytest.raises(TypeError, match="heuristic must be None"):
        qg.solve_graph(graph, "a", "c", KEY, mode="receding", heuristic=False)


# ------------------------------------------------------------------ the hostile review after the fixes
@pytest.mark.parametrize("build", [
    lambda: qg.WeightedDigraph.from_edges([(0, 1, 10**400)]),
    lambda: qg.WeightedDAG.from_edges([(0, 1, 10**400)]),
    lambda: qg.WeightedDigraph.from_arrays([0], [1], [10**400]),
    lambda: qg.WeightedDigraph.from_arrays([0], [1], np.array([10**400], dtype=object)),
    lambda: qg.ControlGrid(-1.0, 10**400, 2),
    lambda: qg.GasConfig(max_queries=10**400),
], ids=["from_edges", "dag_from_edges", "from_arrays_list", "from_arrays_object", "grid", "gas_config"])
def test_integers_too_large_for_a_float_are_a_value_error(build):
    """Python ints past float64 gave OverflowError tracebacks from float() (hostile review)."""
    with pytest.raises(ValueError, match="too large for a float64"):
        build()


# ------------------------------------------------- the second hostile review (issue 27, reliability)

def _chain_graph():
    """s→u (1), then ten edges of 1.5·2⁻⁵⁴ to t (each rounds away after 1), and s→t of 1 + 2⁻⁵¹:
    float Dijkstra gives d(t) = 1; h, the exact cost-to-go (every value exact), ranks u too late."""
    tiny = 1.5 * 2.0**-54
    chain = ["u"] + [f"v{i}" for i in range(1, 10)] + ["t"]
    edges = [("s", "u", 1.0), ("s", "t", 1.0 + 2.0**-51)] + [(a, b, tiny) for a, b in zip(chain, chain[1:])]
    graph = qg.WeightedDigraph.from_edges(edges)
    h = np.zeros(len(graph.nodes))
    for k, name in enumerate(chain):
        h[graph.index(name)] = (len(chain) - 1 - k) * tiny
    return graph, h


def test_a_star_settles_the_exact_float_distance_where_sums_round():
    """A potential consistent exactly (no rounding anywhere in h) used to let A* stop at t with 1 + 2⁻⁵¹,
    2 ulps off float Dijkstra's 1: the stop now waits for every key within the rounding margin."""
    graph, h = _chain_graph()
    right = graph.weights + h[graph.heads]
    assert np.all(h[graph.tails] <= right)                         # consistent, with no slack
    truth = _scipy_distances(graph, graph.index("s"))
    assert truth[graph.index("t")] == 1.0
    for target in ("t", None):
        dist, _ = qg.dijkstra(graph, "s", target=target, potential=h)
        assert dist[graph.index("t")] == 1.0
    np.testing.assert_array_equal(qg.dijkstra(graph, "s", potential=h)[0], truth)


def test_a_potential_one_ulp_inconsistent_near_2_53_is_refused():
    """Near 2⁵³ (spacing 2) a potential 2 and 6 over w + h(v) passed the old 4-ulp slack and gave
    d(t) two off; the check is now exact, and one ulp over is refused, one ulp under accepted."""
    big = 2.0**53
    graph = qg.WeightedDigraph.from_edges([("s", "x", 0.0), ("x", "z", 2.0), ("s", "y", 0.0), ("y", "z", 4.0),
                                           ("z", "t", big)])
    for over in (8.0, 4.0):   # w + h(z) = 2**53 + 2: h(x) 3 ulps and 1 ulp over
        h = {"s": big + 2, "x": big + over, "y": big + 4, "z": big, "t": 0.0}
        with pytest.raises(ValueError, match=r"not consistent on the edge 'x'->'z'.*exactly in floats"):
            qg.dijkstra(graph, "s", target="t", potential=lambda v: h[v])
    h = {"s": big + 2, "x": big + 2, "y": big + 4, "z": big, "t": 0.0}
    dist, _ = qg.dijkstra(graph, "s", target="t", potential=lambda v: h[v])
    assert dist[graph.index("t")] == _scipy_distances(graph, 0)[graph.index("t")] == big + 2


def test_a_star_equals_scipy_on_random_float_graphs_where_sums_round():
    """Random digraphs whose weights mix 1 + k·2⁻⁵² and 1.5·2⁻⁵⁴ edges (sums that round), potentials
    scipy's exact cost-to-go (float-consistent by construction), ALT, and their consistent closure
    lowered by a random factor: A*'s single-pair distance equals scipy's, bit for bit."""
    from quantgraph.graphs.receding import consistent_closure

    rng = np.random.default_rng(27)
    for case in range(30):
        n = int(rng.integers(8, 30))
        graph = _random_instance(rng, n)
        m = graph.weights.size   # tiny edges vanish after a heavy one; heavy ones differ by ulps (near ties)
        weights = np.where(rng.random(m) < 0.6, 1.5 * 2.0**-54, 1.0 + rng.integers(0, 8, m) * 2.0**-52)
        graph = qg.WeightedDigraph.from_arrays(graph.tails, graph.heads, weights, nodes=range(n))
        source, target = int(rng.integers(n)), int(rng.integers(3 * n // 4))
        truth = _scipy_distances(graph, source)
        to_target = _scipy_distances(graph, target, reverse=True)
        lowered = consistent_closure(graph, to_target * rng.uniform(0.5, 1.0, n))
        for h in (to_target, qg.landmark_heuristic(graph, target, seed=case), lowered):
            dist, _ = qg.dijkstra(graph, source, target=target, potential=h)
            assert dist[target] == truth[target], (case, dist[target], truth[target])


def test_consistent_closure_keeps_a_consistent_bound_and_lowers_only_misses():
    from quantgraph.graphs.receding import check_potential, consistent_closure

    inst = families.geometric_graph(300, 3)
    h = families.euclidean_heuristic(inst)
    check_potential(inst.graph, h)
    np.testing.assert_array_equal(consistent_closure(inst.graph, h), h)
    graph = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 1.0)])
    off = np.array([np.nextafter(2.0, 3.0), 1.0, 0.0])            # one ulp over at a
    np.testing.assert_array_equal(consistent_closure(graph, off), [2.0, 1.0, 0.0])


FRACTION_ENTRIES = [how for how in ENTRIES if how != "scipy-sparse"]   # scipy.sparse itself refuses object dtype


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("how", FRACTION_ENTRIES + ["direct"])
def test_fraction_weights_follow_one_rule_at_every_entry_point(kind, how):
    """Fraction is a real number: accepted everywhere and stored as float(w), the nearest float64;
    negative (even one that rounds to -0.0) and past the largest float refused; Decimal is not a
    numbers.Real and is refused everywhere (from_edges used to refuse Fraction, from_arrays to take it)."""
    from decimal import Decimal
    from fractions import Fraction

    def build(weight):
        if how == "direct":
            return kind(("a", "b", "c"), ((0, 1, 1.0), (1, 2, weight)))
        return _entry(kind, how, weight)

    graph = build(Fraction(1, 3))
    assert sorted(w for *_, w in graph.edges) == [float(Fraction(1, 3)), 1.0]
    for bad, match in ((Fraction(-1, 3), ">= 0"), (Fraction(-1, 10**400), r">= 0"),
                       (Fraction(10**400), "too large for a float64")):
        with pytest.raises(ValueError, match=match):
            build(bad)
    with pytest.raises(TypeError, match="must be real"):
        build(Decimal("0.5"))


def test_per_step_memory_is_refused_at_its_real_size(monkeypatch):
    """The per-step walk holds every string's L choices twice: 16·(L + 2) bytes per string, not 24.  A
    26-bit chain of 26 steps (30 GiB) used to pass a 28 GB limit and fail in XLA; it is refused before
    anything is allocated.  The formula bounds XLA's own memory analysis of a compiled walk."""
    from quantgraph.graphs.dag import _path_costs, per_step_bytes

    edges = []
    for i in range(13):
        edges += [(f"v{i}", f"a{i}", 1.0), (f"v{i}", f"b{i}", 1.5), (f"a{i}", f"v{i + 1}", 1.0),
                  (f"b{i}", f"v{i + 1}", 0.25)]
    graph = qg.WeightedDAG.from_edges(edges)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "28e9")
    with pytest.raises(ValueError, match=r"26 bits .* \(448 bytes per string\).*encoding='compact'"):
        qg.solve_graph(graph, "v0", "v13", KEY, encoding="per-step")
    steps, bits = 6, 2
    table = jax.ShapeDtypeStruct((16, 4), np.int64), jax.ShapeDtypeStruct((16, 4), np.float64)
    memory = _path_costs.lower(*table, steps, bits, 0, 1).compile().memory_analysis()
    assert memory.temp_size_in_bytes + memory.output_size_in_bytes <= per_step_bytes(steps) * 2 ** (steps * bits)


def _layered(layers):
    """v0 → (a_i or b_i) → v_{i+1}: 2**layers paths of 2·layers edges."""
    edges = []
    for i in range(layers):
        edges += [(f"v{i}", f"a{i}", 1.0 + i % 3), (f"v{i}", f"b{i}", 1.5), (f"a{i}", f"v{i + 1}", 1.0),
                  (f"b{i}", f"v{i + 1}", 0.25 * (i % 5))]
    return qg.WeightedDAG.from_edges(edges)


@pytest.mark.parametrize("encoding,rate", [("compact", "compact walk"), ("per-step", "per-step walk")])
def test_a_monolithic_window_past_the_time_budget_is_refused_before_any_work(monkeypatch, encoding, rate):
    """2**27 paths took 81 s with nothing said: the window's walk is now estimated against the engine's
    time_budget and refused with the estimate, the budget and how to run it anyway (the rate is set
    here, not measured)."""
    from quantgraph.search import budgets
    from quantgraph.search.engines import Analytic

    monkeypatch.setitem(budgets._RATES, rate, 1e8 if encoding == "compact" else 1e6)
    graph, target = (_layered(27), "v27") if encoding == "compact" else (_layered(10), "v10")
    gas = qg.GasConfig(engine=Analytic(time_budget=10))
    what = "compact path costs: walking" if encoding == "compact" else r"path_costs \(the per-step encoding\): walking"
    with pytest.raises(ValueError, match=what + r".* expected to take about \d.* s here.*more than time_budget=10 s.*"
                                         r"GasConfig\(engine=Analytic\(time_budget=None\)\) to run it anyway"):
        qg.solve_graph(graph, "v0", target, KEY, gas=gas, encoding=encoding)


def _listed(graph, node, target, horizon, blocked):
    """Every continuation by brute force (no limit): simple paths of ``horizon`` edges or ending at target."""
    out = []

    def walk(path):
        v = path[-1]
        if v == target or len(path) - 1 == horizon:
            out.append(path)
            return
        for w, _ in graph.out_edges(v):
            if not blocked[w] and w not in path:
                walk(path + [w])

    walk([node])
    return len(out)


def test_continuations_are_counted_before_they_are_listed(monkeypatch):
    """more_continuations_than agrees with brute force on random digraphs at every limit around the
    count; a window of 2**20+ continuations (K30, N_c = 64: 60 s of listing before) is refused after a
    few thousand node visits, never listing one."""
    from quantgraph.graphs import receding

    rng = np.random.default_rng(5)
    for case in range(40):
        n = int(rng.integers(4, 11))
        graph = _random_instance(rng, n)
        blocked = rng.random(n) < 0.2
        node, target, horizon = int(rng.integers(n)), int(rng.integers(n)), int(rng.integers(1, 6))
        blocked[node] = True
        count = _listed(graph, node, target, horizon, blocked)
        for limit in {0, max(count - 1, 0), count, count + 1, 1, 2**20}:
            assert receding.more_continuations_than(graph, node, target, horizon, blocked, limit) == (count > limit)
    complete = qg.WeightedDigraph.from_edges([(i, j, 1.0) for i in range(30) for j in range(30) if i != j])
    visits = []
    original = qg.WeightedDigraph.out_edges
    monkeypatch.setattr(qg.WeightedDigraph, "out_edges", lambda self, v: visits.append(v) or original(self, v))
    blocked = np.zeros(30, bool)
    blocked[0] = True
    with pytest.raises(ValueError, match=r"more than 1048576 continuations of 64 edges \(counted before listing"):
        receding.continuations(complete, 0, 29, 64, blocked)
    assert len(visits) < 10**4


# --- subnormal weights and estimates: XLA flushes them to 0, so they are refused ---------------------

TINY = np.finfo(float).tiny   # the smallest normal float64, 2.2e-308
SUBNORMAL = {"float": 1e-320, "numpy": np.float64(5e-324), "fraction": "Fraction(1, 10**320)",
             "fraction-to-zero": "Fraction(1, 10**400)"}   # the last rounds to 0.0 on the way in
EDGE = r"the weight of edge ('b'->'c'|1->2)( \((weights|edges)\[1\]\))?"


def _subnormal(which):
    from fractions import Fraction

    value = SUBNORMAL[which]
    return eval(value, {"Fraction": Fraction}) if isinstance(value, str) else value


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("how", ENTRIES + ["direct"])
@pytest.mark.parametrize("which", list(SUBNORMAL))
def test_subnormal_weights_are_refused_at_every_entry_point(kind, how, which):
    """A weight of 1e-320 read as 0 by XLA:CPU tied a 1e-320 path with a 0 one in the compact and per-step
    windows (the wrong path reported, optimal False); every constructor now refuses a positive weight
    below the smallest normal, naming the edge, and takes 0 and the smallest normal itself."""
    if which.startswith("fraction") and how == "scipy-sparse":
        pytest.skip("scipy.sparse itself refuses object dtype")
    build = (lambda w: kind(("a", "b", "c"), ((0, 1, 1.0), (1, 2, w)))) if how == "direct" else \
        (lambda w: _entry(kind, how, w))
    match = EDGE + (" is Fraction.*positive, but .* rounds to 0" if which == "fraction-to-zero" else
                    " has a subnormal entry")
    with pytest.raises(ValueError, match=match):
        build(_subnormal(which))
    assert sorted(w for *_, w in build(TINY).edges) == [TINY, 1.0]
    if how != "scipy-dense":   # a dense matrix's zero is no edge
        assert sorted(w for *_, w in build(0.0).edges) == [0.0, 1.0]


@pytest.mark.parametrize("entry", ["dijkstra", "receding-array", "receding-function"])
@pytest.mark.parametrize("which", list(SUBNORMAL))
def test_subnormal_heuristics_and_potentials_are_refused(entry, which):
    """A heuristic enters the window's scores (Σw + h) in JAX: a subnormal value is refused by the
    weights' rule at every entry, naming the node; consistent_closure reads a subnormal bound as 0."""
    graph = qg.WeightedDigraph.from_edges([("s", "a", 0.0), ("a", "t", 1.0), ("s", "t", 6.0)])
    h = [0.0, _subnormal(which), 0.0]
    call = {"dijkstra": lambda: qg.dijkstra(graph, "s", target="t", potential=np.array(h, dtype=object)),
            "receding-array": lambda: qg.solve_graph(graph, "s", "t", KEY, mode="receding", heuristic=h),
            "receding-function": lambda: qg.solve_graph(graph, "s", "t", KEY, mode="receding",
                                                        heuristic=lambda name: h[graph.index(name)])}[entry]
    with pytest.raises(ValueError, match=r"(potential|heuristic)(\[1\]| at 'a') (is|has a subnormal)"):
        call()
    np.testing.assert_array_equal(qg.consistent_closure(graph, np.array([0.0, 1e-320, 0.0])), [0.0, 0.0, 0.0])


def test_the_smallest_normal_weight_orders_paths_in_the_window():
    """What the rule keeps is exact in JAX: on the complete DAG of 5 nodes (the shapes of
    test_optimal_equals_brute_force_on_float_weights, compiled once) the compact and per-step windows
    cost 0→1→4 at TINY and 0→4 at 2·TINY, as the DP does."""
    from quantgraph.graphs.compact import compact_costs
    from quantgraph.graphs.dag import path_costs

    weight = {e: 1.0 for e in itertools.combinations(range(5), 2)} | {(0, 1): TINY, (1, 4): 0.0, (0, 4): 2 * TINY}
    graph = qg.WeightedDAG.from_edges([(a, b, w) for (a, b), w in weight.items()])
    assert qg.dag_shortest_path(graph, 0, 4) == ([0, 1, 4], TINY)
    for costs in (compact_costs(compact_encoding(graph, 0, 4), None), path_costs(path_encoding(graph, 0, 4), None)):
        costs = np.sort(np.asarray(costs))
        assert costs[0] == TINY and costs[1] == 2 * TINY and costs[2] >= 1.0


def test_the_consistency_message_names_the_exported_closure():
    graph = qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 1.0)])
    off = np.array([np.nextafter(2.0, 3.0), 1.0, 0.0])
    with pytest.raises(ValueError, match=r"quantgraph\.consistent_closure\(graph, h\)") as err:
        qg.dijkstra(graph, "a", target="c", potential=off)
    assert "graphs.receding" not in str(err.value)
    lowered = qg.consistent_closure(graph, off)
    assert "consistent_closure" in qg.__all__ and qg.dijkstra(graph, "a", target="c", potential=lowered)[0][2] == 2.0
