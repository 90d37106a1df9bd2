"""The quantgraph command: JSON output, figures, help, and bad input (exit 2, one line)."""

import json
import math
import subprocess
import sys

import pytest

from quantgraph.studies.paper import undocumented_json_keys


def _cli(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "quantgraph.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def _main(capfd, *args):
    """``quantgraph ARGS`` in this process (``cli.main``, what ``python -m quantgraph.cli`` calls): ``(exit
    code, stdout, stderr)``, file descriptors included.  No start-up, and a second run of the same
    shapes reuses the first's compiled programs; the command's own start is tested by the ``_cli`` runs."""
    from quantgraph import cli

    code = cli.main(list(args))
    captured = capfd.readouterr()
    return code, captured.out, captured.err


def test_static_graph_json_reproduces_table_one():
    proc = _cli("run", "static-graph", "--json", "--seeds", "3")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert sorted(p["cost"] for p in out["paths"]) == [18, 22, 23, 29, 34]
    assert out["local_cost"] == 22 and out["pruned_fraction"] == pytest.approx(0.6)
    assert out["best_cost"] == 18 and out["best_path"] == "a-d-e-f-g-h"
    for key in ("problem", "seeds", "cost_mean", "cost_std", "queries_mean"):
        assert key in out
    assert not undocumented_json_keys(out)   # every key is described in studies.paper.RUN_JSON_KEYS


def test_double_integrator_json_and_figure(tmp_path):
    proc = _cli("run", "double-integrator", "--json", "--seeds", "2", "--policy", "paper", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    for key in ("problem", "seeds", "cost_mean", "cost_std", "final_state_mean", "queries_mean",
                "window_optimal_fraction"):
        assert key in out, key
    assert out["seeds"] == 2 and out["policy"] == "paper" and len(out["final_state_mean"]) == 2
    assert not undocumented_json_keys(out)
    assert (tmp_path / "double-integrator.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "double-integrator.json").read_text())["cost_mean"] == out["cost_mean"]


def test_double_integrator_streams_wide_windows_from_the_command_line(capfd, monkeypatch):
    """--bits sets the global stage's M; --engine streaming streams every window, and a window too
    large for QUANTGRAPH_MAX_BYTES streams by itself (the summary counts them).  In this process: the
    limit is read when a solve starts, not when the command does."""
    code, stdout, stderr = _main(capfd, "run", "double-integrator", "--json", "--seeds", "2", "--bits", "5",
                                 "--engine", "streaming")
    assert code == 0, stderr
    out = json.loads(stdout)
    assert out["engine"] == "streaming" and out["streamed_windows"] == 2 * 11 and out["window_optimal_fraction"] > 0.8
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "720000")
    code, stdout, stderr = _main(capfd, "run", "double-integrator", "--json", "--seeds", "1", "--bits", "7")
    assert code == 0, stderr
    out = json.loads(stdout)
    assert out["engine"] == "analytic" and out["streamed_windows"] == 11


def test_bad_model_exits_2_and_names_the_models():
    proc = _cli("run", "cart-pole", "--model", "pendulum")
    assert proc.returncode == 2
    assert all(name in proc.stderr for name in ("'paper'", "'point-mass'", "'rod'"))


def test_demo_runs_both_local_stage_readings_and_says_which_matched(tmp_path):
    """The demo's summary is the text's reading; it also runs the local stage under the script's
    (next-stage, Fig. 3's LS curve ≈ 0.87) from the same keys, prints a verdict for each, draws
    both with the target, and reports its wall and compile time."""
    proc = _cli("demo", "--seeds", "2", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert any(l.startswith("  NO MATCH: Fig. 3, local stage") and "the text's (terminal P)" in l for l in lines)
    assert any(l.startswith("  match: Fig. 3, local stage") and "the script's (next-stage)" in l for l in lines)
    assert any(l.startswith("  match: Fig. 3, global stage") for l in lines)
    assert lines[-1].endswith("s compiling (the compilation cache is off)"), lines[-1]
    out = json.loads((tmp_path / "double-integrator.json").read_text())
    assert out["local_lookahead"] == "terminal" and out["local_final_state_mean"][0] == pytest.approx(0.056, abs=2e-3)
    assert out["script_local_final_state_mean"][0] == pytest.approx(0.869, abs=2e-3)   # Fig. 3's LS: ≈ 0.87
    assert out["final_state_mean"][0] == pytest.approx(1.0, abs=1e-6)
    assert out["wall_seconds"] > 0 and out["compile_seconds"] >= 0 and out["compilation_cache"] is None
    assert not undocumented_json_keys(out)
    assert (tmp_path / "double-integrator.png").stat().st_size > 10_000


def test_the_command_s_docstring_names_every_study():
    from quantgraph import cli
    from quantgraph.studies import STUDIES

    assert [name for name in STUDIES if name not in cli.__doc__] == []


def test_figure_titles_name_the_reading():
    from quantgraph.cli import _figure_title

    base = {"problem": "double-integrator", "dt": 0.1, "seeds": 3}
    assert "the text's (terminal P) reading" in _figure_title({**base, "local_lookahead": "terminal"})
    assert "the script's (next-stage) reading" in _figure_title({**base, "local_lookahead": "next-stage"})
    assert "both readings" in _figure_title({**base, "script_local_final_state_mean": [0.87, 0.0]})
    assert "model rod" in _figure_title({**base, "problem": "cart-pole", "model": "rod"})


def test_cart_pole_readings_and_the_per_seed_report():
    proc = _cli("run", "cart-pole", "--json", "--seeds", "2", "--dt", "0.1", "--horizon", "8", "--model", "rod",
                "--no-window-terminal", "--prediction-horizon", "4")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert (out["model"], out["dt"], out["horizon"], out["window_terminal"], out["prediction_horizon"]) == \
        ("rod", 0.1, 8, False, 4)
    for key in ("final_state_mean", "final_angle_wrapped_mean", "cost_mean", "swung_up_fraction", "queries_mean",
                "window_optimal_fraction"):
        assert key in out, key
    assert len(out["per_seed"]) == 2
    for rec in out["per_seed"]:
        assert set(rec) >= {"final_state", "final_angle_wrapped", "cost", "swung_up", "queries",
                            "window_optimal_fraction"}
        theta = rec["final_state"][1]
        assert rec["final_angle_wrapped"] == pytest.approx((theta + math.pi) % (2 * math.pi) - math.pi)
    assert out["swung_up_fraction"] == sum(r["swung_up"] for r in out["per_seed"]) / 2


def test_cart_pole_default_reports_the_script_s_and_the_figure_s_dt(tmp_path, capfd):
    """Without --dt the cart pole runs at both candidate steps (a short horizon keeps this quick; the
    swing-up itself at T = 60 is checked in tests/studies/test_paper_studies.py::test_fidelity_study).  In this
    process: the text report's run reuses the JSON run's compiled loops."""
    code, stdout, stderr = _main(capfd, "run", "cart-pole", "--json", "--seeds", "1", "--horizon", "8",
                                 "--out", str(tmp_path))
    assert code == 0, stderr
    out = json.loads(stdout)
    assert [r["dt"] for r in out["runs"]] == [0.05, 0.1] and all(r["model"] == "paper" for r in out["runs"])
    assert not undocumented_json_keys(out)
    assert out["swung_up_fraction_by_dt"] == {str(r["dt"]): r["swung_up_fraction"] for r in out["runs"]}
    for dt in ("0.05", "0.1"):
        assert (tmp_path / f"cart-pole-dt{dt}.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "cart-pole.json").read_text())["runs"][1]["dt"] == 0.1
    code, stdout, _ = _main(capfd, "run", "cart-pole", "--seeds", "1", "--horizon", "8")
    assert code == 0 and "dt = 0.05 (the script file's step)" in stdout and "dt = 0.1 (the figure's step)" in stdout


def test_help_explains_every_option():
    proc = _cli("run", "--help")
    assert proc.returncode == 0
    for option in ("--seeds", "--policy", "--out", "--json", "static-graph", "cart-pole", "shifted", "--dt",
                   "--horizon", "--model", "--local-lookahead", "--no-window-terminal", "--prediction-horizon",
                   "--bits", "--engine"):
        assert option in proc.stdout


@pytest.mark.parametrize("args", [
    ("run", "pendulum"),
    ("run", "double-integrator", "--policy", "greedy"),
    ("run", "double-integrator", "--seeds", "0"),
    ("run", "double-integrator", "--seeds", "many"),
    ("frobnicate",),
    ("run", "cart-pole", "--dt", "-0.1"),
    ("run", "cart-pole", "--dt", "nan"),
    ("run", "cart-pole", "--horizon", "0"),
    ("run", "double-integrator", "--local-lookahead", "greedy"),
    ("run", "double-integrator", "--model", "rod"),
    ("run", "static-graph", "--no-window-terminal"),
    ("run", "cart-pole", "--local-lookahead", "next-stage"),
    ("run", "cart-pole", "--bits", "8"),
    ("run", "double-integrator", "--bits", "0"),
    ("run", "double-integrator", "--engine", "quantum"),
])
def test_bad_input_exits_2_with_one_line(capsys, args):
    """In this process (``cli.main``: a start-up per case would cost more than the case); the
    command's own start is tested above, a traceback here would fail the test all the same."""
    from quantgraph import cli

    try:
        code = cli.main(list(args))
    except SystemExit as exit_:   # argparse's refusals
        code = exit_.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "error" in lines[0] and "Traceback" not in err


def test_verify_json_passes_on_small_instances():
    proc = _cli("verify", "--max-qubits", "9", "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["passed"] and len(out["instances"]) >= 3
    assert all(r["qubits"] <= 9 and r["max_abs_dp"] <= 1e-9 for r in out["instances"])


def test_verify_with_no_instance_that_fits_exits_2():
    proc = _cli("verify", "--max-qubits", "2")
    assert proc.returncode == 2 and "no instance fits" in proc.stderr
