"""The paper-reading studies end to end (fidelity, cart pole, GroverMin schedules), checked against
numpy loops written by hand.  A file of their own, so that the suite's two workers share the studies."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from quantgraph.studies import run_study
from quick_study import quick_md  # noqa: E402
from quick_study import run_quick_study as _study


def test_fidelity_study(tmp_path):
    """The readings of the paper (docs/paper.md, where the text and the scripts differ): each double-integrator row against what its lookahead and
    window must give (numpy-checked in test_readings), the cart pole at both time steps."""
    s = _study("fidelity", tmp_path, fresh_process=True)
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


def _numpy_cart_pole_loop(dt, T=60, n_c=2, coarse=5, fine=7, terminal=(3000.0, 0.01, 1.0, 0.01)):
    """The paper configuration's exhaustive receding-horizon loop on eq. cart_pole by hand: every
    window enumerates its plans (``coarse`` bits for the first three quarters, ``fine`` after), holds
    the last input to ``T``, charges ``φ`` there and drops plans that leave the state box."""
    from conftest import numpy_paper_step

    box = np.array([2.0, 2 * np.pi, 10.0, 4 * np.pi])
    Q, P = np.diag([10.0, 0.001, 1.0, 0.001]), np.diag(terminal)
    angle = lambda th: np.sin(th) ** 2 + (1 - np.cos(th)) ** 2

    def stage(X, u, k):
        return np.einsum("si,ij,sj->s", X, Q, X) + (1e-4 if k == T - 1 else 1e-3) * u**2 + 100 * angle(X[:, 1])

    def phi(X):
        return np.einsum("si,ij,sj->s", X, P, X) + 10000 * angle(X[:, 1])

    def step(X, u):
        return numpy_paper_step(X.T, u, dt=dt).T

    x, xs, us = np.array([0.0, np.pi, 0.0, 0.0]), [], []
    for t in range(T - n_c + 1):
        bits = coarse if t < 0.75 * T else fine
        levels = -10.0 + 20.0 / (2**bits - 1) * np.arange(2**bits)
        s = np.arange(2 ** (bits * n_c))
        plans = np.stack([levels[(s >> (bits * j)) & (2**bits - 1)] for j in range(n_c)], axis=1)
        X, J, inside = np.tile(x, (s.size, 1)), np.zeros(s.size), np.ones(s.size, bool)
        for k in range(t, T):
            u = plans[:, min(k - t, n_c - 1)]
            J += stage(X, u, k)
            X = step(X, u)
            inside &= np.all(np.abs(X) <= box, axis=1)
        best = plans[np.argmin(np.where(inside, J + phi(X), np.inf))]
        for u in (best if t == T - n_c else best[:1]):
            xs.append(x)
            us.append(u)
            x = step(x[None], np.array([u]))[0]
    xs = np.array(xs)
    cost = sum(stage(xs[k:k + 1], np.array([us[k]]), k)[0] for k in range(T)) + phi(x[None])[0]
    return x, cost


def test_cart_pole_study(tmp_path):
    """The paper configuration at both steps: the exhaustive variants are the numpy loop, every GroverMin
    seed that found each window's optimum is that loop, and it swings up at dt = 0.1 only (README)."""
    s = _study("cart-pole", tmp_path)
    for dt in (0.05, 0.1):
        assert (tmp_path / f"cart-pole-quick-dt{dt}.png").stat().st_size > 10_000
    by_hand = {dt: _numpy_cart_pole_loop(dt) for dt in (0.05, 0.1)}
    variants = {r["variant"]: r for r in s["variants_exhaustive"]}
    assert list(variants) == ["paper (T=60, dt=0.05, N_c=2, M=5/7)", "paper at dt=0.1 (the figure's 6 s)"]
    for row, dt in zip(variants.values(), (0.05, 0.1)):
        x, cost = by_hand[dt]
        wrapped = (x[1] + np.pi) % (2 * np.pi) - np.pi
        assert [row["final_q"], row["final_theta_wrapped"], row["final_q_dot"], row["final_theta_dot"]] == \
            pytest.approx([x[0], wrapped, x[2], x[3]], abs=1e-9)
        assert row["cost"] == pytest.approx(cost, rel=1e-10) and row["feasible"]
        assert row["swung_up"] == (abs(wrapped) < 0.05 and abs(x[3]) < 0.5) == (dt == 0.1)
    for run in s["paper_config"]:
        x, cost = by_hand[run["dt"]]
        assert run["seeds"] == 2 and run["bits"] == [5, 7] and run["horizon"] == 60
        for rec in run["per_seed"]:
            if rec["window_optimal_fraction"] == 1.0:
                assert rec["final_state"] == pytest.approx(list(x), abs=1e-9)
                assert rec["cost"] == pytest.approx(cost, rel=1e-10)
        assert run["swung_up_fraction"] == sum(r["swung_up"] for r in run["per_seed"]) / 2
        assert run["queries_mean"] == np.mean([r["queries"] for r in run["per_seed"]])
    md = quick_md(tmp_path / "cart-pole-quick.md")
    assert md.count("QuantGraph, paper config on eq. cart_pole, dt=") == 2
    assert "| paper at dt=0.1 (the figure's 6 s) | -0.019 | +0.002 | +1.496 | +0.386 | 13921 | yes | yes |" in md


def test_gas_schedules_study_and_its_script(tmp_path):
    """Through experiments/gas_schedules.py (--keys is the study's --seeds): success is the share of
    keys whose cost is the brute-force minimum (numpy); fewer keys rerun nothing and read a prefix."""
    proc = subprocess.run([sys.executable, "experiments/gas_schedules.py", "--quick", "--keys", "30", "--out",
                           str(tmp_path), "--json"], capture_output=True, text=True, timeout=900,
                          cwd=Path(__file__).resolve().parents[2])
    assert proc.returncode == 0, proc.stderr
    s = json.loads(proc.stdout)
    assert s["conclusion"] == "Stagnation stop, patience 4·√N; 30 keys per window."
    records = [json.loads(line) for line in (tmp_path / "gas-schedules-quick.jsonl").read_text().splitlines()]
    assert len(records) == s["cells"] == 3 * len(s["sizes"]) * 30
    fewer = run_study("gas-schedules", tmp_path, quick=True, progress=False, seeds=12)  # key i is the same
    assert len((tmp_path / "gas-schedules-quick.jsonl").read_text().splitlines()) == len(records)  # nothing new
    for summary, keys in ((s, 30), (fewer, 12)):
        for row in summary["rows"]:
            n = row["n"]
            rng = np.random.default_rng(n)
            Q = rng.normal(size=(n, n))
            Q, q = (Q + Q.T) / 2, rng.normal(size=n)
            bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
            best = np.min(np.einsum("si,ij,sj->s", bits, Q, bits) + bits @ q)
            mine = [r["result"] for r in records if r["cell"]["growth"] == row["growth"] and r["cell"]["n"] == n
                    and r["cell"]["seed"] < keys]
            assert row["keys"] == len(mine) == keys
            assert row["success"] == np.mean([abs(r["cost"] - best) <= 1e-9 * abs(best) for r in mine])
            assert row["queries_per_sqrt_N"] == pytest.approx(np.mean([r["queries"] for r in mine]) / 2 ** (n / 2))
    md = quick_md(tmp_path / "gas-schedules-quick.md").splitlines()
    assert md[0] == "Stagnation stop, patience 4·√N; 12 keys per window."
    assert md[2] == "| schedule | " + " | ".join(f"n={n}: success, queries/√N" for n in s["sizes"]) + " |"
    assert [line.split(" | ")[0] for line in md[4:]] == ["| λ = 2 (paper)", "| λ = 6/5 (BBHT, default)",
                                                          "| λ = 8/7 (Dürr–Høyer)"]
    with pytest.raises(ValueError, match="runs a fixed grid and takes no number of seeds"):
        run_study("precision", tmp_path, quick=True, seeds=3)
