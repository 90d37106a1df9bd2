"""Regressions for the sixth hostile review (issue 27): the classical searches' constraints, tables and
statuses, and the checks of the box and noise inputs."""

import dataclasses

import jax
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
from quantgraph.search.classical import AnnealConfig, anneal_table, miqp
from quantgraph.search.results import RESULTS
from quantgraph.window.box import box_constraints

pytest.importorskip("pyscipopt")
pytest.importorskip("dwave.samplers")


def _boxed(x0=(0.0, 0.0), upper_v=0.6, horizon=4):
    problem = double_integrator_problem(bits=3, horizon=horizon, x0=x0)
    return dataclasses.replace(problem, state_bounds=(np.array([-10.0, -10.0]), np.array([10.0, upper_v])))


def test_a_string_exactly_on_a_state_bound_is_judged_by_the_window_table():
    """The affine rows put the velocity 0.15714285714285714 inside the box, the rollout one ulp outside:
    the MIQP answered it and the window was reported infeasible (status 3) though its minimum was finite."""
    problem = _boxed(x0=(-0.698950339157645, -0.2), upper_v=0.15714285714285714)
    config = qg.QuantGraphConfig(control_horizon=2)
    got = qg.solve(problem, jax.random.key(0), config, search="miqp")
    exact = qg.solve(problem, jax.random.key(0), config, search="exhaustive")
    assert np.all(np.asarray(got.status) == RESULTS.successful) and bool(got.feasible)
    assert float(got.cost) == float(exact.cost)


def test_constraint_rows_are_scaled_so_tiny_coefficients_are_held_exactly():
    """SCIP's absolute tolerance 1e-9 let 2e-12 ≤ 1e-12 pass: both bits set, cost -2, the row broken."""
    found = miqp(qg.make_qubo(np.zeros((2, 2)), [-1.0, -1.0]), 10, 0, ([[1e-12, 1e-12]], [1e-12]))
    assert found.cost == -1.0 and int(found.bits.sum()) == 1


def test_huge_constraint_rows_are_scaled_not_an_scip_input_error():
    found = miqp(qg.make_qubo(np.zeros((2, 2)), [-1.0, -1.0]), 10, 0, ([[1e300, 1e300]], [1e300]))
    assert found.status == "optimal" and found.cost == -1.0


def test_make_qubo_refuses_integers_float64_rounds():
    with pytest.raises(ValueError, match=r"Q\[0, 0\] is the integer 18014398509481986.*exactly"):
        qg.make_qubo([[2**54 + 2, -1], [0, 0]], [-2**54, -1])


def test_anneal_table_enters_and_keeps_a_minus_infinite_cost():
    found = anneal_table(np.array([0.0, -np.inf, 1.0, 2.0]), jax.random.key(0))
    assert found.index == 1 and found.cost == -np.inf


@pytest.mark.parametrize("call, error, match", [
    (lambda: box_constraints(_boxed(), np.zeros(3), 0, 2), ValueError, r"x must have shape \(2,\)"),
    (lambda: box_constraints(_boxed(), np.array([np.nan, 0.0]), 0, 2), ValueError, "finite"),
    (lambda: box_constraints(_boxed(), np.zeros(2), -1, 2), ValueError, r"t must be in \[0, T - control_horizon\]"),
    (lambda: box_constraints(_boxed(), np.zeros(2), 1.7, 2), TypeError, "t must be an integer"),
    (lambda: box_constraints(cart_pole_problem(horizon=4, bits=2), np.zeros(4), 0, 2), ValueError,
     "needs a linear system"),
])
def test_box_constraints_check_their_inputs(call, error, match):
    with pytest.raises(error, match=match):
        call()


def test_classical_searches_refuse_to_be_traced():
    problem, config = double_integrator_problem(bits=3, horizon=4), qg.QuantGraphConfig()
    with pytest.raises(TypeError, match="calls its solver on the host window by window"):
        jax.jit(lambda k: qg.solve(problem, k, config, search="miqp").cost)(jax.random.key(0))
    from quantgraph.solver.receding import solve_traced

    with pytest.raises(ValueError, match="cannot run traced"):
        solve_traced(problem, jax.random.key(0), config, search="anneal")


def test_a_starved_annealer_is_a_failed_search_not_an_infeasible_window():
    """It said "every string of the window costs +inf" of a window whose minimum was finite."""
    problem = dataclasses.replace(double_integrator_problem(bits=3, horizon=6),
                                  state_bounds=(np.array([-10.0, -0.3]), np.array([10.0, 0.3])))
    config = qg.QuantGraphConfig(control_horizon=2, anneal=AnnealConfig(reads=1, sweeps=1))
    missed = []
    for seed in range(8):
        sol = qg.solve(problem, jax.random.key(seed), config, search="anneal")
        for status, cost, least in zip(np.asarray(sol.status), np.asarray(sol.window_cost), np.asarray(sol.window_min)):
            if not np.isfinite(cost) and np.isfinite(least):
                missed.append(int(status))
    assert missed and set(missed) == {int(RESULTS.search_failed)}


@pytest.mark.parametrize("noise", [[["1", "0"], ["0", "1"]], np.eye(2, dtype=bool)])
def test_noise_covariances_of_strings_or_bools_are_refused(noise):
    problem = double_integrator_problem(bits=3, horizon=4)
    with pytest.raises(TypeError, match="process_noise"):
        qg.solve(problem, jax.random.key(0), qg.QuantGraphConfig(), process_noise=noise)


def test_work_to_target_refuses_a_table_of_another_window():
    """An 8-entry table scored a 64-entry window's reads: success 1.0, silently."""
    from quantgraph.search.classical import anneal_work_to_target

    found = anneal_table(np.arange(64.0), jax.random.key(0), reads=10, sweeps=10)
    with pytest.raises(ValueError, match="the window has 3 bits but result's strings have 6"):
        anneal_work_to_target(np.arange(8.0), found)


def test_evaluate_holds_a_raw_qubo_to_the_magnitude_bound():
    raw = qg.Qubo(np.array([[0.0, 1e308], [0.0, 0.0]]), np.array([1e308, 1e308]), np.float64(0.0))
    with pytest.raises(ValueError, match="evaluate"):
        qg.evaluate(raw, np.array([1, 1]))


def test_a_batched_plant_is_refused_with_its_shapes():
    problem = double_integrator_problem(bits=3, horizon=4)
    plants = jax.vmap(qg.double_integrator)(np.array([0.1, 0.2]))
    with pytest.raises(ValueError, match=r"plant must be one system, not a batch \(its A has shape \(2, 2, 2\)"):
        qg.solve_batch(problem, jax.random.split(jax.random.key(0), 2), qg.QuantGraphConfig(), plant=plants)
