"""Graphs: the paper's Table I, and random DAGs against exact dynamic programming."""


import jax
import numpy as np
import pytest

import quantgraph as qg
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


def test_paper_static_graph_reproduces_table_one():
    sol = qg.solve_graph(qg.paper_static_graph(), "a", "h", jax.random.key(0))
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


def _random_dag(rng, n):
    names = list(rng.permutation([f"n{i}" for i in range(n // 2)] + list(range(n - n // 2))))
    names = [str(x) if isinstance(x, str) else int(x) for x in names]
    max_degree = int(rng.integers(1, 4))
    edges = []
    for i in range(n - 1):
        heads = rng.choice(np.arange(i + 1, n), size=min(int(rng.integers(1, max_degree + 1)), n - 1 - i),
                           replace=False)
        edges += [(names[i], names[int(j)], float(rng.integers(1, 20))) for j in heads]
    return edges, names[0], names[-1]


def test_random_dags_agree_with_dynamic_programming(rng):
    agree, checked = 0, 0
    for case in range(100):
        n = int(rng.integers(3, 13))
        edges, s, t = _random_dag(rng, n)
        try:
            truth = min(c for _, c in _all_paths(edges, s, t))
        except ValueError:  # no path: the solver must say so
            with pytest.raises(ValueError, match="no path"):
                qg.solve_graph(qg.WeightedDAG.from_edges(edges), s, t, jax.random.key(case))
            continue
        graph = qg.WeightedDAG.from_edges(edges)
        path, cost = qg.dag_shortest_path(graph, s, t)
        assert cost == truth
        enc = path_encoding(graph, s, t)
        if enc.n_bits > 20:
            continue
        costs = np.asarray(path_costs(enc))
        valid = np.isfinite(costs)
        assert valid.sum() == len(_all_paths(edges, s, t))   # one string per path
        assert costs[valid].min() == truth
        sol = qg.solve_graph(graph, s, t, jax.random.key(case))
        assert sol.cost >= truth and sol.local_cost >= truth
        assert sum(w for (u, v, w) in edges for a, b in zip(sol.path, sol.path[1:]) if (u, v) == (a, b)) == sol.cost
        agree += sol.cost == truth
        checked += 1
    assert checked >= 80
    assert agree >= checked - 1, (agree, checked)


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
    ([(1.5, "b", 1)], "strings or ints"),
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
