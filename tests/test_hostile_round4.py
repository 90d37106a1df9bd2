"""Regressions for the fourth hostile review: values XLA flushes to 0, non-finite closed loops, budgets, bools."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.interop import parse_lp


def _lp(objective: str) -> str:
    return f"Minimize\n obj: {objective}\nBinary\n x y\nEnd"


@pytest.mark.parametrize("build, match", [
    # normal coefficients whose sum is subnormal: all_costs gave [0, 0] (truth [0, -1e-310])
    (lambda: qg.make_qubo([[-3e-308]], [2.99e-308]), r"Q has a tiny entry -3e-308 at index \(0, 0\).*2\*\*-970"),
    (lambda: qg.make_qubo([[0.0]], [1.0], 1e-300), r"c has a tiny entry 1e-300 .*rescale"),
    (lambda: parse_lp(_lp("2.99e-308 x + [ -6e-308 x ^ 2 ] / 2 + y")), r"the coefficient of x is 2.99e-308, tiny"),
    (lambda: parse_lp(_lp("1e-400 x + y")), r"column 7: the coefficient '1e-400' is nonzero but rounds to 0"),
])
def test_coefficients_whose_sums_could_be_subnormal_are_refused(build, match):
    with pytest.raises(ValueError, match=match):
        build()


def test_coefficients_from_two_to_the_minus_970_keep_their_costs_exact():
    small = 2.0**-970
    costs = np.asarray(qg.all_costs(qg.make_qubo([[0.0, -small], [0.0, 0.0]], [small, small])))
    np.testing.assert_array_equal(costs, [0.0, small, small, small])   # -small + 2 small: exact, normal
    assert parse_lp(_lp("0.0e-400 x + y")).qubo.q.tolist() == [0.0, 1.0]   # a written zero stays 0


@qg.system
class _NanStep:
    n_states = 2
    n_inputs = 1

    def step(self, x, u, ops=None):
        return x * jnp.nan


def _problem(system=None, grid=None):
    base = qg.double_integrator_problem(bits=1, horizon=2)
    return qg.TrajectoryProblem(system or base.system, base.cost, grid or base.grid, 2, base.x0)


@pytest.mark.parametrize("problem", [lambda: _problem(system=_NanStep()),
                                     lambda: _problem(grid=qg.ControlGrid(-1e200, 1e200, 1))])
def test_a_nan_or_overflowing_closed_loop_is_not_feasible(problem):
    """Without state_bounds, feasible was True for a NaN trajectory and for costs overflowing to inf."""
    sol = qg.solve(problem(), jax.random.key(0), qg.QuantGraphConfig(global_bits=1, control_horizon=1),
                   search="exhaustive")   # the cheapest compile: the fix is in the closed loop, after any search
    assert not np.isfinite(float(sol.cost)) or not np.all(np.isfinite(np.asarray(sol.xs)))
    assert not bool(sol.feasible)


def test_infinite_time_budget_is_refused_as_not_finite():
    with pytest.raises(ValueError, match=r"or None, got inf: the number must be finite \(None is no limit\)"):
        qg.QuantGraphConfig(time_budget=float("inf"))
    assert qg.QuantGraphConfig(time_budget=None).time_budget is None


def test_a_bool_cost_table_is_refused():
    with pytest.raises(TypeError, match="costs must be real numbers, got a bool array"):
        qg.grover_min(np.array([True, False]), jax.random.key(0))


@pytest.mark.parametrize("build, match", [
    (lambda: qg.double_integrator(1e-160), r"dt = 1e-160 makes B\[0, 0\] = dt²/2 = 5e-321"),
    (lambda: qg.double_integrator(1e-170), r"dt = 1e-170 makes B\[0, 0\] = dt²/2 = 0.0"),
    (lambda: qg.cart_pole(1e-160), r"dt = 1e-160 makes the step's dt² terms"),
    (lambda: qg.LinearSystem.from_continuous([[0.0, 1e-200], [0.0, 0.0]], [[0.0], [1.0]], 1e-120),
     r"dt = 1e-120 makes a nonzero entry of \[Ac, Bc\]·dt fall below"),
])
def test_a_dt_whose_matrix_entries_underflow_is_refused(build, match):
    with pytest.raises(ValueError, match=match):
        build()
