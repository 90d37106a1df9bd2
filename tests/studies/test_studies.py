"""The quick studies end to end (through the command line), checked against invariants
that do not come from the code under test: brute force, exact DP, the closed form."""

import json
import math
import subprocess
import sys

import pytest

from quantgraph.studies import run_study


def _study(name, out, *extra):
    proc = subprocess.run([sys.executable, "-m", "quantgraph.cli", "study", name, "--quick", "--out", str(out),
                           "--json", *extra], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    stem = out / f"{name}-quick"
    for suffix in (".jsonl", ".json", ".md", ".png"):
        assert (stem.parent / (stem.name + suffix)).stat().st_size > 0
    assert summary["conclusion"] in (stem.parent / (stem.name + ".md")).read_text()
    return summary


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


def test_fidelity_study(tmp_path):
    """The readings of DESIGN.md §3a: each double-integrator row against what its lookahead and
    window must give (numpy-checked in test_readings), the cart pole at both time steps."""
    s = _study("fidelity", tmp_path)
    assert (tmp_path / "fidelity-quick-cart-pole.png").stat().st_size > 10_000
    for row in s["double_integrator"]:
        assert row["reproduces_ls"] == (row["lookahead"] == "next-stage")   # q_T ≈ 0.87 only with Q_{k+1}
        assert row["reproduces_gs"] == (row["window"] == "text")
        if row["all_windows_optimal_seeds"] == row["seeds"] and row["window"] == "text":
            assert row["final_state_mean"] == pytest.approx(row["exhaustive_final_state"], abs=1e-9)
    assert {(r["lookahead"], r["window"]) for r in s["double_integrator"]} == {("terminal", "text"),
                                                                                ("next-stage", "script")}
    # the paper's configuration on eq. cart_pole: swung up at the figure's dt = 0.1 (upright within
    # 0.05 rad, slower than 0.5 rad/s, checked by hand on the exhaustive loop), spinning at dt = 0.05
    cart = {row["dt"]: row for row in s["cart_pole"]}
    assert set(cart) == {0.05, 0.1} and all(r["model"] == "paper" and r["window"] == "text" for r in cart.values())
    wrapped = {dt: (r["exhaustive_final_state"][1] + math.pi) % (2 * math.pi) - math.pi for dt, r in cart.items()}
    assert abs(wrapped[0.1]) < 0.05 and abs(cart[0.1]["exhaustive_final_state"][3]) < 0.5
    assert abs(cart[0.05]["exhaustive_final_state"][3]) > 1.0
    assert cart[0.1]["reproduces_fig4"] and cart[0.1]["swung_up_seeds"] == 2 and cart[0.1]["exhaustive_swung_up"]
    assert not cart[0.05]["reproduces_fig4"] and not cart[0.05]["exhaustive_swung_up"]
    for row in cart.values():   # GroverMin found every window's optimum: the exhaustive loop, every seed
        assert row["window_optimal_fraction"] == 1.0
        assert row["final_state_mean"] == pytest.approx(row["exhaustive_final_state"], abs=1e-9)
    assert "dt=0.1: 2/2 seeds swing up, exhaustive yes" in s["conclusion"]
