"""Result codes: every window's search outcome reaches ``Solution`` and ``quantgraph run --json``."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph import cli
from quantgraph.search.results import RESULTS, SolveError

KEY = jax.random.key(0)


def _problem():
    return qg.double_integrator_problem(bits=3, horizon=5)


def test_a_window_out_of_budget_is_visible_and_throw_raises():
    config = qg.QuantGraphConfig(global_bits=3, control_horizon=2, gas=qg.GasConfig(max_queries=2))
    sol = qg.solve(_problem(), KEY, config)
    assert np.all(np.asarray(sol.status) == RESULTS.budget_spent)
    with pytest.raises(SolveError, match="budget_spent: the query budget ran out") as info:
        qg.solve(_problem(), KEY, config, throw=True)
    assert info.value.result is RESULTS.budget_spent
    with pytest.raises(SolveError, match="of key 0"):
        qg.solve_batch(_problem(), jax.random.split(KEY, 2), config, throw=True)


def test_a_spent_budget_is_the_rule_under_stop_budget_and_defaults_succeed():
    budget = qg.QuantGraphConfig(global_bits=3, control_horizon=2, gas=qg.GasConfig(stop="budget", max_queries=50))
    sol = qg.solve(_problem(), KEY, budget, throw=True)
    assert np.all(np.asarray(sol.status) == RESULTS.budget_spent)
    default = qg.solve_batch(_problem(), jax.random.split(KEY, 3), qg.QuantGraphConfig(global_bits=3), throw=True)
    assert np.all(np.asarray(default.status) == RESULTS.successful)
    exhaustive = qg.solve(_problem(), KEY, qg.QuantGraphConfig(global_bits=3), search="exhaustive")
    assert np.all(np.asarray(exhaustive.status) == RESULTS.successful)


def test_a_window_without_a_finite_string_is_infeasible():
    problem = qg.TrajectoryProblem(qg.double_integrator(0.1),
                                   qg.FunctionCost(lambda x, u, k: jnp.nan * x[0], lambda x: jnp.sum(x**2)),
                                   qg.ControlGrid(-1.0, 1.0, 2), 3, np.array([1.0, 0.0]))
    config = qg.QuantGraphConfig(global_bits=2, control_horizon=1)
    assert np.all(np.asarray(qg.solve(problem, KEY, config).status) == RESULTS.infeasible)
    with pytest.raises(SolveError, match="infeasible: every string of the window costs"):
        qg.solve(problem, KEY, config, throw=True)


def test_run_json_counts_windows_whose_search_ran_out_of_budget(capsys):
    assert cli.main(["run", "double-integrator", "--seeds", "2", "--max-queries", "20", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["window_status"] == {"budget_spent": 22} and summary["failed_windows"] == 22
    assert summary["per_seed"][0]["window_status"] == {"budget_spent": 11}


def test_the_baselines_speak_the_same_vocabulary():
    from quantgraph.references.dp import TooManyStates, dynamic_programming

    with pytest.raises(TooManyStates) as info:
        dynamic_programming(qg.cart_pole_problem(horizon=6, bits=4), max_expansions=100)
    assert isinstance(info.value, SolveError) and info.value.result is RESULTS.too_many_states
    assert all(code.message for code in RESULTS)
    with pytest.raises(TypeError, match="throw must be True or False"):
        qg.solve(_problem(), KEY, qg.QuantGraphConfig(global_bits=3), throw="yes")
