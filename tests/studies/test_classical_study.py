"""Study ``classical`` (quick grid, through the command line), checked against what does not come from the
study: every window's optimum by numpy brute force on the instance built here, the work counts from their
definitions (annealing ``reads·sweeps·n`` and the Wilson bound, SCIP's nodes, ``2ⁿ``), the fits and the
winners from the recorded numbers, and a resumed cell against its first run (the same key, the same counts)."""

import json
import math
import statistics

import jax
import jax.numpy as jnp
import numpy as np
import pytest

pytest.importorskip("dwave.samplers")
pytest.importorskip("pyscipopt")

from quick_study import run_quick_study  # noqa: E402

import quantgraph as qg  # noqa: E402
from quantgraph.studies import run_study  # noqa: E402


def _brute_force(Q, q, c):
    Q, q = np.asarray(Q, float), np.asarray(q, float)
    n = q.shape[0]
    bits = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(float)
    return float(np.min(np.einsum("si,ij,sj->s", bits, Q, bits) + bits @ q + float(c)))


def _exhaustive_loop(problem, config):
    """The exhaustive closed loop of key 0 (a batch of one: the program the study compiled already)."""
    return qg.solve_batch(problem, jnp.stack([jax.random.key(0)]), config, "exhaustive")


def _optimum(cell):
    """The window's optimum, built here: the QUBO (or the rollouts) at the exhaustive loop's state."""
    if cell["family"] == "random dense":
        rng = np.random.default_rng([cell["n"], cell["instance"]])
        U = np.triu(rng.integers(-5, 6, size=(cell["n"], cell["n"])), 1)
        return _brute_force(U, rng.integers(-5, 6, size=cell["n"]), 0.0)
    if cell["family"] == "double integrator":
        p = qg.double_integrator_problem(bits=cell["M"])
        config = qg.QuantGraphConfig(global_bits=cell["M"], control_horizon=cell["N_c"])
        x = _exhaustive_loop(p, config).xs[0, cell["t"]]
        return _brute_force(*qg.window_qubo(p, x, cell["t"], cell["N_c"]))
    from quantgraph.studies.classical import QUICK_CP_LOOP
    from quantgraph.studies.paper import cart_pole_setup

    loop, config = cart_pole_setup(**QUICK_CP_LOOP)
    x = _exhaustive_loop(loop, config).xs[0, cell["t"]]
    return float(np.min(np.asarray(qg.window_costs(qg.cart_pole_problem(bits=cell["M"]), x, cell["t"], cell["N_c"]))))


def _wilson_lower(hits, runs, confidence=0.95):
    z = statistics.NormalDist().inv_cdf(confidence)
    rate = hits / runs
    centre = rate + z * z / (2 * runs)
    spread = z * math.sqrt(rate * (1 - rate) / runs + z * z / (4 * runs * runs))
    return max(0.0, (centre - spread) / (1 + z * z / runs))


def _records(path):
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_classical_study(tmp_path):
    s = run_quick_study("classical", tmp_path)
    assert {"windows", "fits", "wins", "loops", "schedules_chosen", "units", "caveat", "p_target"} <= set(s)
    assert "not one classical cost evaluation" in s["caveat"]
    records = _records(tmp_path / "classical-quick.jsonl")
    windows = [(r["cell"], r["result"]) for r in records if r["cell"]["part"] == "window"]
    assert {c["family"] for c, _ in windows} == {"double integrator", "cart pole", "random dense"}
    grid = {(beta, sweeps) for beta, sweeps in s["schedules"]}
    # costs agree to float64 rounding (the paper's windows: terms ~1e9 that cancel, so |Δ| ≲ 1e-6): abs=1e-5
    for cell, r in windows:
        n = r["n"]
        optimum = _optimum(cell)
        assert r["optimum"] == pytest.approx(optimum, rel=1e-12, abs=1e-5), cell
        assert r["exhaustive_work"] == 2**n
        # GroverMin: its 99 % quantile is finite exactly when 99 % of its seeds found the minimum
        assert (r["grover_work"] is not None) == (r["grover_success"] >= 0.99)
        assert r["grover_work"] is None or r["grover_work"] == int(r["grover_work"]) >= 1
        assert r["grover_seeds"] == 20
        # annealing: a claimed success is the optimum; the work is its definition
        assert (r["anneal_beta"], r["anneal_sweeps"]) in grid
        assert r["anneal_run_work"] == r["anneal_reads"] * r["anneal_sweeps"] * n
        assert r["anneal_success"] == pytest.approx(r["anneal_hits"] / r["anneal_reads"], abs=1e-15)
        lower = _wilson_lower(r["anneal_hits"], r["anneal_reads"]) if r["anneal_hits"] else 0.0
        assert r["anneal_lower"] == pytest.approx(lower, rel=1e-12)
        if r["anneal_hits"]:
            assert r["anneal_best_cost"] == pytest.approx(optimum, rel=1e-12, abs=1e-5), cell
            needed = math.ceil(math.log(0.01) / math.log(1 - lower))
            assert r["anneal_work"] == needed * r["anneal_sweeps"] * n
        else:
            assert r["anneal_work"] is None   # inf in the file
        assert len(r["anneal_pilot_rate"]) == len(r["anneal_pilot_work"]) == len(grid)
        # SCIP on every QUBO window; it proves the optimum, and its cost is it
        if cell["family"] == "cart pole":
            assert r["miqp_work"] is None and r["miqp_status"].startswith("no QUBO")
        else:
            assert r["miqp_status"] == "optimal" and r["miqp_found"]
            assert r["miqp_cost"] == pytest.approx(optimum, rel=1e-12, abs=1e-5)
            assert r["miqp_work"] == r["miqp_nodes"] >= 1
    # the winners are the least of the recorded medians; the fit is the line through the two random sizes
    for w in s["wins"]:
        work = {k: w[f"{k}_work"] for k in ("grover", "anneal", "miqp", "exhaustive") if w[f"{k}_work"] is not None}
        assert w["least_work"] == min(work, key=work.get)
        seconds = {k: w[f"{k}_seconds"] for k in ("anneal", "miqp", "exhaustive") if w[f"{k}_seconds"] is not None}
        assert w["least_seconds"] == min(seconds, key=seconds.get)
    rand = {r["n"]: r for c, r in windows if c["family"] == "random dense"}
    fit = next(f for f in s["fits"] if (f["family"], f["solver"], f["what"]) == ("random dense", "grover", "work"))
    slope = math.log(rand[8]["grover_work"] / rand[6]["grover_work"]) / math.log(2.0**8 / 2.0**6)
    assert fit["exponent"] == pytest.approx(slope, rel=1e-9) and fit["points"] == 2
    assert all(f["exponent"] is None for f in s["fits"] if f["family"] == "cart pole")   # one size: NaN, null
    # closed loops: every search reaches the exhaustive loop; work per window as defined
    loops = {(r["problem"], r["search"]): r for r in s["loops"]}
    assert set(loops) == {("double integrator", k) for k in ("gas", "anneal", "miqp", "exhaustive")} | \
        {("cart pole", "exhaustive")}
    for (problem, search), r in loops.items():
        assert r["reaches_exhaustive"] and r["window_optimal"] == 1.0 and r["feasible"], (problem, search)
    assert loops[("double integrator", "anneal")]["work_per_window"] == 100 * 1000 * 8   # the default AnnealConfig
    assert loops[("double integrator", "anneal")]["work_unit"] == "spin updates"
    for problem, n in {"double integrator": 4 * 2, "cart pole": 3 * 2}.items():
        assert loops[(problem, "exhaustive")]["work_per_window"] == 2**n
    assert loops[("double integrator", "miqp")]["work_unit"] == "nodes"
    assert loops[("double integrator", "gas")]["work_per_window"] > 0
    # resume: a deleted cell runs again, alone, and its key gives the same counts
    path = tmp_path / "classical-quick.jsonl"
    lines = path.read_text().splitlines(keepends=True)
    drop = next(i for i, r in enumerate(records) if r["cell"].get("n") == 8 and r["cell"]["part"] == "window")
    path.write_text("".join(lines[:drop] + lines[drop + 1:]))
    again = run_study("classical", tmp_path, quick=True, progress=False)
    redone = _records(path)[-1]
    assert redone["cell"] == records[drop]["cell"] and len(_records(path)) == len(records)
    timed = ("seconds", "grover_seconds", "anneal_seconds", "miqp_seconds", "exhaustive_seconds")
    assert {k: v for k, v in redone["result"].items() if not k.endswith(timed)} == \
        {k: v for k, v in records[drop]["result"].items() if not k.endswith(timed)}
    assert again["schedules_chosen"] == s["schedules_chosen"]
