"""The quick studies end to end (through the command line), checked against invariants
that do not come from the code under test: brute force, exact DP, the closed form."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from quantgraph.studies import run_study
from quick_study import quick_md  # noqa: E402
from quick_study import run_quick_study as _study


def test_precision_study(tmp_path):
    s = _study("precision", tmp_path)
    refs = s["references"]
    assert refs["open_loop"] <= refs["receding"]  # every closed loop is an open-loop candidate
    for row in s["rows"]:
        assert row["window_error"] >= -1e-6 * abs(refs["receding"])  # continuous optima bound the grid
        assert row["error_vs_open_loop"] >= -1e-6 * refs["open_loop"]
        if row["gas_window_optimal"] == 1.0:  # GroverMin found every window optimum: same loop
            assert row["gas_cost_mean"] == pytest.approx(row["exhaustive_cost"], rel=1e-12)
        assert row["evaluations_per_window"] == 4 ** row["M"]
    errors = [r["window_error"] for r in s["rows"]]
    assert errors == sorted(errors, reverse=True)  # finer grids, smaller window error here
    budget = s["budget_view"]
    for Q, c, q in zip(budget["budgets"], budget["classical_error"], budget["gas_error"]):
        usable = [r["window_error"] for r in s["rows"] if 4 ** r["M"] <= Q]
        assert c == (min(usable) if usable else None)
    # rerunning resumes: nothing new is computed, the summary is the same
    again = run_study("precision", tmp_path, quick=True, progress=False)
    assert again["rows"] == s["rows"]


def test_query_scaling_study(tmp_path):
    s = _study("queries", tmp_path)
    assert s["receding_linear_fit"]["r2"] > 0.95
    assert 0.4 < s["monolithic_exponential_fit_log2"]["slope"] < 0.75
    for row in s["monolithic"]:
        assert row["exhaustive_evaluations"] == 2 ** row["bits"]
    dp = {(d["M"], d["T"]): d for d in s["dp"]}
    assert all(d["evaluations"] for d in dp.values())
    # DP's exact optimum is never above what the monolithic searches report as optimal
    cells = [json.loads(line) for line in (tmp_path / "queries-quick.jsonl").read_text().splitlines()]
    for rec in cells:
        c, r = rec["cell"], rec["result"]
        if c["series"] == "monolithic" and (c["M"], c["T"]) in dp and r["window_optimal"] == 1.0:
            assert r["cost"] == pytest.approx(dp[(c["M"], c["T"])]["cost"], rel=1e-9)


def test_warm_start_study(tmp_path):
    s = _study("warm-start", tmp_path)
    rows = {(r["policy"], r["local"]): r for r in s["rows"]}
    # a cold start ignores τ₀, and the global stage's keys do not depend on the local stage
    assert rows[("cold", True)]["queries_mean"] == rows[("cold", False)]["queries_mean"]
    assert rows[("cold", True)]["local_queries_mean"] > 0 == rows[("cold", False)]["local_queries_mean"]
    assert all(r["window_optimal"] > 0.9 for r in s["rows"])
    graph = {g["local"]: g for g in s["static_graph"]}
    assert graph[True]["pruned_fraction"] == pytest.approx(0.6) and graph[False]["pruned_fraction"] == 0.0


def test_noise_study(tmp_path):
    s = _study("noise", tmp_path)
    ideal, noisy = s["rows"][0], s["rows"][-1]
    assert ideal["p2"] == 0.0 and ideal["fidelity_per_iteration"] == 1.0
    assert ideal["aer_marked_r1"] == pytest.approx(ideal["jax_marked_r1"], abs=1e-9)  # closed form, both
    assert noisy["aer_marked_r2"] < ideal["aer_marked_r2"]
    assert math.isclose(noisy["aer_success"], noisy["jax_success"], abs_tol=0.15)


def test_unknown_study_and_a_grid_too_large_are_refused(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "quantgraph.cli", "study", "nope"], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 2 and "invalid choice: 'nope'" in proc.stderr
    with pytest.raises(ValueError, match="unknown study 'nope'"):
        run_study("nope", tmp_path)
    proc = subprocess.run([sys.executable, "-m", "quantgraph.cli", "study", "precision", "--quick", "--out",
                           str(tmp_path)], capture_output=True, text=True, timeout=300,
                          env={**__import__("os").environ, "QUANTGRAPH_MAX_BYTES": "10000"})
    assert proc.returncode == 2 and "for a batch of" in proc.stderr and len(proc.stderr.splitlines()) == 1
    assert not (tmp_path / "precision-quick.jsonl").exists()


def _twos_complement_bits(value: int) -> int:
    return (value if value >= 0 else -value - 1).bit_length() + 1


def test_resources_study(tmp_path):
    """Qubits = the key register (M·N_c) + the value register, whose width holds L̃ − τ over the
    bounds of the integer QUBO's coefficients in two's complement; the lookup oracle needs none."""
    pytest.importorskip("qiskit")
    pytest.importorskip("qiskit_aer")
    from quantgraph.studies.resources import window_circuit

    s = _study("resources", tmp_path)
    assert [(r["oracle"], r["M"], r["N_c"]) for r in s["rows"]] == \
        [("arithmetic", M, n_c) for M in (1, 2) for n_c in (1, 2)] + [("lookup", 1, n_c) for n_c in (1, 2, 3)]
    for row in s["rows"]:
        assert row["key_qubits"] == row["M"] * row["N_c"]
        assert row["qubits"] == row["key_qubits"] + row["value_qubits"]
        if row["oracle"] == "lookup":
            assert row["value_qubits"] == 0
        else:
            _, iq, tau = window_circuit(row)
            coeffs = np.concatenate([iq.U[np.triu_indices(iq.n_bits, 1)], iq.v])
            low, high = iq.w + coeffs[coeffs < 0].sum() - tau, iq.w + coeffs[coeffs > 0].sum() - tau
            assert row["value_qubits"] == max(_twos_complement_bits(int(low)), _twos_complement_bits(int(high)))
            assert low <= iq.costs().min() - tau and iq.costs().max() - tau <= high
    # one key qubit, a diagonal gate and H·Z·H: no two-qubit gate; the README's rows are reproduced
    assert s["rows"][4]["two_qubit_gates"] == 0
    md = quick_md(tmp_path / "resources-quick.md")
    assert md.startswith("One Grover iteration (oracle + diffusion), transpiled to cx, rz, sx, x")
    assert "| double integrator | arithmetic | 2 | 2 | 4 | 9 | 1365 | 1126 |" in md
    assert len(s["fits"]) == 3 and md.endswith(f"- {s['fits'][-1]}\n")


def test_resources_study_without_qiskit_is_one_line_naming_its_install(tmp_path):
    code = ("import sys; sys.modules['qiskit'] = None\nfrom quantgraph.cli import main\n"
            f"sys.exit(main(['study', 'resources', '--quick', '--out', {str(tmp_path)!r}]))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
    assert "the resources study needs qiskit" in proc.stderr and "pip install 'quantgraph[circuits]'" in proc.stderr


# Table I's graph as printed in the paper (docs/paper.md): edge → weight
PAPER_EDGES = {("a", "b"): 2, ("a", "d"): 8, ("b", "c"): 9, ("c", "f"): 7, ("c", "d"): 8, ("d", "e"): 5,
               ("e", "h"): 10, ("e", "f"): 1, ("f", "g"): 2, ("g", "h"): 2}


def _paths_by_hand(node="a", target="h"):
    """Every ``node → target`` path of ``PAPER_EDGES`` with its cost, by depth-first search."""
    if node == target:
        return {target: 0}
    return {f"{node}-{rest}": w + cost for (a, b), w in PAPER_EDGES.items() if a == node
            for rest, cost in _paths_by_hand(b, target).items()}


def test_static_graph_study(tmp_path):
    """Table I: the five paths and costs are the paper graph's edges summed by hand, the local stage's τ₀
    prunes the paths above it, and the exact DP path is the cheapest of them (and dag_shortest_path's)."""
    import quantgraph as qg

    s = _study("static-graph", tmp_path)
    graph = qg.paper_static_graph()
    assert {(graph.nodes[a], graph.nodes[b]): w for a, b, w in graph.edges} == PAPER_EDGES
    by_hand = _paths_by_hand()
    assert sorted(by_hand.values()) == [18, 22, 23, 29, 34]                          # the paper's Table I
    assert {p["path"]: p["cost"] for p in s["paths"]} == by_hand and len(s["paths"]) == 5
    best = min(by_hand, key=by_hand.get)
    assert (s["exact_path"], s["exact_cost"]) == (best, 18) == ("-".join(qg.dag_shortest_path(graph, "a", "h")[0]),
                                                                 qg.dag_shortest_path(graph, "a", "h")[1])
    assert (s["local_path"], s["local_cost"]) == ("a-b-c-f-g-h", by_hand["a-b-c-f-g-h"])   # greedy: b (2), c, f, g, h
    assert s["pruned_fraction"] == sum(c > s["local_cost"] for c in by_hand.values()) / 5 == 0.6
    records = [json.loads(line)["result"] for line in (tmp_path / "static-graph-quick.jsonl").read_text().splitlines()]
    assert s["seeds"] == s["cells"] == len(records) == 2
    assert s["optimal_fraction"] == np.mean([r["cost"] == 18 for r in records])
    assert s["best_cost"] == min(r["cost"] for r in records)
    assert s["queries_mean"] == np.mean([r["queries"] for r in records])
    md = quick_md(tmp_path / "static-graph-quick.md")
    assert md.startswith("Local stage: a-b-c-f-g-h (τ₀ = 22), pruning 60% of paths. QuantGraph over 2 seeds")
    assert "Exact (DP): a-d-e-f-g-h = 18." in md
    for path, cost in by_hand.items():
        assert f"| {path} | {cost:g} | {'yes' if cost > 22 else 'no'} |" in md


def _numpy_double_integrator_loop(T=12, dt=0.1, bits=6, n_c=2):
    """The exhaustive receding-horizon loop on the paper's double integrator by hand: every window
    enumerates its ``(2**bits)**n_c`` plans, holds the last input to ``T`` and charges ``φ`` there."""
    A, B = np.array([[1.0, dt], [0.0, 1.0]]), np.array([dt**2 / 2, dt])
    Q, R, P, ref = np.diag([2000.0, 50.0]), 0.1, 1e8 * np.eye(2), np.array([1.0, 0.0])
    levels = np.linspace(-5.0, 5.0, 2**bits)
    plans = np.stack(np.meshgrid(*[levels] * n_c, indexing="ij"), axis=-1).reshape(-1, n_c)

    def stage(X, u):
        return np.einsum("si,ij,sj->s", X - ref, Q, X - ref) + R * u**2

    x, cost = np.zeros(2), 0.0
    for t in range(T - n_c + 1):
        X, J = np.tile(x, (len(plans), 1)), np.zeros(len(plans))
        for k in range(t, T):
            u = plans[:, min(k - t, n_c - 1)]
            J += stage(X, u)
            X = X @ A.T + u[:, None] * B
        best = plans[np.argmin(J + np.einsum("si,ij,sj->s", X - ref, P, X - ref))]
        for u in (best if t == T - n_c else best[:1]):
            cost += stage(x[None], np.array([u]))[0]
            x = A @ x + u * B
    return x, cost + (x - ref) @ P @ (x - ref)


def test_double_integrator_study(tmp_path):
    """Fig. 3: the exhaustive receding cost is the numpy loop's, every seed that found each window's
    optimum reaches it, the means are those of the seeds, and CasADi's open loop is below both loops."""
    pytest.importorskip("casadi")
    s = _study("double-integrator", tmp_path)
    x, cost = _numpy_double_integrator_loop()
    assert s["exhaustive_receding_cost"] == pytest.approx(cost, rel=1e-10)
    assert s["seeds"] == len(s["per_seed"]) == 2 and s["cells"] == 2 + 1 + 3
    for rec in s["per_seed"]:
        if rec["window_optimal_fraction"] == 1.0:
            assert rec["cost"] == pytest.approx(cost, rel=1e-10)
            assert rec["final_state"] == pytest.approx(list(x), abs=1e-9)
    per_seed = {k: [r[k] for r in s["per_seed"]] for k in ("cost", "local_cost", "queries", "local_queries")}
    assert s["cost_mean"] == pytest.approx(np.mean(per_seed["cost"]))
    assert s["local_cost_mean"] == pytest.approx(np.mean(per_seed["local_cost"]))
    assert s["queries_mean"] == np.mean(per_seed["queries"])
    assert s["local_queries_mean"] == np.mean(per_seed["local_queries"])
    assert s["global_le_local_all_seeds"] == all(g <= l for g, l in zip(per_seed["cost"], per_seed["local_cost"]))
    assert set(s["casadi"]) == {"receding_horizon", "open_loop", "continuous_time"}
    # the open-loop optimum over continuous controls in the same box bounds every closed loop on the same dynamics
    assert s["casadi"]["open_loop"] <= min(s["casadi"]["receding_horizon"], cost) * (1 + 1e-9)
    md = quick_md(tmp_path / "double-integrator-quick.md")
    assert f"| receding horizon, exhaustive window search (M = 6) | {cost:.6g} | – |" in md
    assert np.shape(s["trajectories"]["GS"][0]) == (2, 13, 2) and np.shape(s["trajectories"]["LS"][1]) == (2, 12, 1)


def test_double_integrator_script_without_casadi_is_one_line_naming_its_install(tmp_path):
    """Through study_script as experiments/ calls it (the script's argv, results/ beside the script, sys.exit):
    the references run first, so the sweep stops before any closed loop."""
    code = ("import sys; sys.modules['casadi'] = None; sys.argv = ['double_integrator.py', '--quick']\n"
            f"from quantgraph.cli import study_script\nstudy_script('double-integrator', {str(tmp_path / 'x.py')!r})")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and len(proc.stderr.splitlines()) == 1
    assert "the double-integrator study (its CasADi references) needs casadi" in proc.stderr
    assert "pip install 'quantgraph[reference]'" in proc.stderr
    assert (tmp_path / "results" / "double-integrator-quick.jsonl").read_text() == ""


def test_graph_study(tmp_path):
    """Study ``graphs``: every walk reaches its target at a cost at least scipy's shortest distance
    (the study's optimum), Dijkstra and A* agree with scipy, the monolithic cells count the paths a
    depth-first enumeration finds, and the summary's means are those of the cells."""
    from scipy.sparse.csgraph import dijkstra as scipy_dijkstra

    from quantgraph.graphs import families

    s = _study("graphs", tmp_path)
    records = [json.loads(line) for line in (tmp_path / "graphs-quick.jsonl").read_text().splitlines()]
    assert s["cells"] == len(records) and {r["cell"]["series"] for r in records} == {"receding", "classical",
                                                                                       "monolithic"}
    for rec in records:
        cell, res = rec["cell"], rec["result"]
        inst = families.build(cell["family"], cell["nodes"], cell["seed"])
        g = inst.graph
        if cell["series"] == "monolithic":
            heads = {}
            for a, b, _ in g.edges:
                heads.setdefault(a, []).append(b)

            def count(v):
                return 1 if v == g.index(inst.target) else sum(count(w) for w in heads.get(v, []))

            assert res["paths"] == count(g.index(inst.source)) and res["dp_evaluations"] == len(g.edges)
            assert res["optimal"] == math.isclose(res["cost"], res["optimum"])
            continue
        exact = scipy_dijkstra(g.to_scipy()[0], indices=g.index(inst.source))[g.index(inst.target)]
        if cell["series"] == "classical":
            assert math.isclose(res["distance"], exact, rel_tol=1e-12)
        else:
            assert res["reached"] and math.isclose(res["optimum"], exact, rel_tol=1e-12)
            assert res["cost"] >= exact - 1e-9 and math.isclose(res["relative_gap"], (res["cost"] - exact) / exact,
                                                                 rel_tol=1e-9, abs_tol=1e-12)
    for row in s["receding"]:
        mine = [r["result"] for r in records if r["cell"]["series"] == "receding"
                and all(r["cell"][k] == row[k] for k in ("family", "nodes", "heuristic", "N_c"))]
        assert row["queries"] == np.mean([r["queries"] for r in mine]) and row["reached"] == 1.0
    assert {r["heuristic"] for r in s["receding"] if r["family"] == "geometric"} == {"zero", "euclidean", "alt"}
    assert "Every walk reached its target" in s["conclusion"]
