"""search="anneal" and search="miqp" in the receding-horizon loop (solver.host), and the state box as
MIQP constraints (window.box), against the exhaustive loop and brute force."""

import dataclasses

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
from quantgraph.search.classical import AnnealConfig, MiqpConfig, anneal_table, miqp
from quantgraph.search.results import RESULTS
from quantgraph.window.box import box_constraints

pytest.importorskip("dwave.samplers")
pytest.importorskip("pyscipopt")

CONFIG = qg.QuantGraphConfig(global_bits=3, control_horizon=2)


def _boxed(x0=(0.0, 0.0), horizon=6):
    """The paper's double integrator, 3 bits, with a velocity box that binds (|v| ≤ 0.6)."""
    problem = double_integrator_problem(bits=3, horizon=horizon, x0=x0)
    return dataclasses.replace(problem, state_bounds=(np.array([-10.0, -0.6]), np.array([10.0, 0.6])))


@pytest.mark.parametrize("search", ["anneal", "miqp"])
@pytest.mark.parametrize("reading, terminal", [(dict(), True), (dict(last_stage_terminal_weight=True), False)])
def test_classical_loops_match_the_exhaustive_loop_on_the_paper_double_integrator(search, reading, terminal):
    """The text's windows and the scripts' (the 12th stage carries P; windows charge running costs only)."""
    problem = double_integrator_problem(bits=3, horizon=8, **reading)
    config = dataclasses.replace(CONFIG, window_terminal=terminal)
    exact = qg.solve(problem, jax.random.key(0), config, search="exhaustive")
    got = qg.solve(problem, jax.random.key(0), config, search=search)
    assert bool(np.all(got.window_optimal)), got.window_cost - got.window_min
    if terminal:   # without φ the last window's last input is charged only R u²: ±u tie, either is optimal
        np.testing.assert_array_equal(got.us, exact.us)
        assert float(got.cost) == float(exact.cost)
    else:
        np.testing.assert_array_equal(got.us[:-1], exact.us[:-1])
        np.testing.assert_allclose(np.abs(got.us[-1]), np.abs(exact.us[-1]), rtol=1e-15)   # grid levels ±ulp
    assert np.all(np.asarray(got.status) == RESULTS.successful)
    assert np.all(np.asarray(got.queries) == 0) and got.work.shape == (7,) and np.all(got.seconds > 0)
    if search == "anneal":   # sweeps·n·reads spin updates per window, n = 3 bits · 2 steps
        assert np.all(np.asarray(got.work) == 1000 * 6 * 100)


def test_anneal_loop_is_reproducible_with_a_key_and_changes_with_it():
    problem = double_integrator_problem(bits=3, horizon=6)
    config = dataclasses.replace(CONFIG, anneal=AnnealConfig(reads=2, sweeps=3))   # starved: outcomes vary
    runs = [qg.solve(problem, jax.random.key(k), config, search="anneal") for k in (7, 7, 8, 9, 10)]
    np.testing.assert_array_equal(runs[0].us, runs[1].us)
    assert any(not np.array_equal(runs[0].us, r.us) for r in runs[2:])


def test_box_constraints_are_exactly_the_feasible_strings():
    problem = _boxed(x0=(0.0, 0.4))
    for t, x in ((0, np.array([0.0, 0.4])), (2, np.array([0.3, -0.5]))):
        C, d = box_constraints(problem, x, t, CONFIG.window)
        n = C.shape[1]
        bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
        slack = d - bits @ C.T
        feasible = np.isfinite(np.asarray(qg.window_costs(problem, x, t, 2)))
        clear = np.all(np.abs(slack) > 1e-9, axis=1)   # strings on a bound to rounding: either side may call it
        assert 0 < feasible[clear].sum() < clear.sum()
        np.testing.assert_array_equal(np.all(slack >= 0, axis=1)[clear], feasible[clear])


def test_miqp_loop_honours_the_state_box():
    problem = _boxed()
    exact = qg.solve(problem, jax.random.key(0), CONFIG, search="exhaustive")
    got = qg.solve(problem, jax.random.key(0), CONFIG, search="miqp")
    assert bool(np.all(got.window_optimal)) and bool(got.feasible)
    np.testing.assert_array_equal(got.us, exact.us)
    assert np.max(np.abs(np.asarray(got.xs)[:, 1])) <= 0.6


def test_miqp_reports_a_box_no_string_meets():
    problem = _boxed(x0=(0.0, 0.55))
    x = np.array([0.0, 3.0])   # far outside the box: no plan brings v back within one step
    C, d = box_constraints(problem, x, 0, CONFIG.window)
    qubo = qg.window_qubo(double_integrator_problem(bits=3, horizon=6), x, 0, 2)
    found = miqp(qubo, constraints=(C, d))
    assert found.status == "infeasible" and found.cost == np.inf


def test_anneal_on_rolled_out_windows_of_the_cart_pole_and_miqp_refused():
    problem = cart_pole_problem(horizon=4, bits=2)
    config = qg.QuantGraphConfig(global_bits=2, control_horizon=2)
    got = qg.solve(problem, jax.random.key(1), config, search="anneal")
    exact = qg.solve(problem, jax.random.key(1), config, search="exhaustive")
    assert bool(np.all(got.window_optimal)) and float(got.cost) == float(exact.cost)
    assert np.all(np.asarray(got.work) == 1000 * 4 * 100)   # cost lookups on the table
    with pytest.raises(ValueError, match=r"search='miqp' needs windows that are quadratic programs.*"
                                         r"search='anneal'"):
        qg.solve(problem, jax.random.key(1), config, search="miqp")


def test_miqp_time_limit_is_its_own_status_in_the_loop(monkeypatch):
    from quantgraph.search import classical

    real = classical.miqp
    monkeypatch.setattr(classical, "miqp", lambda *a, **k: real(*a, **k)._replace(status="time-limit"))
    got = qg.solve(double_integrator_problem(bits=3, horizon=4), jax.random.key(0), CONFIG, search="miqp")
    assert np.all(np.asarray(got.status) == RESULTS.time_limit)
    with pytest.raises(qg.search.results.SolveError, match="time_limit"):
        qg.solve(double_integrator_problem(bits=3, horizon=4), jax.random.key(0), CONFIG, search="miqp", throw=True)


def test_miqp_stops_at_its_time_limit_on_a_hard_qubo():
    rng = np.random.default_rng(1)
    Q, q = np.triu(rng.normal(size=(40, 40)), 1), rng.normal(size=40)
    found = miqp(qg.make_qubo(Q, q), time_limit=0.05)
    assert found.status == "time-limit" and found.gap > 0 and np.isfinite(found.cost)


def test_miqp_separates_a_near_tie():
    """Two strings 5e-11 apart on costs near -49 (relative 1e-12): SCIP, solving about an incumbent, finds
    the lower one, as brute force does."""
    rng = np.random.default_rng(1)
    n = 10
    Q = np.triu(rng.integers(-5, 6, (n, n)), 1).astype(float)
    q = rng.integers(-5, 6, n).astype(float)
    costs = np.asarray(qg.all_costs(qg.make_qubo(Q, q)))
    first, second = np.argsort(costs)[:2]
    b1, b2 = ((first >> np.arange(n)) & 1), ((second >> np.arange(n)) & 1)
    j = np.flatnonzero(b1 != b2)[0]
    q[j] += (1 if b1[j] else -1) * (costs[second] - costs[first] + 1e-12 * abs(costs[first]))
    tied = np.asarray(qg.all_costs(qg.make_qubo(Q, q)))
    assert 0 < np.sort(tied)[1] - tied.min() < 1e-10
    assert miqp(qg.make_qubo(Q, q)).index == int(np.argmin(tied))


def test_batch_of_classical_loops_is_each_element_solved_alone():
    problem = double_integrator_problem(bits=3, horizon=5)
    keys = jax.random.split(jax.random.key(3), 2)
    x0 = np.array([[0.0, 0.0], [0.5, -0.2]])
    batch = qg.solve_batch(problem, keys, CONFIG, search="anneal", x0=x0)
    for i in range(2):
        alone = qg.solve(problem.with_initial_state(x0[i]), keys[i], CONFIG, search="anneal")
        np.testing.assert_array_equal(batch.us[i], alone.us)
        np.testing.assert_array_equal(batch.work[i], alone.work)


def test_anneal_table_finds_the_minimum_and_never_ends_in_an_infeasible_string_it_can_leave():
    rng = np.random.default_rng(4)
    costs = rng.normal(size=2**10)
    costs[rng.random(2**10) < 0.3] = np.inf
    found = anneal_table(costs, jax.random.key(0), reads=50, sweeps=200)
    assert found.cost == costs.min() and found.work == 50 * 200 * 10 and found.work_unit == "cost lookups"
    again = anneal_table(costs, jax.random.key(0), reads=50, sweeps=200)
    np.testing.assert_array_equal(found.read_costs, again.read_costs)


@pytest.mark.parametrize("build, error, match", [
    (lambda: AnnealConfig(reads=0), ValueError, "AnnealConfig.reads"),
    (lambda: AnnealConfig(sweeps=-1), ValueError, "AnnealConfig.sweeps"),
    (lambda: AnnealConfig(beta_range=(2.0, 1.0)), ValueError, r"beta_range\[1\]"),
    (lambda: AnnealConfig(beta_schedule="cosine"), ValueError, "beta_schedule must be one of"),
    (lambda: MiqpConfig(time_limit=0), ValueError, "MiqpConfig.time_limit"),
    (lambda: MiqpConfig(gap=-0.1), ValueError, "MiqpConfig.gap"),
    (lambda: qg.QuantGraphConfig(anneal=MiqpConfig()), TypeError, "anneal must be a AnnealConfig"),
    (lambda: anneal_table(np.zeros(6), jax.random.key(0)), ValueError, r"2\*\*n entries"),
    (lambda: miqp(qg.make_qubo(np.zeros((2, 2)), np.zeros(2)), constraints=(np.zeros((1, 3)), np.zeros(1))),
     ValueError, r"shapes \(m, 2\)"),
    (lambda: qg.solve(double_integrator_problem(bits=3, horizon=4), jax.random.key(0), CONFIG, search="neal"),
     ValueError, "search must be one of"),
])
def test_classical_loop_bad_input(build, error, match):
    with pytest.raises(error, match=match):
        build()
