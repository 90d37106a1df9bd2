"""``quantgraph study feedback --quick``: every part written, its numbers consistent with the
solver run afresh, and a second run resumes without recomputing."""

import dataclasses
import json

import numpy as np
import pytest
from quick_study import run_quick_study

from quantgraph.search.gas import GasConfig
from quantgraph.solver.batch import solve_batch
from quantgraph.studies import feedback
from quantgraph.studies.common import seed_keys


def test_feedback_study_quick(tmp_path):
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
    md = (tmp_path / "feedback-quick.md").read_text()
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

    before = (tmp_path / "feedback-quick.jsonl").read_text()
    again_summary = run_quick_study("feedback", tmp_path)   # resumed: nothing recomputed
    assert (tmp_path / "feedback-quick.jsonl").read_text() == before
    assert again_summary["search"] == s["search"]
