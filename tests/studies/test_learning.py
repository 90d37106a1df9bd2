"""The learning study (quantgraph/studies/learning.py): a few Adam steps through the soft loop's
gradients move each estimate toward its truth, the paper's terminal weight hides the weight ratio,
and the quick study runs end to end (its two fits, run once, are the records the fit tests check).
The fits share their compiled gradients within the process."""

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("optax")

from quantgraph.studies import learning, run_study  # noqa: E402
from quick_study import quick_md  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """The quick study, once: its two fits (30 Adam steps each) are the records the tests check."""
    out = tmp_path_factory.mktemp("learning")
    return out, run_study("learning", out, quick=True, progress=False)


def _check_record(rec, steps):
    assert rec["steps"] == steps
    assert len(rec["loss_history"]) == len(rec["estimate_history"]) == len(rec["temperature_history"]) == steps
    assert rec["temperature_history"][0] > rec["temperature_history"][-1]  # annealed
    assert rec["relative_error"] == pytest.approx(abs(rec["estimate"] - rec["truth"]) / rec["truth"])
    assert rec["estimate"] == rec["estimate_history"][-1]
    assert 0 < rec["first_step_seconds"] <= rec["loop_seconds"] <= rec["seconds"]


def test_weight_ratio_fit_moves_toward_the_truth(quick):
    rec = quick[1]["fits"]["weight-ratio"]
    _check_record(rec, learning.RATIO_QUICK_STEPS)
    # measured: loss 1.07 -> 0.007, relative error 0.90 -> 0.21 (rho 4 -> 48)
    assert rec["loss_history"][-1] < 0.05 * rec["loss_history"][0]
    assert rec["relative_error"] < rec["start_relative_error"] / 3
    assert rec["hard_max_du"] < rec["hard_max_du_start"]
    lo, hi = rec["identical_interval"]  # the rho whose hard loop is the demonstration, the truth among them
    assert lo <= learning.RATIO_TRUTH <= hi and hi - lo < 10


def test_the_paper_terminal_weight_hides_the_weight_ratio():
    rhos = (1.0, 4.0, 40.0, 400.0)
    assert learning.identifiability(rhos, terminal="paper") == [0.0] * 4  # P = 1e8 I: the same loop for every rho
    ten_q = learning.identifiability(rhos)                                # P = 10 Q: only the truth's loop
    assert ten_q[2] == 0.0 and min(ten_q[0], ten_q[1], ten_q[3]) > 1.0


def test_pole_mass_fit_moves_toward_the_truth(quick):
    rec = quick[1]["fits"]["pole-mass"]
    _check_record(rec, learning.MASS_QUICK_STEPS)
    # measured: loss 0.047 -> 9e-5, relative error 2.0 -> 0.018 (m 0.3 -> 0.098)
    assert rec["loss_history"][-1] < 0.01 * rec["loss_history"][0]
    assert rec["relative_error"] < rec["start_relative_error"] / 10
    assert rec["observed_swung_up"]
    assert rec["hard_max_dx_fit"] < 0.05  # the hard loop at the estimate follows the first swing
    assert rec["one_step_estimate"] == pytest.approx(learning.MASS_TRUTH, rel=1e-9)  # noise-free: exact


def test_the_fit_s_loss_is_smallest_at_the_truth_over_the_first_swing():
    masses = (0.05, 0.1, 0.2, 0.4)
    losses = learning.pole_mass_losses(masses)
    assert int(np.argmin(losses)) == 1 and losses[1] < 1e-5


def test_quick_study(quick):
    tmp_path, s = quick
    assert s["cells"] == 2 and set(s["fits"]) == {"weight-ratio", "pole-mass"}
    ratio, mass = s["fits"]["weight-ratio"], s["fits"]["pole-mass"]
    assert ratio["steps"] == learning.RATIO_QUICK_STEPS and mass["steps"] == learning.MASS_QUICK_STEPS
    for rec in (ratio, mass):
        assert rec["other_starts"] == rec["other_estimates"] == []  # the full grid only
    assert all(du == 0.0 for du in ratio["scan_paper_terminal"])
    assert mass["gas_matches_observation"]
    for suffix in (".jsonl", ".json", ".md", ".png"):
        assert (tmp_path / f"learning-quick{suffix}").stat().st_size > 0
    md = quick_md(tmp_path / "learning-quick.md")
    assert s["conclusion"] in md and f"{ratio['estimate']:.4g}" in s["conclusion"]
    stored = json.loads((tmp_path / "learning-quick.json").read_text())
    assert stored["fits"]["pole-mass"]["estimate"] == mass["estimate"]
    script = Path(__file__).resolve().parents[2] / "experiments" / "learning.py"
    assert 'study_script("learning", __file__)' in script.read_text()
