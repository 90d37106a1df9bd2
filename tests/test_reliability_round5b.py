"""Regressions of the fifth hostile round (issue 27, confirmation pass), part b: QUBO magnitudes,
integer cost tables, index/bits conversions, dt overflow, and the checks of search and model inputs."""

from fractions import Fraction

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.model.examples import cart_pole_problem, double_integrator_problem
from quantgraph.search.results import RESULTS

KEY = jax.random.key(0)
FAST = qg.GasConfig(max_queries=60)


# --- A1: QUBO coefficients whose costs overflow float64 -------------------------------------------

OVERFLOWING = ([[-0.56e308, 0.99e308, 0.74e308], [0.0, -1.2e308, 0.86e308], [0.0, 0.0, -1.63e308]],
               [0.0, 0.0, 1.61e308])


@pytest.mark.parametrize("Q, q, c", [
    (*OVERFLOWING, 0.0),                                # the reproducer: all_costs held NaN, grover_min index 1
    ([[1e308, 0.0], [0.0, 1e308]], [0.0, 0.0], 0.0),    # two finite costs add to +inf
    ([[0.0]], [6e299], 5e299),                          # the bound itself (1e300), as the LP reader's
])
def test_make_qubo_refuses_coefficients_whose_costs_could_overflow(Q, q, c):
    with pytest.raises(ValueError, match=r"make_qubo: the coefficients' magnitudes \|c\| \+ Σ\|q\| \+ Σ\|Q\| sum "
                                         r"to .*; a string's cost could overflow \(the sum must stay below 1e\+300\)"):
        qg.make_qubo(Q, q, c)


def test_grover_min_and_all_costs_refuse_an_overflowing_qubo_built_without_make_qubo():
    raw = qg.Qubo(jnp.asarray(OVERFLOWING[0]), jnp.asarray(OVERFLOWING[1]), jnp.asarray(0.0))
    for call in (lambda: qg.all_costs(raw), lambda: qg.grover_min(raw, KEY)):
        with pytest.raises(ValueError, match="could overflow"):
            call()


def test_a_qubo_just_below_the_bound_gives_exact_finite_costs():
    qubo = qg.make_qubo([[0.0, 2e299], [0.0, -3e299]], [4e299, 0.0], 0.0)   # |.| sum 9e299 < 1e300
    costs = np.asarray(qg.all_costs(qubo))
    np.testing.assert_array_equal(costs, [0.0, 4e299, -3e299, 4e299 + 2e299 - 3e299])
    assert int(qg.grover_min(qubo, KEY).index) == 2


def test_a_nan_table_is_flagged_by_grover_min():
    """A JAX table is not read back for NaN (no sync): NaN strings are never marked and the status says so."""
    res = qg.grover_min(jnp.array([3.0, jnp.nan, 1.0, 2.0]), KEY, config=FAST)
    assert int(res.status) == int(RESULTS.nan_costs)
    with pytest.raises(ValueError, match="costs must not contain NaN"):
        qg.grover_min(np.array([3.0, np.nan, 1.0, 2.0]), KEY)


# --- A2: integer costs and thresholds that float64 cannot hold exactly -----------------------------

@pytest.mark.parametrize("costs, first", [
    (np.array([2**53 + 1, 2**53, 2**53 + 2, 2**53 + 3]), r"costs\[0\] is the integer 9007199254740993"),
    ([2**53, 2**53 + 1, 2**53 + 2, 2**53 + 4], r"costs\[1\] is the integer 9007199254740993"),
    (jnp.array([2**62 + 1, 0, 1, 2], dtype=jnp.int64), r"costs\[0\] is the integer 4611686018427387905"),
    (np.array([5, 2**64 - 1, 0, 1], dtype=np.uint64), r"costs\[1\] is the integer 18446744073709551615"),
    ([2**70 + 1, 1, 2, 3], r"costs\[0\] is the integer 1180591620717411303425"),   # past int64: an object list
    ([0.5, 2**53 + 1, 2.0, 3.0], r"costs\[1\] is the integer 9007199254740993"),    # numpy would round it
])
def test_integer_costs_that_float64_cannot_hold_exactly_are_refused(costs, first):
    with pytest.raises(ValueError, match=first + r", which a float64 cannot hold exactly"):
        qg.grover_min(costs, KEY)


def test_integer_costs_that_float64_holds_exactly_keep_their_argmin():
    assert int(qg.grover_min(np.array([2**53, 2**53 - 1, 2**53 - 2, 2**53 - 3]), KEY).index) == 3
    assert int(qg.grover_min([2**70, 1, 2, 3], KEY).index) == 1   # 2**70 is a float64: no rounding
    assert int(qg.grover_min(np.array([2**70, 5, 2, 3], dtype=object), KEY).index) == 2


def test_an_integer_threshold_that_float64_cannot_hold_exactly_is_refused():
    with pytest.raises(ValueError, match=r"threshold is the integer 9007199254740993, which a float64 cannot"):
        qg.grover_min(np.arange(4.0), KEY, threshold=2**53 + 1)
    with pytest.raises(ValueError, match=r"threshold is the integer 9007199254740993"):
        qg.outcome_probabilities(np.arange(4.0), np.int64(2**53 + 1), 1)
    assert float(qg.grover_min(np.arange(4.0), KEY, threshold=2**53).cost) == 0.0


# --- A3: index <-> bits on bad concrete input ------------------------------------------------------

@pytest.mark.parametrize("bits, error, match", [
    ([1] * 64, ValueError, r"1 <= n <= 62 .*got shape \(64,\)"),
    ([1] * 63, ValueError, r"1 <= n <= 62"),
    ([2, 0, 1], ValueError, "bits must be 0/1 values, got .*the entry 2 is neither 0 nor 1"),
    ([-1, 0], ValueError, "the entry -1 is neither"),
    ([0.5, 1.0], ValueError, "the entry 0.5 is neither"),
    (["1", "0"], TypeError, "bits must be 0/1 values"),
    (1, ValueError, r"shape \(\.\.\., n\)"),
])
def test_index_from_bits_refuses_bad_concrete_bits(bits, error, match):
    with pytest.raises(error, match=match):
        qg.index_from_bits(bits)


@pytest.mark.parametrize("index, n_bits, error, match", [
    (20, 4, ValueError, r"index must be integers in \[0, 2\*\*4\) = \[0, 16\) .*the entry 20 is outside"),
    (-1, 4, ValueError, "the entry -1 is outside"),
    (2.7, 4, TypeError, "the entry 2.7 is no integer"),
    (np.array([1, 16]), 4, ValueError, "the entry 16 is outside"),
    (True, 4, TypeError, "index must be integers"),
    ("3", 4, TypeError, "index must be integers"),
    (3, 63, ValueError, "n_bits must be >= 0 and <= 62"),
    (3, -1, ValueError, "n_bits must be >= 0"),
])
def test_bits_from_index_refuses_bad_concrete_indices(index, n_bits, error, match):
    with pytest.raises(error, match=match):
        qg.bits_from_index(index, n_bits)


def test_index_and_bits_still_round_trip_and_stay_jittable():
    np.testing.assert_array_equal(qg.bits_from_index(5.0, 4), [1, 0, 1, 0])    # a float of integer value
    assert int(qg.index_from_bits([True, False, True])) == 5
    assert int(qg.index_from_bits([1] * 62)) == 2**62 - 1
    index = jnp.arange(16)
    np.testing.assert_array_equal(jax.jit(lambda s: qg.index_from_bits(qg.bits_from_index(s, 4)))(index), index)
    # traced values are not checked (as elsewhere): 20 wraps to 4 under jit
    np.testing.assert_array_equal(jax.jit(lambda s: qg.bits_from_index(s, 4))(20), [0, 0, 1, 0])


def test_grid_levels_and_indices_are_checked_like_bits():
    grid = qg.ControlGrid(-1.0, 1.0, 2)
    with pytest.raises(ValueError, match=r"index must be integers in \[0, 2\*\*4\)"):
        grid.controls_from_index(16, 2)
    with pytest.raises(ValueError, match=r"(?s)levels must be integers in \[0, 2\*\*2\) .*the entry 4 is outside"):
        grid.index_from_levels(np.array([[4], [0]]))
    assert int(grid.index_from_levels(grid.levels_from_index(13, 2))) == 13


# --- B1: dt whose dt² term overflows -------------------------------------------------------------

@pytest.mark.parametrize("build", [
    lambda: qg.double_integrator(1e155),
    lambda: qg.cart_pole(1e200),
    lambda: cart_pole_problem(dt=1e200),
    lambda: double_integrator_problem(dt=1e200),
])
def test_a_dt_whose_square_overflows_is_a_value_error_naming_dt(build):
    with pytest.raises(ValueError, match=r"dt = 1e\+\d+ makes .*dt².* overflow float64 .*use a smaller dt"):
        build()


def test_the_largest_dt_allowed_still_builds():
    assert np.isfinite(np.asarray(qg.double_integrator(1.3e154).B)).all()   # dt**2 is formed first


# --- C1, C2: grover_min's threshold and costs -------------------------------------------------------

def test_a_gas_config_passed_as_the_threshold_says_pass_it_as_config():
    with pytest.raises(TypeError, match=r"threshold must be a real number, got a GasConfig.*config=GasConfig"):
        qg.grover_min(np.arange(4.0), KEY, qg.GasConfig())


@pytest.mark.parametrize("threshold", [object(), True, np.bool_(False), [1.0, "a"], None, 1 + 0j])
def test_thresholds_that_are_no_real_number_are_refused(threshold):
    with pytest.raises(TypeError, match="threshold must be a real number"):
        qg.grover_min(np.arange(4.0), KEY, threshold=threshold)


@pytest.mark.parametrize("costs, match", [
    (np.array(["a", "b", "c", "d"]), "costs must be real numbers .*got strings"),
    (["1", "2", "3", "4"], "costs must be real numbers .*got strings"),
    (np.array([1.0, "x", 2.0, 3.0], dtype=object), r"costs\[1\] must be a real number .*got 'x' \(str\)"),
    (np.array([1.0, True, 2.0, 3.0], dtype=object), r"costs\[1\] must be a real number .*not a bool"),
    (np.array([1.0, None, 2.0, 3.0], dtype=object), r"costs\[1\] must be a real number"),
    (b"abcd", "costs must be a real array"),
])
def test_costs_that_are_no_real_numbers_are_refused_naming_costs(costs, match):
    with pytest.raises(TypeError, match=match):
        qg.grover_min(costs, KEY)


def test_object_and_fraction_costs_of_real_numbers_are_read():
    costs = np.array([Fraction(3, 2), 1, 0.5, 2], dtype=object)
    assert int(qg.grover_min(costs, KEY).index) == 2


# --- C3: strings and bools as numbers in make_qubo and ControlGrid ----------------------------------

@pytest.mark.parametrize("args, match", [
    (([["1"]], [1.0]), "Q must be real numbers .*got strings"),
    ((np.array([[True]]), [1.0]), "Q must be real numbers, got booleans"),
    (([[1.0]], "1"), "q must be a real number or array, got the string"),
    (([[1.0]], [True]), "q must be real numbers, got booleans"),
    (([[1.0]], [1.0], "3"), "c must be a real number or array, got the string '3'"),
    (([[1.0]], [1.0], True), "c must be real numbers, got booleans"),
    (([[1.0]], [1.0], np.array(["2"], dtype=object)[0]), "c must be a real number or array, got the string"),
    ((np.array([[1.0, "2"], [0.0, 0.0]], dtype=object), [0.0, 0.0]), r"Q\[0, 1\] must be a real number"),
])
def test_make_qubo_refuses_strings_and_bools(args, match):
    with pytest.raises(TypeError, match=match):
        qg.make_qubo(*args)


def test_make_qubo_keeps_ints_floats_fractions_and_object_arrays_of_numbers():
    qubo = qg.make_qubo(np.array([[1, Fraction(1, 2)], [0, 0]], dtype=object), [1, 2.5], Fraction(1, 4))
    np.testing.assert_array_equal(np.asarray(qubo.Q), [[1.0, 0.5], [0.0, 0.0]])
    assert float(qubo.c) == 0.25


@pytest.mark.parametrize("u_min, u_max, match", [
    ("-1", 1.0, "u_min must be a real number or array, got the string"),
    (False, True, "u_min must be real numbers, got booleans"),
    (-1.0, [True, 2.0], r"u_max\[0\] must be a real number .*not a bool.*got True \(bool\)$"),
    (-1.0, np.array(["1"]), "u_max must be real numbers .*got strings"),
])
def test_control_grid_refuses_strings_and_bools_as_bounds(u_min, u_max, match):
    with pytest.raises(TypeError, match=match):
        qg.ControlGrid(u_min, u_max, 3)


def test_a_control_grid_with_traced_bool_bounds_is_refused():
    with pytest.raises(TypeError, match="u_min must be real"):
        jax.jit(lambda lo: qg.ControlGrid(lo, 1.0, 3).u_min)(jnp.array([False]))


# --- C4: the paper problems' x0, target and terminal ------------------------------------------------

@pytest.mark.parametrize("build, error, match", [
    (lambda: double_integrator_problem(x0=("a", 0)), TypeError, "x0 must be real numbers .*got strings"),
    (lambda: double_integrator_problem(target=("a", 0)), TypeError, "target must be real numbers"),
    (lambda: double_integrator_problem(x0=(1j, 0)), TypeError, "x0 must be real, got a complex"),
    (lambda: double_integrator_problem(target=(1.0, 0.0, 0.0)), ValueError, r"target must have shape \(2,\)"),
    (lambda: double_integrator_problem(last_stage_terminal_weight="yes"), TypeError,
     "last_stage_terminal_weight must be True or False"),
    (lambda: cart_pole_problem(x0=("a", 0, 0, 0)), TypeError, "x0 must be real numbers"),
    (lambda: cart_pole_problem(terminal=("a", 1, 1, 1)), TypeError, "terminal must be real numbers"),
    (lambda: cart_pole_problem(terminal=(1.0, 1.0)), ValueError, r"terminal must have shape \(4,\)"),
    (lambda: cart_pole_problem(horizon=0), ValueError, "horizon must be >= 1"),
    (lambda: cart_pole_problem(state_box="no"), TypeError, "state_box must be True or False"),
])
def test_the_paper_problems_name_their_bad_arguments(build, error, match):
    with pytest.raises(error, match=match):
        build()


def test_the_paper_problems_still_build_and_solve():
    problem = double_integrator_problem()
    sol = qg.solve(problem, KEY, qg.QuantGraphConfig(control_horizon=2, local_bits=None))
    assert np.isfinite(float(sol.cost))
    assert cart_pole_problem().horizon == 60 and cart_pole_problem(model="rod").x0.shape == (4,)


# --- C5: from_continuous whose matrix exponential overflows -----------------------------------------

@pytest.mark.parametrize("Ac, Bc, dt", [
    ([[1000.0, 0.0], [0.0, 0.0]], [[0.0], [1.0]], 10.0),
    ([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 1e200),
])
def test_from_continuous_says_its_hold_overflows(Ac, Bc, dt):
    with pytest.raises(ValueError, match=r"from_continuous: the zero-order hold exp\(\[\[Ac, Bc\], \[0, 0\]\]·dt\) "
                                         r"overflows float64 .*Use a smaller dt, or rescale time"):
        qg.LinearSystem.from_continuous(Ac, Bc, dt)


@pytest.mark.parametrize("build, match", [
    (lambda: qg.LinearSystem([["1"]], [[1.0]]), "A must be real numbers .*got strings"),
    (lambda: qg.LinearSystem([[1.0]], [[True]]), "B must be real numbers, got booleans"),
    (lambda: qg.cart_pole(dt="0.05"), "dt must be a real number or array, got the string"),
    (lambda: qg.cart_pole(pole_mass=True), "pole_mass must be real numbers, got booleans"),
    (lambda: qg.double_integrator(True), "dt must be real numbers, got booleans"),
    (lambda: qg.rollout(qg.double_integrator(), ("0", 0), [[1.0]]), "x0 must be real numbers"),
])
def test_systems_refuse_strings_and_bools_as_numbers(build, match):
    with pytest.raises(TypeError, match=match):
        build()


# --- C6, C7: durr_hoyer_bound and marked_probability ------------------------------------------------

@pytest.mark.parametrize("n, error, match", [
    (0, ValueError, r"durr_hoyer_bound: n_total must be >= 1, got 0"),
    (-1, ValueError, r"n_total must be >= 1, got -1"),
    ("16", TypeError, r"durr_hoyer_bound: n_total must be an integer, got '16'"),
    (True, TypeError, "n_total must be an integer"),
])
def test_durr_hoyer_bound_names_its_argument_and_range(n, error, match):
    with pytest.raises(error, match=match):
        qg.durr_hoyer_bound(n)


@pytest.mark.parametrize("args, match", [
    ((5, 4, 1), r"marked \(the count t of marked strings\) must lie in \[0, total\] = \[0, 4\], got 5"),
    ((-1, 4, 1), r"must lie in \[0, total\] = \[0, 4\], got -1"),
    ((np.array([1, 2, 9]), 8, 1), r"got 9"),
    ((np.nan, 4, 1), r"got nan"),
    ((0, 0, 1), r"total \(the number of strings N\) must be >= 1, got 0"),
])
def test_marked_probability_refuses_counts_outside_their_range(args, match):
    with pytest.raises(ValueError, match=match):
        qg.marked_probability(*args)


def test_marked_probability_is_unchanged_in_range_and_under_jit():
    assert float(qg.marked_probability(1, 4, 1)) == pytest.approx(np.sin(3 * np.arcsin(0.5)) ** 2)
    assert float(qg.marked_probability(4, 4, 0)) == pytest.approx(1.0)
    jitted = jax.jit(qg.marked_probability)(jnp.int64(1), 4, jnp.int64(1))
    assert float(jitted) == pytest.approx(float(qg.marked_probability(1, 4, 1)))


# --- C8: consistent_closure's bound ---------------------------------------------------------------

GRAPH = qg.WeightedDigraph.from_edges([("s", "a", 1.0), ("a", "t", 1.0), ("s", "t", 3.0)])


@pytest.mark.parametrize("bound, error, match", [
    ([np.nan, 1.0, 0.0], ValueError, r"bound must be >= 0 \(or \+inf\) at every node; bound\[0\] is nan"),
    ([-1.0, 1.0, 0.0], ValueError, r"bound\[0\] is -1.0"),
    ([-np.inf, 1.0, 0.0], ValueError, r"bound\[0\] is -inf"),
    ([2 + 1j, 1.0, 0.0], TypeError, "bound must be real, got a complex"),
    ([2.0, 1.0], ValueError, r"bound must hold one value per node, shape \(3,\), got shape \(2,\)"),
    ([2.0, 1.0, 0.0, 0.0], ValueError, r"shape \(3,\), got shape \(4,\)"),
    (["a", 1.0, 0.0], TypeError, "bound must be real numbers .*got strings"),
    ([True, False, False], TypeError, "bound must be real numbers, got booleans"),
    (lambda name: 0.0, TypeError, "bound must be an array of 3 numbers"),
    (2.0, ValueError, r"shape \(3,\), got shape \(\)"),
])
def test_consistent_closure_checks_its_bound(bound, error, match):
    with pytest.raises(error, match=match):
        qg.consistent_closure(GRAPH, bound)


def test_consistent_closure_still_lowers_a_bound_and_keeps_inf():
    np.testing.assert_array_equal(qg.consistent_closure(GRAPH, [5.0, 1.0, 0.0]), [2.0, 1.0, 0.0])
    np.testing.assert_array_equal(qg.consistent_closure(GRAPH, [np.inf, np.inf, 0.0]), [2.0, 1.0, 0.0])
    np.testing.assert_array_equal(qg.consistent_closure(GRAPH, np.array([Fraction(1, 2), 1, 0], dtype=object)),
                                  [0.5, 1.0, 0.0])
    with pytest.raises(TypeError, match="needs a WeightedDigraph"):
        qg.consistent_closure("graph", [0.0])


@pytest.mark.parametrize("build, match", [
    (lambda: qg.QuadraticCost(Q=[["1", "0"], ["0", "1"]], R=[[1.0]]), r"Q must be real numbers .*strings"),
    (lambda: qg.QuadraticCost(Q=np.eye(2, dtype=bool), R=[[1.0]]), r"Q must be real numbers, got booleans"),
    (lambda: qg.TrajectoryProblem(qg.double_integrator(0.1), qg.QuadraticCost(np.eye(2), [[1.0]]),
                                  qg.ControlGrid(-1.0, 1.0, 2), 4, np.array(["1", "0"])), r"x0 must be real numbers"),
    (lambda: qg.TrajectoryProblem(qg.double_integrator(0.1), qg.QuadraticCost(np.eye(2), [[1.0]]),
                                  qg.ControlGrid(-1.0, 1.0, 2), 4, (True, False)), r"x0 must be real numbers, got booleans"),
    (lambda: qg.TrajectoryProblem(qg.double_integrator(0.1), qg.QuadraticCost(np.eye(2), [[1.0]]),
                                  qg.ControlGrid(-1.0, 1.0, 2), 4, (0.0, 0.0), state_bounds=(["-1", "-1"], [1, 1])),
     r"state_bounds lower must be real numbers"),
])
def test_costs_and_problems_refuse_strings_and_bools_as_numbers(build, match):
    """The hostile review's C3 on costs and problems: '1' was read as 1.0 and True as 1.0."""
    with pytest.raises(TypeError, match=match):
        build()
