"""Every quantgraph run ends with what it reproduced of the paper (issue 30): the figure or table, the
paper's value, ours with the reading used, and match or not."""

import json

import pytest

from quantgraph.cli import main
from quantgraph.studies.paper import paper_verdicts, verdict_lines


def _double_integrator(local_q, final, lookahead="terminal"):
    return {"problem": "double-integrator", "local_lookahead": lookahead, "window_terminal": True,
            "local_final_state_mean": [local_q, 0.0], "final_state_mean": final}


def test_double_integrator_verdicts_name_the_reading():
    text = paper_verdicts(_double_integrator(0.056, [1.0, -1e-9]))
    assert [row["match"] for row in text] == [False, True]
    assert "the text's (terminal P)" in text[0]["ours"] and "--local-lookahead next-stage" in text[0]["ours"]
    script = paper_verdicts(_double_integrator(0.869, [1.0, 0.0], "next-stage"))
    assert [row["match"] for row in script] == [True, True] and "the script's" in script[0]["ours"]
    assert not paper_verdicts(_double_integrator(0.869, [0.9, 0.0], "next-stage"))[1]["match"]


def test_the_demo_s_two_local_readings_each_get_a_verdict():
    summary = {**_double_integrator(0.056, [1.0, 0.0]), "script_local_final_state_mean": [0.869, 0.007]}
    rows = paper_verdicts(summary)
    assert [(r["figure"], r["match"]) for r in rows] == [("Fig. 3, local stage", False), ("Fig. 3, local stage", True),
                                                         ("Fig. 3, global stage", True)]
    assert "the text's" in rows[0]["ours"] and "--local-lookahead" not in rows[0]["ours"]
    assert "q_T = 0.869 under the script's (next-stage)" in rows[1]["ours"]


def test_cart_pole_verdicts_cover_each_step():
    runs = [{"dt": dt, "swung_up_fraction": f, "seeds": 10, "model": "paper", "window_terminal": True}
            for dt, f in ((0.05, 0.0), (0.1, 1.0))]
    rows = paper_verdicts({"problem": "cart-pole", "runs": runs})
    assert [(r["figure"], r["match"]) for r in rows] == [("Fig. 4, swing-up at dt = 0.05", False),
                                                         ("Fig. 4, swing-up at dt = 0.1", True)]
    assert verdict_lines({"problem": "cart-pole", "runs": runs})[0].startswith("NO MATCH: Fig. 4")


def test_static_graph_run_prints_and_reports_its_verdicts(capsys):
    assert main(["run", "static-graph", "--seeds", "2"]) == 0
    out = capsys.readouterr().out
    assert "Against the paper:" in out and "match: Table I, optimum: paper a-d-e-f-g-h, cost 18" in out
    assert main(["run", "static-graph", "--seeds", "2", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [row["match"] for row in report["paper_verdicts"]] == [True, True] and report["best_cost"] == 18.0


def test_an_unknown_problem_has_no_verdicts():
    with pytest.raises(ValueError, match="no paper verdicts"):
        paper_verdicts({"problem": "pendulum"})
