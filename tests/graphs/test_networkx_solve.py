"""solve_graph takes a networkx graph directly, and its type errors name the constructor to use
(issue 30: an acyclic networkx.DiGraph was told to use mode='receding' for a graph with cycles)."""

import jax
import pytest

import quantgraph as qg

nx = pytest.importorskip("networkx")


def _table_one():
    dag = qg.paper_static_graph()
    graph = nx.DiGraph()
    graph.add_weighted_edges_from((dag.nodes[u], dag.nodes[v], w) for u, v, w in dag.edges)   # edges index nodes
    return dag, graph


@pytest.mark.parametrize("mode", ["monolithic", "receding"])
def test_solve_graph_takes_a_networkx_digraph(mode):
    dag, graph = _table_one()
    key = jax.random.key(0)
    source, target = dag.nodes[0], dag.nodes[-1]          # a and h of Table I
    got = qg.solve_graph(graph, source, target, key, mode=mode)
    want = qg.solve_graph(dag, source, target, key, mode=mode)
    assert got.cost == want.cost and list(got.path) == list(want.path)
    assert mode == "receding" or got.cost == 18.0    # the monolithic search finds Table I's optimum


@pytest.mark.parametrize("graph, match", [
    (lambda: qg.WeightedDigraph.from_edges([("a", "b", 1.0), ("b", "c", 1.0)]),
     r"WeightedDAG.from_edges\(graph.edges, nodes=graph.nodes\)"),
    (lambda: [("a", "b", 1.0)], r"WeightedDAG\(nodes, edges\), WeightedDAG.from_networkx"),
])
def test_a_monolithic_solve_names_the_constructor(graph, match):
    with pytest.raises(TypeError, match=match):
        qg.solve_graph(graph(), "a", "b", jax.random.key(0))


def test_a_networkx_graph_with_a_cycle_is_refused_by_the_dag_constructor():
    graph = nx.DiGraph([("a", "b"), ("b", "a")])
    with pytest.raises(ValueError, match="cycle"):
        qg.solve_graph(graph, "a", "b", jax.random.key(0))
