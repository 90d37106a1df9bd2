"""``quantgraph study feedback --quick``: every part written, its numbers consistent with the
solver run afresh, and a second run resumes without recomputing."""

import dataclasses
import json

import numpy as np
import pytest
from quick_study import quick_md  # noqa: E402
from quick_study import run_quick_study

from quantgraph.search.gas import GasConfig
from quantgraph.solver.batch import solve_batch
from quantgraph.studies import feedback, precision
from quantgraph.studies.common import seed_keys


def test_feedback_study_quick(tmp_path):
    pytest.importorskip("casadi")   # part (c)'s CasADi closed loop (the reference extra)
    from quantgraph.references import continuous

    s = run_quick_study("feedback", tmp_path)
    (starved,) = s["search"]
    assert starved["miss"] == "f = 0.5"
    assert 0 < starved["miss_rate"] <= 1 and 0 < starved["open_miss_rate"] <= 1
    assert 0 <= starved["miss_rate_first_half"] <= 1 and starved["equal_bits_window_bits"] == 6
    expected = 1 - starved["cost_excess"] / starved["open_cost_excess"]
    assert starved["repaired"] == pytest.approx(expected, rel=1e-12)
    assert starved["cost_excess"] == pytest.approx(starved["cost"] / starved["reference_cost"] - 1, rel=1e-12)
    assert [r["plant"] for r in s["plants"]] == ["nominal", "pole mass +20 %"]
    assert [(r["kind"], r["level"]) for r in s["noise"]] == [("sensor", 0.01)]
    assert len(s["verdicts"]) == 3 and s["verdicts"][0].startswith("Claim 1")
    md = quick_md(tmp_path / "feedback-quick.md")
    for heading in ("(a) Search errors", "(b) Model mismatch", "(c) Process and sensor noise", "Verdicts"):
        assert heading in md

    # a recorded plant cell is the solver's closed loop on that plant, run here afresh
    lines = [json.loads(line) for line in (tmp_path / "feedback-quick.jsonl").read_text().splitlines()]
    assert len(lines) == len(feedback._grid(True))
    heavier = {r["cell"]["seed"]: r for r in lines if r["cell"]["part"] == "plant"
               and r["cell"]["plant"] == "pole mass +20 %"}
    nominal = {r["cell"]["seed"]: r["result"] for r in lines if r["cell"]["part"] == "plant"
               and r["cell"]["plant"] == "nominal"}
    cell = {k: v for k, v in heavier[0]["cell"].items() if k != "seed"}
    problem, config = feedback._setup("cart-pole", True)
    plant = feedback._plant(cell, problem)
    assert float(plant.pole_mass) == pytest.approx(0.12) and plant.model == "paper"
    zero = np.zeros((4, 4))
    seeds = sorted(heavier)
    again = solve_batch(problem, seed_keys(seeds), dataclasses.replace(config, gas=GasConfig(fidelity=0.5)),
                        plant=plant, process_noise=zero, measurement_noise=zero)
    for i, seed in enumerate(seeds):
        result = heavier[seed]["result"]
        assert float(again.cost[i]) == result["cost"]
        np.testing.assert_array_equal(np.asarray(again.xs[i, -1]), result["final_state"])
        assert nominal[seed]["cost"] != result["cost"]        # the plant mattered

    # part (c)'s CasADi closed loop: noise-free it is receding_horizon_optimum's loop; with noise it re-plans under
    # the draws of the quantgraph loop of the same seed
    assert [(r["kind"], r["level"], r["seeds"], r["failed"]) for r in s["references"]] == [
        ("none", 0.0, 1, 0), ("sensor", 0.01, 2, 0)]
    (noisy,) = s["noise"]
    assert noisy["reference_seeds"] == 2 and noisy["reference_cost"] == pytest.approx(s["references"][1]["cost"])
    assert "CasADi" in s["verdicts"][2] and "CasADi closed loop" in md
    problem, config = feedback._setup("double-integrator", True)
    clean = next(r["result"] for r in lines if r["cell"]["part"] == "reference" and r["cell"]["kind"] == "none")
    assert clean["cost"] == pytest.approx(continuous.receding_horizon_optimum(problem, config.window).cost, rel=1e-9)
    refs = {r["cell"]["seed"]: r for r in lines if r["cell"]["part"] == "reference" and r["cell"]["kind"] == "sensor"}
    loops = {r["cell"]["seed"]: r["result"] for r in lines if r["cell"]["part"] == "noise"}
    seeds = sorted(refs)
    sensor = feedback._noises(refs[0]["cell"], 2)[1]
    assert np.allclose(sensor, 1e-4 * np.eye(2))
    again = solve_batch(problem, seed_keys(seeds), dataclasses.replace(config, gas=GasConfig(fidelity=0.5)),
                        plant=problem.system, process_noise=np.zeros((2, 2)), measurement_noise=sensor)
    n_windows = again.window_states.shape[1]
    for i, seed in enumerate(seeds):
        assert float(again.cost[i]) == loops[seed]["cost"]
        process, measured = feedback.reference_draws(refs[seed]["cell"], seed)
        loop_measured = np.asarray(again.window_states[i] - again.xs[i, :n_windows])
        assert np.all(process == 0) and np.abs(measured).max() > 1e-3
        np.testing.assert_allclose(measured, loop_measured, rtol=0, atol=1e-14)   # the quantgraph loop's draws
        ref = continuous.receding_horizon_closed_loop(problem, config.window, measured=loop_measured)
        assert refs[seed]["result"]["cost"] == pytest.approx(ref.cost, rel=1e-9)
        assert ref.cost != pytest.approx(clean["cost"], rel=1e-9)   # the noise mattered
    # the study's full double integrator: its noise-free CasADi closed loop is the precision study's
    # receding-horizon reference (the same configuration: N_c = 2, windows to T, dt = 0.1, T = 12)
    full, full_config = feedback._setup("double-integrator", False)
    spec = precision.PRECISION_SYSTEMS["double-integrator"]
    reported = continuous.receding_horizon_optimum(precision._precision_problem("double-integrator", 6),
                                                   precision.PRECISION_CONTROL_HORIZON, spec["prediction_horizon"])
    closed = continuous.receding_horizon_closed_loop(full, full_config.window)
    assert closed.cost == pytest.approx(reported.cost, rel=1e-9)
    np.testing.assert_allclose(closed.xs, reported.xs, rtol=0, atol=1e-9)

    before = (tmp_path / "feedback-quick.jsonl").read_text()
    again_summary = run_quick_study("feedback", tmp_path)   # resumed: nothing recomputed
    assert (tmp_path / "feedback-quick.jsonl").read_text() == before
    assert again_summary["search"] == s["search"]


def test_reference_closed_loop_refuses_draws_of_another_shape():
    pytest.importorskip("casadi")
    from quantgraph.references import continuous

    problem, config = feedback._setup("double-integrator", True)
    n_windows = len(config.window.starts(problem.horizon))
    with pytest.raises(ValueError, match=r"measured must be draws of shape \(5, 2\).*got shape \(6, 2\)"):
        continuous.receding_horizon_closed_loop(problem, config.window, measured=np.zeros((n_windows + 1, 2)))
    with pytest.raises(ValueError, match=r"process must be draws of shape \(6, 2\)"):
        continuous.receding_horizon_closed_loop(problem, config.window, process=np.zeros((6, 3)))
    with pytest.raises(ValueError, match="finite"):
        continuous.receding_horizon_closed_loop(problem, config.window, process=np.full((6, 2), np.nan))
