"""Regressions for the round-4 leftovers of issue 27: a trajectory problem whose window costs XLA flushes
to 0, a local stage past its time budget, graph arguments too large to size, and the window QUBO's scan."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.graphs.dag import WeightedDAG, WeightedDigraph
from quantgraph.solver.config import loop_work
from quantgraph.solver.local import check_local_time, local_stage, local_work
from quantgraph.window.qubo import all_costs_traced, window_qubo_traced
from quantgraph.window.spec import Window


# ------------------------------------------------------------------ 1. window costs below the floor
def _scaled_double_integrator(scale: float, weights: float = 1.0) -> qg.TrajectoryProblem:
    """The paper's double integrator with its states and controls in units ``1/scale`` times larger (the
    grid and the target times ``scale``) and its weights times ``weights``."""
    base = qg.double_integrator_problem()
    cost = qg.QuadraticCost(Q=base.cost.Q * weights, R=base.cost.R * weights, P=base.cost.P * weights,
                            x_ref=base.cost.x_ref * scale)
    return qg.TrajectoryProblem(base.system, cost, qg.ControlGrid(-5.0 * scale, 5.0 * scale, base.grid.bits),
                                base.horizon, base.x0)


def test_a_problem_whose_window_costs_would_flush_to_zero_is_refused():
    """Before, the double integrator in units 1e160 times larger built, its window QUBOs were all 0 (XLA:CPU
    flushes their subnormal terms), and ``solve`` returned cost 0.0 with the controls all at u_min."""
    with pytest.raises(ValueError, match=r"its largest product, cost\.P\[0, 0\] = 1e\+08 times 1\.03e-160 and "
                                         r"1\.03e-160 .*, is 1\.05e-312, below 2\*\*-970 .*XLA flushes to 0 on CPU "
                                         r".*Rescale the problem: multiply every cost weight by one factor"):
        _scaled_double_integrator(1e-160)
    tiny_input_weight = qg.QuadraticCost(Q=np.zeros((2, 2)), R=1e-300)   # R alone: 1e-300 · 5² per stage
    with pytest.raises(ValueError, match=r"cost\.R = 1e-300 times 5 and 5 \(the grid's largest \|u\| per input "
                                         r"plus \|u_ref\|\), is 2\.5e-299"):
        qg.TrajectoryProblem(qg.double_integrator(0.1), tiny_input_weight, qg.ControlGrid(-5.0, 5.0, 2), 3,
                             jnp.zeros(2))


def test_problems_whose_costs_stay_above_the_floor_build_and_keep_their_costs():
    """The paper's problems build; weights 1e-160 times smaller on the paper's grid (costs near 1e-152) and
    units 1e140 times larger (costs near 1e-272) keep their window costs, scaled, to rounding; a weight
    below the floor beside normal ones (a hypothesis strategy's 2.2e-308 entry) is accepted."""
    qg.double_integrator_problem(last_stage_terminal_weight=True)
    qg.cart_pole_problem()
    base = qg.double_integrator_problem()
    costs = jax.jit(lambda p: all_costs_traced(window_qubo_traced(p, p.x0, 0, 2)))
    reference = np.asarray(costs(base))
    for problem, factor in ((_scaled_double_integrator(1.0, 1e-160), 1e-160), (_scaled_double_integrator(1e-140), 1e-280)):
        np.testing.assert_allclose(np.asarray(costs(problem)) / factor, reference, rtol=1e-12)
    small_entry = qg.QuadraticCost(Q=np.array([[2.2250738585072014e-308, 0.0], [0.0, 0.0]]), R=0.5)
    qg.TrajectoryProblem(base.system, small_entry, base.grid, 3, base.x0)


# ------------------------------------------------------------------ 2. local_stage's time budget
def test_local_stage_alone_is_refused_past_its_time_budget():
    """Before, ``local_stage`` ran whatever its config's time_budget said (only ``solve`` checked it)."""
    problem = qg.double_integrator_problem(horizon=12)
    config = qg.QuantGraphConfig(local_bits=10, time_budget=1e-4)
    with pytest.raises(ValueError, match=r"local_stage: the local stage over T=12 steps \(12 one-step searches of "
                                         r"10 bits\) is expected to take about .* more than "
                                         r"QuantGraphConfig\.time_budget=0\.0001 s\. .*time_budget=None"):
        local_stage(problem, jax.random.key(0), config)
    check_local_time(problem, dataclasses.replace(config, time_budget=60.0))   # the same stage fits a minute


def test_local_work_is_what_a_solve_counts_for_its_local_stage():
    problem = qg.double_integrator_problem(horizon=12)
    config = qg.QuantGraphConfig(local_bits=8, local_lookahead="next-stage")
    solve = loop_work(problem, config)
    global_only = loop_work(problem, dataclasses.replace(config, local_bits=None, local_lookahead="terminal"))
    assert [w.strings for w in solve[len(global_only):]] == [w.strings for w in local_work(problem, config)]


# ------------------------------------------------------------------ 3. graph arguments too large to size
HUGE = 10**12   # 8 TB as int64: converting it is a MemoryError (or a machine's RAM)
EDGE = ([0], [1], [1.0])


@pytest.mark.parametrize("build, error, match", [
    (lambda: WeightedDAG.from_arrays(range(HUGE), range(1, HUGE + 1), range(HUGE)), ValueError,
     r"WeightedDAG\.from_arrays: from the shapes alone \(no node index read yet\), the graph has 0 nodes and "
     r"1000000000000 edges"),
    (lambda: WeightedDigraph.from_arrays(*EDGE, nodes=range(10**20)), ValueError,
     r"WeightedDigraph\.from_arrays: nodes holds more than 9223372036854775807 \(2\*\*63 - 1\) items"),
    (lambda: WeightedDAG.from_arrays(range(10**20), [1], [1.0]), ValueError, r"from_arrays: tails holds more than"),
    (lambda: WeightedDigraph.from_scipy(np.array([[0.0, 1.0], [0.0, 0.0]]), nodes=range(10**20)), ValueError,
     r"from_scipy: nodes holds more than"),
    (lambda: WeightedDigraph.from_edges([(0, 1, 1.0)], nodes=range(10**20)), ValueError,
     r"from_edges: nodes holds more than"),
    (lambda: WeightedDigraph.from_arrays(*EDGE, nodes=np.asarray(5)), TypeError,
     r"nodes must be a sequence of node names, got ndarray array\(5\)"),
    (lambda: WeightedDigraph.from_edges([(0, 1, 1.0)], nodes=np.asarray(5)), TypeError,
     r"from_edges: nodes must be an iterable, got ndarray array\(5\)"),
])
def test_graph_arguments_are_sized_before_they_are_converted(build, error, match):
    """Before: a MemoryError converting range(10**12), Python's OverflowError from len(range(10**20)) and
    'len() of unsized object' for a 0-d array, each raised before any size check."""
    with pytest.raises(error, match=match):
        build()


# ------------------------------------------------------------------ 4. the window QUBO's scan
def _random_lti_problem(seed: int, horizon: int = 9) -> qg.TrajectoryProblem:
    rng = np.random.default_rng(seed)
    cost = qg.QuadraticCost(Q=rng.normal(size=(horizon, 3, 3)), R=rng.normal(size=(2, 2)) + 3 * np.eye(2),
                            P=rng.normal(size=(3, 3)), x_ref=rng.normal(size=(horizon + 1, 3)),
                            u_ref=rng.normal(size=(horizon, 2)))
    return qg.TrajectoryProblem(qg.LinearSystem(rng.normal(size=(3, 3)), rng.normal(size=(3, 2))), cost,
                                qg.ControlGrid(-1.0, 1.5, 1), horizon, rng.normal(size=3))


def _every_window(problem, window):
    """Q, q, c of the window at every start (and one past each end), ``t`` traced as in the closed loop."""
    ts = jnp.arange(-1, problem.horizon + 1)
    build = jax.jit(jax.vmap(lambda t: window_qubo_traced(problem, problem.x0, t, window)))
    return [np.asarray(part) for part in build(ts)]


@pytest.mark.parametrize("problem, window", [
    (qg.double_integrator_problem(bits=2), Window(2, 3, True)),
    (qg.double_integrator_problem(bits=2), Window(2, 5, False)),
    (qg.double_integrator_problem(bits=2), Window(1, None, True)),
    (_random_lti_problem(0), Window(2, 4, True)),
    (_random_lti_problem(1), Window(3, 3, False)),
    (_random_lti_problem(2), Window(2, 20, True)),
], ids=["paper-Np3", "paper-Np5-no-terminal", "paper-no-Np", "lti-Np4", "lti-Np3-no-terminal", "lti-Np-past-T"])
def test_the_window_qubo_scans_its_longest_span_and_keeps_every_bit(problem, window, monkeypatch):
    """Before, every window scanned all T steps (a closed loop O(T²) with a prediction horizon); now
    ``Window.longest(T)``, and the steps it leaves out were no-ops: Q, q and c are the full scan's bit for bit."""
    scans = [e for e in jax.make_jaxpr(lambda t: window_qubo_traced(problem, problem.x0, t, window))(0).eqns
             if e.primitive.name == "scan"]
    assert [e.params["length"] for e in scans] == [window.longest(problem.horizon)]
    short = _every_window(problem, window)
    monkeypatch.setattr(Window, "longest", lambda self, horizon, first_start=0: horizon - first_start)
    full = _every_window(problem, window)   # the scan over all T steps, as before
    for a, b in zip(short, full):
        np.testing.assert_array_equal(a.view(np.uint64), b.view(np.uint64))
