"""The QuantGraph solver against exhaustive receding-horizon search and direct rollouts."""

import os
import subprocess
import sys
import textwrap

import jax
import numpy as np
import pytest

import quantgraph as qg

PAPER = qg.QuantGraphConfig(local_bits=10, global_bits=6, control_horizon=2)
SEEDS = 10


@pytest.fixture(scope="module")
def double_integrator_runs():
    problem = qg.double_integrator_problem()
    keys = jax.random.split(jax.random.key(2025), SEEDS)
    gas = qg.solve_batch(problem, keys, PAPER)
    exhaustive = qg.solve(problem, keys[0], PAPER, search="exhaustive")
    return problem, gas, exhaustive


def test_double_integrator_global_stage_matches_exhaustive_receding_horizon(double_integrator_runs):
    problem, gas, exhaustive = double_integrator_runs
    optimal = np.asarray(gas.window_optimal)
    assert optimal.mean() >= 0.99, optimal.mean()
    for s in range(SEEDS):
        if optimal[s].all():
            np.testing.assert_allclose(gas.cost[s], exhaustive.cost, rtol=1e-12)
            np.testing.assert_allclose(gas.us[s], exhaustive.us, atol=1e-12)
    # GS improves on the local stage in every seed
    assert np.all(np.asarray(gas.cost) <= np.asarray(gas.local.cost))
    final_error = np.abs(np.asarray(gas.xs[:, -1, 0]) - 1.0)
    print(f"final position error mean {final_error.mean():.3g} ± {final_error.std():.3g}")
    assert final_error.max() < 0.05


def test_solution_is_a_true_rollout_with_exactly_T_controls(double_integrator_runs):
    problem, gas, _ = double_integrator_runs
    assert gas.us.shape == (SEEDS, 12, 1) and gas.xs.shape == (SEEDS, 13, 2)
    A, B = np.array([[1, 0.1], [0, 1]]), np.array([0.005, 0.1])
    us, xs = np.asarray(gas.us[0, :, 0]), [np.zeros(2)]
    for u in us:
        xs.append(A @ xs[-1] + B * u)
    np.testing.assert_allclose(gas.xs[0], np.stack(xs), atol=1e-12)
    Q, R, P = np.diag([2000.0, 50.0]), 0.1, 1e8 * np.eye(2)
    dx = np.stack(xs) - np.array([1.0, 0.0])
    J = sum(dx[k] @ Q @ dx[k] + R * us[k] ** 2 for k in range(12)) + dx[12] @ P @ dx[12]
    np.testing.assert_allclose(gas.cost[0], J, rtol=1e-12)
    # the last window's whole plan is applied
    np.testing.assert_allclose(gas.us[0, -2:], gas.plans[0, -1], atol=0)
    # controls lie on the grid
    levels = (np.asarray(gas.us) + 5.0) / (10.0 / 63)
    np.testing.assert_allclose(levels, np.round(levels), atol=1e-9)


def test_local_stage_is_greedy_one_step_optimal():
    problem = qg.double_integrator_problem()
    local = qg.local_stage(problem, jax.random.key(0), PAPER)
    grid = np.linspace(-5, 5, 2**10)
    A, B = np.array([[1, 0.1], [0, 1]]), np.array([0.005, 0.1])
    Q, P, target = np.diag([2000.0, 50.0]), 1e8 * np.eye(2), np.array([1.0, 0.0])
    x = np.zeros(2)
    hits = 0
    for k in range(12):
        nxt = x[None] @ A.T + grid[:, None] * B
        ell = (x - target) @ Q @ (x - target) + 0.1 * grid**2 + np.einsum(
            "si,ij,sj->s", nxt - target, P, nxt - target)
        hits += abs(ell.min() - ell[np.argmin(np.abs(grid - float(local.us[k, 0])))]) <= 1e-9 * ell.min()
        x = A @ x + B * float(local.us[k, 0])
    assert hits >= 11  # GroverMin finds the one-step optimum (≥ 99.5 % per search)
    np.testing.assert_allclose(local.xs[-1], x, atol=1e-12)


@pytest.mark.parametrize("policy", ["paper", "cold"])
def test_other_policies_run_and_record(policy):
    problem = qg.double_integrator_problem()
    config = qg.QuantGraphConfig(local_bits=10, global_bits=6, control_horizon=2, policy=policy)
    sol = qg.solve(problem, jax.random.key(3), config)
    if policy == "cold":
        assert np.all(np.isinf(np.asarray(sol.thresholds)))
    else:
        th = np.asarray(sol.thresholds)
        assert th[0] == float(sol.local.cost) and np.all(np.diff(th) <= 0)
    assert sol.us.shape == (12, 1)


def test_shifted_incumbent_is_never_worse_than_the_shifted_plan():
    problem = qg.double_integrator_problem()
    sol = qg.solve(problem, jax.random.key(4), PAPER)
    cost, start = np.asarray(sol.window_cost), np.asarray(sol.thresholds)
    assert np.all(cost <= start)


def test_per_window_bits_and_nonlinear_system():
    sys_ = qg.cart_pole()
    cost = qg.QuadraticCost(np.diag([10, 0.001, 1, 0.001]), 0.001, np.diag([100, 10, 1, 1]))
    problem = qg.TrajectoryProblem(sys_, cost + qg.AngleCost(100.0, 1000.0), qg.ControlGrid(-10, 10, 3),
                                   8, np.array([0, np.pi, 0, 0.0]))
    config = qg.QuantGraphConfig(global_bits=(3, 3, 3, 4, 4, 4, 4), control_horizon=2)
    sol = qg.solve(problem, jax.random.key(0), config)
    ex = qg.solve(problem, jax.random.key(0), config, search="exhaustive")
    assert np.asarray(sol.window_optimal).mean() >= 6 / 7
    assert sol.us.shape == (8, 1)
    np.testing.assert_allclose(sol.xs, qg.rollout(sys_, problem.x0, sol.us))
    assert float(ex.cost) == pytest.approx(float(qg.trajectory_cost(problem, ex.xs, ex.us)))


def test_same_key_same_solution_and_batch_equals_single():
    problem = qg.double_integrator_problem(bits=4)
    config = qg.QuantGraphConfig(global_bits=4, control_horizon=2)
    keys = jax.random.split(jax.random.key(8), 3)
    batch = qg.solve_batch(problem, keys, config)
    for i in range(3):
        single = qg.solve(problem, keys[i], config)
        np.testing.assert_array_equal(batch.us[i], single.us)
        np.testing.assert_array_equal(batch.queries[i], single.queries)


def test_sharded_batch_is_identical_to_one_device(tmp_path):
    script = textwrap.dedent("""
        import jax, numpy as np, quantgraph as qg
        assert len(jax.devices()) == 4, jax.devices()
        problem = qg.double_integrator_problem(bits=4)
        config = qg.QuantGraphConfig(global_bits=4, control_horizon=2)
        sol = qg.solve_batch(problem, jax.random.split(jax.random.key(8), 8), config)
        np.save(r"{out}", np.asarray(sol.us))
    """).format(out=tmp_path / "sharded.npy")
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=4", JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, "-c", script], check=True, env=env, timeout=600)
    problem = qg.double_integrator_problem(bits=4)
    config = qg.QuantGraphConfig(global_bits=4, control_horizon=2)
    one = qg.solve_batch(problem, jax.random.split(jax.random.key(8), 8), config)
    np.testing.assert_array_equal(np.load(tmp_path / "sharded.npy"), np.asarray(one.us))


@pytest.mark.parametrize("build,match", [
    (lambda: qg.QuantGraphConfig(policy="greedy"), "policy must be one of"),
    (lambda: qg.QuantGraphConfig(global_bits=0), "global_bits must be >= 1"),
    (lambda: qg.QuantGraphConfig(control_horizon=0), "control_horizon must be >= 1"),
    (lambda: qg.QuantGraphConfig(local_bits=2.0), "local_bits must be an integer"),
    (lambda: qg.solve(qg.double_integrator_problem(), jax.random.key(0),
                      qg.QuantGraphConfig(control_horizon=13)), "control_horizon must be <="),
    (lambda: qg.solve(qg.double_integrator_problem(), jax.random.key(0),
                      qg.QuantGraphConfig(global_bits=(6, 6))), "global_bits has 2 entries"),
    (lambda: qg.solve(qg.double_integrator_problem(), jax.random.key(0),
                      qg.QuantGraphConfig(global_bits=20, control_horizon=3)), "more than the streaming engine's 44"),
    (lambda: qg.local_stage(qg.double_integrator_problem(), jax.random.key(0), qg.QuantGraphConfig()),
     "no local stage"),
    (lambda: qg.solve(qg.double_integrator_problem(), jax.random.key(0), search="random"), "search must be"),
])
def test_bad_solver_input(build, match):
    with pytest.raises((ValueError, TypeError), match=match):
        build()


def test_a_batched_problem_given_to_solve_is_pointed_to_solve_batch():
    """Built under ``jax.vmap`` every leaf leads with the batch axis; before, ``solve`` failed on a
    shape deep inside its checks."""
    problems = jax.tree.map(lambda a: np.stack([a] * 3), qg.double_integrator_problem())  # what vmap builds
    for call in (qg.solve, qg.local_stage):
        with pytest.raises(ValueError, match=r"problem is a batch \(its x0 has shape \(3, 2\).*solve_batch"):
            call(problems, jax.random.key(0), PAPER)


def test_a_closed_loop_expected_to_pass_its_time_budget_is_refused_before_any_work(monkeypatch):
    """Before, only each window's search had a budget: ``--horizon 10000`` ran with no estimate.
    The rate is pinned (no kernel is timed); the paper's loop at T = 12 takes about 0.06 s."""
    from quantgraph.search import budgets
    from quantgraph.solver.config import check_loop_time, loop_work

    monkeypatch.setitem(budgets._RATES, "memory pass", 1e9)
    problem, tiny = qg.double_integrator_problem(), qg.QuantGraphConfig(local_bits=10, time_budget=1e-3)
    seconds = sum(w.seconds() for w in loop_work(problem, tiny))
    assert 0.01 < seconds < 0.1, seconds
    expected = (rf"the closed loop over T=12 steps \(11 windows, a local stage\) is expected to take about "
                rf"{seconds:.3g} s here.*more than QuantGraphConfig.time_budget=0.001 s.*time_budget=None")
    with pytest.raises(ValueError, match="solve: " + expected):
        qg.solve(problem, jax.random.key(0), tiny)
    with pytest.raises(ValueError, match=r"solve_batch: .*for a batch of 4 elements is expected to take about "
                                         rf"{4 * seconds:.3g} s"):
        qg.solve_batch(problem, jax.random.split(jax.random.key(0), 4), tiny)
    long = qg.double_integrator_problem(horizon=10_000)
    check_loop_time(long, PAPER)   # the default budget (an hour) takes it: about 100 s at this rate
    with pytest.raises(ValueError, match=r"T=10000 steps \(9999 windows, a local stage\).*time_budget=60 s"):
        check_loop_time(long, qg.QuantGraphConfig(local_bits=10, time_budget=60))
    assert qg.QuantGraphConfig(time_budget=None) == PAPER.__class__()  # not part of the compiled program
    with pytest.raises(ValueError, match=r"time_budget must be a positive number of seconds or None, got 0"):
        qg.QuantGraphConfig(time_budget=0)


@pytest.mark.parametrize("state,expected", [
    ((0.0, 0.049, 0.0, 0.49), True), ((0.0, 0.051, 0.0, 0.0), False), ((0.0, 0.0, 0.0, -0.51), False),
    ((5.0, 2 * np.pi - 0.04, 9.0, 0.0), True), ((0.0, -2 * np.pi + 0.04, 0.0, 0.3), True),
    ((0.0, np.pi, 0.0, 0.0), False), ((0.0, 4 * np.pi + 0.06, 0.0, 0.0), False),
])
def test_swung_up_is_upright_within_0_05_rad_and_slow_within_0_5_rad_per_s(state, expected):
    from quantgraph.studies.paper import swung_up

    assert bool(swung_up(np.array(state))) is expected


def test_check_false_skips_the_window_check_but_not_the_answer():
    problem = qg.double_integrator_problem(bits=4)
    config = qg.QuantGraphConfig(global_bits=4, control_horizon=2)
    checked = qg.solve(problem, jax.random.key(1), config)
    unchecked = qg.solve(problem, jax.random.key(1), config, check=False)
    np.testing.assert_array_equal(checked.us, unchecked.us)
    assert np.all(np.isnan(np.asarray(unchecked.window_min)))
    assert not np.any(np.asarray(unchecked.window_optimal))
    exhaustive = qg.solve(problem, jax.random.key(1), config, search="exhaustive", check=False)
    np.testing.assert_array_equal(exhaustive.us, qg.solve(problem, jax.random.key(1), config,
                                                          search="exhaustive").us)
    with pytest.raises(TypeError, match="check must be True or False"):
        qg.solve(problem, jax.random.key(1), config, check="yes")
