"""Reliability: no silently wrong answer, no lost or doubled result, a clear error for bad input.

One test (or one parametrized family) per finding of the hostile-input review (issue 10).
"""

import json
from pathlib import Path
import os
import subprocess
import sys
import textwrap
import threading

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import quantgraph as qg
from quantgraph import cli
from quantgraph import studies
from quantgraph.studies import sweeps
from quantgraph._io import append_line, json_text, write_text_atomic
from quantgraph.solver.batch import _solve_batch, batch_bytes
from quantgraph.solver.config import MAX_CHUNK
from conftest import numpy_window_costs

KEY = jax.random.key(0)
T, N_C, M = 4, 2, 2


def _lti_problem(Q, R, P, x_ref=None, u_ref=None, bounds=None, horizon=T, bits=M):
    system = qg.LinearSystem(np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]]))
    cost = qg.QuadraticCost(Q, R, P, x_ref, u_ref)
    return qg.TrajectoryProblem(system, cost, qg.ControlGrid(-2.0, 2.0, bits), horizon, np.array([0.3, -0.2]),
                                state_bounds=bounds)


# ------------------------------------------------------------------ silently wrong
# no subnormals: quantgraph refuses weights XLA:CPU would flush to 0 (tests/test_hostile_round4.py)
matrix = st.lists(st.floats(-3, 3, allow_nan=False, allow_subnormal=False), min_size=4, max_size=4).map(lambda v: np.reshape(v, (2, 2)))


@settings(max_examples=25, deadline=None)
@given(Q=matrix, P=matrix, r=st.floats(0.01, 3), u_ref=st.floats(-1, 1, allow_subnormal=False),
       x_ref=st.floats(-1, 1, allow_subnormal=False))
def test_asymmetric_weights_give_the_same_costs_by_qubo_rollout_and_numpy(Q, P, r, u_ref, x_ref):
    """``xᵀWx`` sees only the symmetric part of ``W``: QUBO, rollout and numpy (raw ``W``) agree."""
    problem = _lti_problem(Q, r, P, np.full(2, x_ref), np.array([u_ref]))
    x, t = np.array([0.5, -0.4]), 1
    qubo_costs = np.asarray(qg.all_costs(qg.window_qubo(problem, x, t, N_C)))
    rollout_costs = np.asarray(qg.window_costs(problem, x, t, N_C))
    A, B = np.asarray(problem.system.A), np.asarray(problem.system.B)
    brute = numpy_window_costs(A, B, [Q] * T, [np.array([[r]])] * T, P, np.full((T + 1, 2), x_ref),
                               np.full((T, 1), u_ref), x, t, T, N_C, M, np.array([-2.0]), np.array([2.0]))
    scale = np.max(np.abs(brute)) + 1.0
    np.testing.assert_allclose(qubo_costs, brute, rtol=1e-9, atol=1e-9 * scale)
    np.testing.assert_allclose(rollout_costs, brute, rtol=1e-9, atol=1e-9 * scale)


def test_asymmetric_weights_an_unreached_state_box_does_not_change_the_loop():
    """Without a box the solver searches the QUBO, with one the rollouts: same loop, all windows optimal."""
    Q, R, P = np.array([[1.0, 4.0], [-3.0, 0.5]]), np.array([[0.3]]), np.array([[2.0, -5.0], [1.0, 3.0]])
    u_ref = np.array([0.7])
    config = qg.QuantGraphConfig(global_bits=M, control_horizon=N_C, policy="cold")
    free = qg.solve(_lti_problem(Q, R, P, u_ref=u_ref), KEY, config, search="exhaustive")
    boxed = qg.solve(_lti_problem(Q, R, P, u_ref=u_ref, bounds=(-1e6 * np.ones(2), 1e6 * np.ones(2))), KEY,
                     config, search="exhaustive")
    np.testing.assert_array_equal(np.asarray(free.us), np.asarray(boxed.us))
    np.testing.assert_allclose(float(free.cost), float(boxed.cost), rtol=1e-12)
    gas = qg.solve(_lti_problem(Q, R, P, u_ref=u_ref), KEY, config)
    assert np.all(np.asarray(gas.window_cost) >= np.asarray(gas.window_min) - 1e-9)
    np.testing.assert_allclose(np.asarray(qg.QuadraticCost(Q, R, P).Q), 0.5 * (Q + Q.T))


def test_weights_made_asymmetric_inside_a_pytree_still_agree():
    """``jax.tree.map`` rebuilds a cost without ``__post_init__``: the QUBO symmetrises again."""
    problem = _lti_problem(np.eye(2), 0.5, 10 * np.eye(2))
    skew = jax.tree.map(lambda a: a + jnp.triu(jnp.full_like(a, 3.0), 1) if a.shape == (2, 2) else a, problem)
    x = np.array([0.4, -0.1])
    np.testing.assert_allclose(np.asarray(qg.all_costs(qg.window_qubo(skew, x, 0, N_C))),
                               np.asarray(qg.window_costs(skew, x, 0, N_C)), rtol=1e-10)


COMPLEX = [
    ("A", lambda z: qg.LinearSystem(np.eye(2) * z, np.ones((2, 1)))),
    ("B", lambda z: qg.LinearSystem(np.eye(2), jnp.ones((2, 1)) * z)),
    ("x0", lambda z: _lti_problem(np.eye(2), 1.0, np.eye(2)).__class__(
        qg.double_integrator(0.1), qg.QuadraticCost(np.eye(2), 1.0), qg.ControlGrid(-1, 1, 2), 3,
        np.array([1.0, 0.0]) * z)),
    ("state_bounds lower", lambda z: _lti_problem(np.eye(2), 1.0, np.eye(2), bounds=(-np.ones(2) * z, np.ones(2)))),
    ("Q", lambda z: qg.QuadraticCost(np.eye(2) * z, 1.0)),
    ("u_min", lambda z: qg.ControlGrid(np.array([-1.0]) * z, 1.0, 2)),
    ("costs", lambda z: qg.grover_min(jnp.arange(8.0) * z, KEY)),
    ("costs", lambda z: qg.outcome_probabilities(np.arange(8.0) * z, 3.0, 1)),
    ("Q", lambda z: qg.make_qubo(np.eye(2) * z, np.ones(2))),
    ("bits", lambda z: qg.evaluate(qg.make_qubo(np.eye(2), np.ones(2)), np.array([1, 0]) * z)),
    ("costs", lambda z: qg.statevector(jnp.arange(4.0) * z, 1.5, 1)),
    ("threshold", lambda z: qg.statevector(jnp.arange(4.0), 1.5 * z, 1)),
    ("xs", lambda z: qg.trajectory_cost(_lti_problem(np.eye(2), 1.0, np.eye(2)), jnp.zeros((5, 2)) * z,
                                        jnp.zeros((4, 1)))),
    ("the weight of edge 0->1", lambda z: qg.WeightedDAG.from_edges([(0, 1, 5 * z), (1, 2, 1.0)])),
]


@pytest.mark.parametrize("name, build", COMPLEX, ids=[f"{n}-{i}" for i, (n, _) in enumerate(COMPLEX)])
@pytest.mark.parametrize("z", [np.complex128(1 + 0j), jnp.complex64(1 + 1j)], ids=["numpy", "jnp"])
def test_complex_inputs_are_refused_not_truncated(name, build, z):
    with pytest.raises(TypeError, match=f"{name} must be (a )?(real|number)"):
        build(z)


def test_marked_probability_refuses_complex_counts():
    with pytest.raises(TypeError, match="real counts"):
        qg.marked_probability(1 + 2j, 4, 1)


@pytest.mark.parametrize("dtype", [jnp.int32, np.int8, bool, jnp.float16, "bfloat16", "complex128", object, "f4x"])
def test_all_costs_refuses_types_that_cannot_hold_the_costs(dtype):
    qubo = qg.make_qubo(np.array([[0.0, 1e5], [1e5, 0.0]]), np.array([0.5, -0.25]), 1e9)
    with pytest.raises(TypeError, match="dtype must be float64 or float32"):
        qg.all_costs(qubo, dtype=dtype)
    with pytest.warns(RuntimeWarning, match="float32 may tie them"):  # 1e9 ± 0.5 all round to 1e9
        assert qg.all_costs(qubo, dtype=np.float32).dtype == jnp.float32


CONCURRENT = textwrap.dedent("""
    import sys, time
    from quantgraph.studies.sweeps import run_sweep, SweepBusy
    grid = [{"a": a, "seed": s} for a in (1, 2) for s in range(6)]
    def slow(config, seeds):
        time.sleep(0.2)
        return [{"value": config["a"] * 1000 + s} for s in seeds]
    try:
        run_sweep("toy", grid, slow, sys.argv[1], batch=2, progress=False)
    except SweepBusy as err:
        print(err)
        sys.exit(3)
""")


def test_two_sweeps_into_one_folder_never_record_a_cell_twice(tmp_path):
    procs = [subprocess.Popen([sys.executable, "-c", CONCURRENT, str(tmp_path)], stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [(p.wait(timeout=120), p.stdout.read()) for p in procs]
    codes = sorted(code for code, _ in outs)
    assert codes == [0, 3], outs  # one ran the sweep, the other stopped at once
    assert "being written by another sweep" in next(out for code, out in outs if code == 3)
    lines = [json.loads(line) for line in (tmp_path / "toy.jsonl").read_text().splitlines()]
    assert len(lines) == 12 and len({sweeps.cell_key(r["cell"]) for r in lines}) == 12
    # the lock is released: the finished sweep runs again with nothing to do
    rows = sweeps.run_sweep("toy", [{"a": a, "seed": s} for a in (1, 2) for s in range(6)],
                            lambda c, s: pytest.fail("nothing is left to run"), tmp_path, progress=False)
    assert len(rows) == 12


def test_concurrent_atomic_writers_leave_one_whole_version(tmp_path):
    path = tmp_path / "summary.json"
    errors = []

    def writer(i):
        try:
            for _ in range(30):
                write_text_atomic(path, json.dumps({"writer": i, "pad": "x" * 200_000}))
        except Exception as err:  # noqa: BLE001 - any failure is the finding
            errors.append(err)

    threads = [threading.Thread(target=writer, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert json.loads(path.read_text())["writer"] in range(4)
    assert [p.name for p in tmp_path.iterdir()] == ["summary.json"]  # no temporary left behind


@pytest.mark.parametrize("kwargs, error, match", [
    (dict(rotations=-1), ValueError, "rotations must be >= 0"),
    (dict(rotations=1.5), TypeError, "rotations must be an integer"),
    (dict(rotations=True), TypeError, "rotations must be an integer"),
    (dict(fidelity=1.2), ValueError, "fidelity must be a finite number > 0 and <= 1"),
    (dict(fidelity=-0.5), ValueError, "fidelity must be a finite number > 0 and <= 1"),
    (dict(fidelity=float("nan")), ValueError, "fidelity must be a finite number"),
    (dict(engine="tabulated"), ValueError, "engine must be one of"),
    (dict(threshold=float("nan")), ValueError, "threshold must not be NaN"),
    (dict(threshold="2"), TypeError, "threshold must be a real number"),
    (dict(rotations=2**70), ValueError, "rotations must be >= 0 and <= "),
    (dict(costs=None), TypeError, "costs must be a real array"),
])
def test_outcome_probabilities_refuses_values_that_are_no_distribution(kwargs, error, match):
    args = dict(costs=np.arange(16.0), threshold=5.0, rotations=2)
    with pytest.raises(error, match=match):
        qg.outcome_probabilities(**{**args, **kwargs})


def test_outcome_probabilities_and_grover_min_work_under_jit_and_take_0d_arrays():
    costs = jnp.arange(16.0)
    eager = np.asarray(qg.outcome_probabilities(costs, 5.0, 3, fidelity=0.9))
    np.testing.assert_allclose(np.asarray(jax.jit(lambda r: qg.outcome_probabilities(costs, 5.0, r, fidelity=0.9))(3)),
                               eager, atol=1e-15)
    np.testing.assert_allclose(np.asarray(qg.outcome_probabilities(costs, 5.0, np.array(3), fidelity=jnp.array(0.9))),
                               eager, atol=1e-15)
    assert int(jax.jit(lambda k: qg.grover_min(costs, k).index)(KEY)) == int(qg.grover_min(costs, KEY).index)


@pytest.mark.parametrize("fidelity", [1.0, 0.9, 0.3])
def test_outcome_probabilities_engines_agree_on_accepted_values(fidelity):
    for r in (0, 1, 3):
        a = np.asarray(qg.outcome_probabilities(np.arange(16.0), 5.0, r, "analytic", fidelity))
        s = np.asarray(qg.outcome_probabilities(np.arange(16.0), 5.0, r, "statevector", fidelity))
        assert np.all(a >= 0) and abs(a.sum() - 1) < 1e-12
        np.testing.assert_allclose(a, s, atol=1e-12)


# ------------------------------------------------------------------ tracebacks where a clear error belongs
def _fail_if_called(*args, **kwargs):
    raise AssertionError("the work ran before the output folder was checked")


@pytest.mark.parametrize("argv", [["run", "double-integrator", "--seeds", "1"], ["demo", "--seeds", "1"],
                                  ["study", "noise", "--quick"]])
@pytest.mark.parametrize("where", ["file", "under-a-file", "read-only", "proc"])
def test_an_unwritable_out_exits_2_before_any_work(tmp_path, monkeypatch, capsys, argv, where):
    from quantgraph.studies import paper
    from quantgraph import studies

    if where == "read-only" and os.geteuid() == 0:
        pytest.skip("root writes into read-only folders")
    monkeypatch.setattr(paper, "run_double_integrator", _fail_if_called)
    monkeypatch.setattr(studies, "run_study", _fail_if_called)
    target = tmp_path / "taken"
    target.write_text("a file")
    out = {"file": target, "under-a-file": target / "sub", "read-only": tmp_path / "ro" / "out",
           "proc": Path("/proc/quantgraph-out")}[where]
    if where == "read-only":
        (tmp_path / "ro").mkdir()
        (tmp_path / "ro").chmod(0o555)
    try:
        assert cli.main([*argv, "--out", str(out)]) == 2
    finally:
        (tmp_path / "ro").exists() and (tmp_path / "ro").chmod(0o755)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out {out}" in err


@pytest.mark.parametrize("value", ["inf", "nan", "abc", "-5", "0", "1e400"])
def test_a_bad_memory_limit_names_the_variable(monkeypatch, capsys, value):
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", value)
    with pytest.raises(ValueError, match="QUANTGRAPH_MAX_BYTES must be a positive, finite number"):
        qg.all_costs(qg.make_qubo(np.zeros((2, 2)), np.ones(2)))
    assert cli.main(["run", "double-integrator", "--seeds", "1"]) == 2
    assert "QUANTGRAPH_MAX_BYTES" in capsys.readouterr().err


def test_a_batch_too_large_for_memory_runs_in_chunks_with_the_same_results(monkeypatch):
    problem = _lti_problem(np.eye(2), 0.1, 10 * np.eye(2))
    config = qg.QuantGraphConfig(local_bits=3, global_bits=M, control_horizon=N_C)
    keys = jax.random.split(KEY, 7)
    whole = qg.solve_batch(problem, keys, config)
    limit = batch_bytes(problem, config, 2) + 1  # fits two keys, not three
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(limit))
    chunked = qg.solve_batch(problem, keys, config)
    for a, b in zip(jax.tree.leaves(whole), jax.tree.leaves(chunked)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(batch_bytes(problem, config, 1) - 1))
    with pytest.raises(ValueError, match=r"one key needs \d+ bytes, more than the limit of \d+ bytes"):
        qg.solve_batch(problem, keys, config)
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    as_list = qg.solve_batch(problem, list(keys), config)   # the same compiled batch as ``whole``
    np.testing.assert_array_equal(np.asarray(as_list.us), np.asarray(whole.us))


@pytest.mark.parametrize("build", ["double-integrator", "cart-pole"])
def test_the_batch_memory_estimate_bounds_xla_s_own_analysis(build):
    """``batch_bytes`` ≥ XLA's temporaries and outputs of the compiled batch (QUBO and rollout paths)."""
    from quantgraph.model.examples import cart_pole_problem, double_integrator_problem

    if build == "double-integrator":
        problem, config = double_integrator_problem(), qg.QuantGraphConfig(local_bits=10, global_bits=6)
    else:
        problem, config = cart_pole_problem(), qg.QuantGraphConfig(global_bits=6)
    n_keys = 64
    compiled = _solve_batch.lower(problem, jax.random.split(KEY, n_keys), config, "gas", True).compile()
    analysis = compiled.memory_analysis()
    used = analysis.temp_size_in_bytes + analysis.output_size_in_bytes
    assert used <= batch_bytes(problem, config, n_keys) <= 4 * used
    assert MAX_CHUNK >= n_keys


def test_gas_rounds_are_bounded_whatever_the_schedule():
    config = qg.GasConfig(growth=1.01, patience=1e4)
    assert config.round_limit(2**30) == qg.search.gas.MAX_ROUNDS
    assert qg.GasConfig(growth=np.float32(1.01), patience=np.array(2.0)).patience == 2.0
    with pytest.raises(TypeError, match="patience must be a number"):
        qg.GasConfig(patience=True)
    with pytest.raises(TypeError, match="max_rounds must be an integer"):
        qg.GasConfig(max_rounds=True)
    assert qg.GasConfig(patience=np.float32(2.0), growth=np.float64(1.5), max_rounds=np.int64(50)).max_rounds == 50


def _function_problem(stage, terminal=lambda x: jnp.sum(x**2)):
    return qg.TrajectoryProblem(qg.double_integrator(0.1), qg.FunctionCost(stage, terminal),
                                qg.ControlGrid(-1.0, 1.0, 2), 3, np.array([1.0, 0.0]))


@pytest.mark.parametrize("stage, error, match", [
    (lambda x, u, k: x, ValueError, r"stage_fn must return a scalar, got an array of shape \(2,\)"),
    (lambda x, u, k: jnp.sum(x) * 1j, TypeError, "stage_fn must return a real number, got dtype complex"),
    (lambda x, u, k: None, TypeError, "stage_fn must return a real scalar, got None"),
])
def test_a_function_cost_of_the_wrong_shape_or_type_is_named(stage, error, match):
    with pytest.raises(error, match=match):
        qg.solve(_function_problem(stage), KEY, qg.QuantGraphConfig(global_bits=2, control_horizon=1))


def test_a_cost_that_is_nan_everywhere_is_never_reported_optimal():
    sol = qg.solve(_function_problem(lambda x, u, k: jnp.nan * jnp.sum(x)), KEY,
                   qg.QuantGraphConfig(global_bits=2, control_horizon=1))
    assert not np.any(np.asarray(sol.window_optimal))
    assert np.all(np.isinf(np.asarray(sol.window_min)))


def test_plan_cost_takes_lists_and_names_bad_plans_and_batch_sizes():
    problem = _lti_problem(np.eye(2), 0.1, np.eye(2))
    x = np.array([0.1, 0.2])
    as_array = float(qg.plan_cost(problem, jnp.asarray(x), 0, jnp.array([[0.5], [-0.5]])))
    assert float(qg.plan_cost(problem, [0.1, 0.2], 0, [[0.5], [-0.5]])) == as_array
    with pytest.raises(ValueError, match=r"plan must have shape \(N_c, 1\)"):
        qg.plan_cost(problem, x, 0, [[0.5, 1.0]])
    with pytest.raises(ValueError, match="plan must have 2 dimensions"):
        qg.plan_cost(problem, x, 0, [0.5, 1.0])
    with pytest.raises(ValueError, match="batch_size must be >= 1"):
        qg.window_costs(problem, x, 0, N_C, batch_size=-5)


def _record(result, seed=0):
    return json.dumps({"cell": {"a": 1, "seed": seed}, "result": result}) + "\n"


FIELDS = {"value": "number", "count": "int", "tags?": "text"}


def _fields(cell):
    cell["a"]  # a study reads its cell's entries, as the precision study reads cell["search"]
    return FIELDS


@pytest.mark.parametrize("text, message", [
    (_record({"value": 1.0, "count": 2}) + _record({}, 1), "line 2: its result has no field 'value'"),
    (json.dumps({"cell": {"seed": 0}, "result": {}}) + "\n", "line 1: its cell does not belong to this sweep"),
    (_record({"value": "abc", "count": 2}), "line 1: its result's field 'value' must be of kind 'number'"),
    (_record({"value": 1.0, "count": 2.5}), "line 1: its result's field 'count' must be of kind 'int'"),
    (_record({"value": 1.0, "count": True}), "line 1: its result's field 'count' must be of kind 'int'"),
    (_record({"value": 1.0, "count": 1, "tags": 3}), "line 1: its result's field 'tags' must be of kind 'text'"),
])
def test_sweep_records_are_checked_against_the_study_s_fields_by_line(tmp_path, text, message):
    path = tmp_path / "toy.jsonl"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        sweeps.run_sweep("toy", [{"a": 1, "seed": s} for s in range(3)], lambda c, s: [], tmp_path,
                         progress=False, fields=_fields)
    assert path.read_text() == text


def test_an_evaluate_result_without_the_fields_is_refused_before_it_is_written(tmp_path):
    with pytest.raises(RuntimeError, match="does not fit the study: its result has no field 'count'"):
        sweeps.run_sweep("toy", [{"a": 1, "seed": 0}], lambda c, s: [{"value": 1.0}], tmp_path, progress=False,
                         fields=lambda cell: FIELDS)
    assert (tmp_path / "toy.jsonl").read_text() == ""


@pytest.mark.parametrize("name", sorted(studies.STUDIES))
def test_every_study_declares_fields_its_quick_grid_can_check(name):
    study = studies.STUDIES[name]
    for cell in study.grid(True):
        fields = study.fields(cell)
        assert fields and all(kind in sweeps.KINDS for kind in fields.values())


def test_a_cut_off_last_line_is_set_aside_and_its_cell_redone(tmp_path):
    path = tmp_path / "toy.jsonl"
    whole = _record({"value": 1.0, "count": 1})
    cut = _record({"value": 2.0, "count": 2}, 1)[:-9]
    path.write_text(whole + cut)
    with pytest.raises(ValueError, match="line 2: it is cut off"):  # the reader alone reports it
        sweeps.read_results(path)
    calls = []

    def evaluate(config, seeds):
        calls.extend(seeds)
        return [{"value": float(s), "count": s} for s in seeds]

    with pytest.warns(UserWarning, match="line 2 was cut off mid-write .* set aside in .*cut-off-line-2"):
        rows = sweeps.run_sweep("toy", [{"a": 1, "seed": s} for s in range(2)], evaluate, tmp_path,
                                progress=False, fields=lambda cell: FIELDS)
    assert calls == [1] and [r["count"] for _, r in rows] == [1, 1]
    assert (tmp_path / "toy.jsonl.cut-off-line-2").read_text() == cut
    assert len(path.read_text().splitlines()) == 2 and path.read_text().endswith("\n")


def test_a_line_cut_inside_a_character_is_set_aside_byte_for_byte(tmp_path):
    """Records are ASCII (``json.dumps``), but a foreign or damaged tail is kept exactly as it was."""
    path = tmp_path / "toy.jsonl"
    cut = '{"cell": {"a": 1, "seed": 0}, "note": "θ'.encode()[:-1]  # the cut splits the two-byte "θ"
    path.write_bytes(cut)
    with pytest.warns(UserWarning, match="line 1 was cut off"):
        sweeps.run_sweep("toy", [{"a": 1, "seed": 0}], lambda c, s: [{"value": 0.0, "count": 0}], tmp_path,
                         progress=False, fields=_fields)
    assert (tmp_path / "toy.jsonl.cut-off-line-1").read_bytes() == cut


def test_a_full_disk_mid_append_leaves_whole_lines_and_the_sweep_resumes(tmp_path, monkeypatch):
    path = tmp_path / "toy.jsonl"
    append_line(path, json.dumps({"cell": {"a": 1, "seed": 0}, "result": {"value": 0}}))
    real_write = os.write

    def half_then_full(fd, data):
        real_write(fd, data[: len(data) // 2])
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "write", half_then_full)
    with pytest.raises(OSError, match="No space left"):
        sweeps.run_sweep("toy", [{"a": 1, "seed": s} for s in range(3)],
                         lambda c, seeds: [{"value": s} for s in seeds], tmp_path, progress=False)
    monkeypatch.setattr(os, "write", real_write)
    assert path.read_text().count("\n") == 1 and path.read_text().endswith("\n")
    rows = sweeps.run_sweep("toy", [{"a": 1, "seed": s} for s in range(3)],
                            lambda c, seeds: [{"value": s} for s in seeds], tmp_path, progress=False)
    assert [r["value"] for _, r in rows] == [0, 1, 2]


# ------------------------------------------------------------------ clearer messages
BAD_KEYS = [3, 2.0, [0, 1], np.zeros(3, np.uint32), np.zeros(2, np.float32), None]


@pytest.mark.parametrize("key", BAD_KEYS, ids=["int", "float", "list", "uint32[3]", "float32[2]", "None"])
def test_bad_prng_keys_get_one_clear_message(key):
    problem = _lti_problem(np.eye(2), 0.1, np.eye(2))
    config = qg.QuantGraphConfig(global_bits=M, control_horizon=N_C)
    with pytest.raises(TypeError, match=r"key must be jax.random.key\(seed\)"):
        qg.solve(problem, key, config)
    with pytest.raises(TypeError, match=r"key must be jax.random.key\(seed\)"):
        qg.grover_min(jnp.arange(8.0), key)
    with pytest.raises(TypeError, match=r"keys must be a batch of PRNG keys"):
        qg.solve_batch(problem, key, config)
    with pytest.raises(TypeError, match=r"key must be jax.random.key\(seed\)"):
        qg.solve_graph(qg.paper_static_graph(), "a", "h", key)
    with pytest.raises(TypeError, match=r"key must be jax.random.key\(seed\)"):
        qg.local_stage(problem, key, qg.QuantGraphConfig(local_bits=2, global_bits=M, control_horizon=N_C))


def test_a_traced_non_key_is_named_too():
    problem = _lti_problem(np.eye(2), 0.1, np.eye(2))
    config = qg.QuantGraphConfig(global_bits=M, control_horizon=N_C)
    with pytest.raises(TypeError, match=r"key must be jax.random.key\(seed\), got a traced array of dtype int"):
        jax.jit(lambda k: qg.solve(problem, k, config).cost)(0)


def test_legacy_uint32_keys_still_work():
    problem = _lti_problem(np.eye(2), 0.1, np.eye(2))
    config = qg.QuantGraphConfig(global_bits=M, control_horizon=N_C)
    assert np.isfinite(float(qg.solve(problem, jax.random.PRNGKey(0), config).cost))


@pytest.mark.parametrize("build, name", [
    (lambda: qg.LinearSystem(None, np.ones((2, 1))), "A"),
    (lambda: qg.QuadraticCost(np.eye(2), None), "R"),
    (lambda: qg.TrajectoryProblem(qg.double_integrator(0.1), qg.QuadraticCost(np.eye(2), 1.0),
                                  qg.ControlGrid(-1, 1, 2), 3, None), "x0"),
    (lambda: qg.ControlGrid(None, 1.0, 2), "u_min"),
    (lambda: qg.trajectory_cost(_lti_problem(np.eye(2), 1.0, np.eye(2)), None, None), "xs"),
    (lambda: qg.statevector(None, 1.0, 1), "costs"),
])
def test_none_for_a_required_array_says_it_is_required(build, name):
    with pytest.raises(TypeError, match=f"{name} (is required|must be a real array, got None)"):
        build()


def test_a_control_grid_whose_step_overflows_or_underflows_is_refused():
    with pytest.raises(ValueError, match="u_max - u_min must be a finite number"):
        qg.ControlGrid(-1e308, 1e308, 4)
    with pytest.raises(ValueError, match="too narrow for 2147483648 distinct levels"):
        qg.ControlGrid(0.0, 1e-320, 31)


def test_strings_are_not_numbers():
    with pytest.raises(TypeError, match="the weight of edge 0->1 must be real"):
        qg.WeightedDAG.from_edges([(0, 1, "3.5"), (1, 2, 1.0)])


def test_atomic_writes_keep_the_usual_file_mode(tmp_path):
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "new.json", "{}")
    finally:
        os.umask(old)
    assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o644
    (tmp_path / "new.json").chmod(0o640)
    write_text_atomic(tmp_path / "new.json", "[]")
    assert (tmp_path / "new.json").stat().st_mode & 0o777 == 0o640


def test_numpy_integers_are_indices_and_bools_are_not():
    assert qg.AngleCost(1.0, 1.0, index=np.int64(1)).index == 1
    assert isinstance(qg.AngleCost(1.0, 1.0, index=np.int64(1)).index, int)
    with pytest.raises(TypeError, match="index must be an integer"):
        qg.AngleCost(1.0, 1.0, index=True)
    with pytest.raises(ValueError, match="index must be >= 0"):
        qg.AngleCost(1.0, 1.0, index=-1)


def test_a_graph_too_large_for_memory_gets_graph_advice(monkeypatch):
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "1000")
    with pytest.raises(ValueError, match="fewer steps from source to target") as info:  # 2^7 strings
        qg.solve_graph(qg.paper_static_graph(), "a", "h", KEY, encoding="per-step")
    assert "control horizon" not in str(info.value)
    assert qg.solve_graph(qg.paper_static_graph(), "a", "h", KEY).cost == 18   # compact: 2^3 strings fit
    with pytest.raises(ValueError, match="Use a smaller table of costs"):
        qg.grover_min(jnp.arange(1024.0), KEY)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "100")
    with pytest.raises(ValueError, match="too many source→target paths for one window"):
        qg.solve_graph(qg.paper_static_graph(), "a", "h", KEY)


def test_json_output_is_strict(monkeypatch, capsys):


    assert json_text({"a": float("nan"), "b": [np.float64("inf"), 1.5], "c": np.arange(2)}) == \
        '{"a": null, "b": [null, 1.5], "c": [0, 1]}'
    monkeypatch.setattr(studies, "run_study", lambda *a, **k: {"conclusion": "-", "figure": "-", "x": float("nan")})
    assert cli.main(["study", "noise", "--quick", "--json"]) == 0
    out = capsys.readouterr().out

    def strict(token):
        raise AssertionError(f"{token} is not JSON")

    assert json.loads(out, parse_constant=strict) == {"conclusion": "-", "figure": "-", "x": None}
