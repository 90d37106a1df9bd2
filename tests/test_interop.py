"""qiskit-optimization and LP files: every round trip checked string by string against the other
library's own evaluation of the objective, and every refusal with its reason."""

import itertools
import json
import subprocess
import sys
import warnings

import numpy as np
import pytest

from quantgraph.interop import LpError, from_quadratic_program, parse_lp, read_lp, to_quadratic_program
from quantgraph.window.qubo import all_costs, make_qubo

qo = pytest.importorskip("qiskit_optimization")


def _strings(n):
    return [[(i >> b) & 1 for b in range(n)] for i in range(2**n)]


def _random_qubo(rng, n, integer):
    if integer:
        Q = rng.integers(-5, 6, (n, n)) * (rng.random((n, n)) < 0.6)
        return make_qubo(Q.astype(float), rng.integers(-5, 6, n).astype(float), float(rng.integers(-3, 4)))
    return make_qubo(rng.normal(size=(n, n)), rng.normal(size=n), rng.normal())


def _lp_text(program):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)   # export_as_lp_string: docplex writes it
        return program.export_as_lp_string()


@pytest.mark.parametrize("integer", [True, False])
def test_quadratic_program_round_trip_equals_every_string(integer):
    rng = np.random.default_rng(int(integer))
    for n in range(1, 9):
        qubo = _random_qubo(rng, n, integer)
        costs = np.asarray(all_costs(qubo))
        names = [f"v_{i}" for i in range(n)]
        program = to_quadratic_program(qubo, names=names)
        assert [v.name for v in program.variables] == names
        assert all(v.vartype.name == "BINARY" for v in program.variables)
        np.testing.assert_allclose([program.objective.evaluate(x) for x in _strings(n)], costs, atol=1e-9)
        back = from_quadratic_program(program)
        assert back.names == names and not back.maximize and back.penalty is None
        np.testing.assert_allclose(np.asarray(all_costs(back.qubo)), costs, atol=1e-9)


def test_lp_files_written_by_qiskit_optimization_parse_to_the_same_objective(tmp_path):
    rng = np.random.default_rng(7)
    for case in range(24):
        n = int(rng.integers(1, 9))
        program = to_quadratic_program(_random_qubo(rng, n, case % 2 == 0), names=[f"x{i}" for i in range(n)])
        if case % 3 == 1:   # the same objective maximised
            program.maximize(linear=program.objective.linear.to_dict(use_name=True),
                             quadratic=program.objective.quadratic.to_dict(use_name=True),
                             constant=program.objective.constant)
        if case % 4 == 3:   # an order that differs from first appearance in the objective
            program = _reordered(program, rng)
        path = tmp_path / f"case{case}.lp"
        path.write_text(_lp_text(program))
        got = read_lp(path)
        assert got.names == [v.name for v in program.variables]
        assert got.maximize == (program.objective.sense.name == "MAXIMIZE")
        values = [program.objective.evaluate(x) for x in _strings(n)]
        np.testing.assert_allclose([got.objective(c) for c in np.asarray(all_costs(got.qubo))], values, atol=1e-9)


def _reordered(program, rng):
    names = [v.name for v in program.variables]
    order = [names[i] for i in rng.permutation(len(names))]
    out = qo.QuadraticProgram("reordered")
    for v in order:
        out.binary_var(v)
    sense = out.maximize if program.objective.sense.name == "MAXIMIZE" else out.minimize
    sense(linear=program.objective.linear.to_dict(use_name=True),
          quadratic=program.objective.quadratic.to_dict(use_name=True), constant=program.objective.constant)
    return out


def test_section_keywords_with_content_on_their_line():
    got = parse_lp("MINIMIZE obj: 2.5e-1 x - 1.5E+1 y + [ 2 x * y ] / 2\r\nBounds 0 <= x <= 1\r\nBinaries x\ty\r\nEND\r\n")
    assert got.names == ["x", "y"]
    np.testing.assert_allclose(np.asarray(all_costs(got.qubo)), [0.0, 0.25, -15.0, -14.75 + 1.0])


def test_hand_written_lp_forms():
    text = """\\ a QUBO by hand
Minimize
  3 a - b
  + 0.5 + [ 4 a * b - 2 b ^ 2 + a^2 ]
  - [ 2 a*c ]/2 - 1.5
Subject To
Bounds
  0 <= a <= 1
  b <= 1
  c >= 0
Binary
  a b
  c
End
"""
    got = parse_lp(text)
    assert got.names == ["a", "b", "c"]
    for a, b, c in itertools.product((0, 1), repeat=3):
        want = 3 * a - b + 0.5 + 4 * a * b - 2 * b + a - a * c - 1.5
        index = a + 2 * b + 4 * c
        assert float(np.asarray(all_costs(got.qubo))[index]) == pytest.approx(want)


@pytest.mark.parametrize("text, match", [
    ("Minimize\n x + y\nSubject To\n c1: x + y <= 1\nBinaries\n x y\nEnd\n", "line 4: a constraint"),
    ("Minimize\n x + y\nGenerals\n x\nBinaries\n y\nEnd\n", "line 4: .*integer"),
    ("Minimize\n x\nBounds\n 0 <= x <= 2\nBinaries\n x\nEnd\n", "line 4: .*narrows or widens"),
    ("Minimize\n x + z\nBinaries\n x\nEnd\n", "line 2, column 6: variable 'z' is not declared binary"),
    ("Minimize\n x y\nBinaries\n x y\nEnd\n", "line 2, column 4: 'y': terms are joined by"),
    ("Minimize\n [ x * y\nBinaries\n x y\nEnd\n", "without its '\\]'"),
    ("Minimize\n x ] \nBinaries\n x\nEnd\n", "without its '\\['"),
    ("Minimize\n [ x ]\nBinaries\n x\nEnd\n", "a linear term inside"),
    ("Minimize\n x * x\nBinaries\n x\nEnd\n", "outside"),
    ("Minimize\n [ x ^ 3 ]\nBinaries\n x\nEnd\n", "only squares"),
    ("Minimize\n [ x * x ]/3\nBinaries\n x\nEnd\n", "line 2, column 12: .*may only be followed by 2, got '3'"),
    ("Minimize\n x + \nBinaries\n x\nEnd\n", "ends with a sign"),
    ("Minimize\n x\nMaximize\n x\nBinaries\n x\nEnd\n", "a second objective"),
    (" x + y\nMinimize\n x\nBinaries\n x\nEnd\n", "line 1: 'x \\+ y' before the objective"),
    ("Binaries\n x\nEnd\n", "line 1: 'Binaries' before the objective section"),
    ("Minimize\n x\nBinaries\n x x\nEnd\n", "declared twice"),
    ("Minimize\n x\nBinaries\n x\nEnd\n x\n", "after End"),
    ("Minimize\n 2 § x\nBinaries\n x\nEnd\n", "line 2, column 4: the character '§' \\(U\\+00A7"),
    ("Minimize\n 1\nEnd\n", "no binary variables"),
    ("\\ nothing\n", "no objective section"),
    ("Minimize\n obj: x + 2 k\nBinaries\n x\nGenerals k\nEnd\n", "line 5: .*integer"),
    ("Minimize\n x\nst c1: x <= 1\nBinaries\n x\nEnd\n", "line 3: a constraint"),
    ("Minimize\n x\nBounds\n x <= 0.9999996\nBinaries\n x\nEnd\n", "narrows or widens"),
    ("Minimize\n [ 1e308 x*y + 1e308 y*x ]\nBinaries\n x y\nEnd\n", "could overflow"),
    ("Minimize\n x\nBinaries\n x\nEnd x\n", "after End"),
])
def test_lp_refusals_name_the_line_and_the_reason(text, match):
    with pytest.raises(LpError, match=match):
        parse_lp(text)


def test_constrained_and_integer_programs_need_a_stated_penalty():
    program = qo.QuadraticProgram("pick")
    for v in "abc":
        program.binary_var(v)
    program.minimize(linear={"a": -3, "b": -2, "c": -4}, quadratic={("a", "c"): 2})   # (0, 1, 1) the best of sum 2
    program.linear_constraint({"a": 1, "b": 1, "c": 1}, "==", 2, "two")
    with pytest.raises(ValueError, match="1 constraints: pass penalty=P"):
        from_quadratic_program(program)
    with pytest.raises(ValueError, match="penalty must be a finite number > 0, got -1.0"):
        from_quadratic_program(program, penalty=-1)
    got = from_quadratic_program(program, penalty=50.0)
    assert got.penalty == 50.0 and got.converter is not None
    costs = np.asarray(all_costs(got.qubo))
    feasible = [x for x in itertools.product((0, 1), repeat=3) if sum(x) == 2]
    best = min(feasible, key=lambda x: program.objective.evaluate(list(x)))
    index = int(costs.argmin())
    x = got.converter.interpret([(index >> i) & 1 for i in range(len(got.names))])
    assert tuple(int(v) for v in x) == best and costs.min() == pytest.approx(program.objective.evaluate(list(best)))
    integer = qo.QuadraticProgram("int")
    integer.integer_var(0, 3, "k")
    integer.minimize(linear={"k": 1})
    assert len(from_quadratic_program(integer, penalty=10.0).names) == 2   # k in two bits
    continuous = qo.QuadraticProgram("cont")
    continuous.continuous_var(0, 1, "u")
    with pytest.raises(ValueError, match="continuous variables \\(u\\)"):
        from_quadratic_program(continuous)
    with pytest.raises(ValueError, match="this one is a QUBO"):
        from_quadratic_program(to_quadratic_program(make_qubo(np.eye(2), np.ones(2))), penalty=1.0)
    with pytest.raises(TypeError, match="QuadraticProgram"):
        from_quadratic_program("x + y")
    maximised = qo.QuadraticProgram("max")
    for v in "xy":
        maximised.binary_var(v)
    maximised.maximize(linear={"x": 1, "y": 2}, quadratic={("x", "y"): -3}, constant=4)
    maximised.linear_constraint({"x": 1, "y": 1}, "<=", 1, "one")
    got = from_quadratic_program(maximised, penalty=10.0)
    assert got.maximize
    costs = np.asarray(all_costs(got.qubo))
    index = int(costs.argmin())
    x = [int(v) for v in got.converter.interpret([(index >> i) & 1 for i in range(len(got.names))])]
    assert x == [0, 1] and got.objective(float(costs[index])) == pytest.approx(6.0)   # max: y = 1, objective 6
    quadratic = qo.QuadraticProgram("qc")
    quadratic.binary_var("x")
    quadratic.binary_var("y")
    quadratic.quadratic_constraint(quadratic={("x", "y"): 1}, sense="<=", rhs=0)
    with pytest.raises(ValueError, match="cannot fold this program"):
        from_quadratic_program(quadratic, penalty=1.0)
    for names, error in ((["", "a"], ValueError), ("ab", TypeError), (["a b", "c"], ValueError)):
        with pytest.raises(error, match="names"):
            to_quadratic_program(make_qubo(np.eye(2), np.ones(2)), names=names)


def test_a_window_handed_to_qiskit_optimizations_own_solver():
    """A double-integrator window's QUBO, solved by qiskit-optimization's exact minimum-eigen solver, has
    the minimum of quantgraph's enumeration."""
    from qiskit_optimization.algorithms import MinimumEigenOptimizer
    from qiskit_optimization.minimum_eigensolvers import NumPyMinimumEigensolver

    import quantgraph as qg

    problem = qg.double_integrator_problem(bits=3, horizon=4)
    qubo = qg.window_qubo(problem, np.zeros(2), 0, 2)
    costs = np.asarray(all_costs(qubo))
    result = MinimumEigenOptimizer(NumPyMinimumEigensolver()).solve(to_quadratic_program(qubo))
    assert result.fval == pytest.approx(costs.min(), rel=1e-9)
    index = sum(int(round(v)) << i for i, v in enumerate(result.x))
    assert costs[index] == pytest.approx(costs.min(), rel=1e-9)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "quantgraph.cli", "solve-qubo", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


def _in_process(capfd, *args):
    """``_cli`` in this process (``cli.main``, file descriptors captured): no start-up, and runs of one
    table size share a compiled search."""
    from quantgraph import cli

    argv = ["solve-qubo", *map(str, args)]
    try:
        code = cli.main(argv)
    except SystemExit as exit_:   # argparse's refusals
        code = exit_.code
    captured = capfd.readouterr()
    return subprocess.CompletedProcess(argv, code, captured.out, captured.err)


def test_solve_qubo_command(tmp_path, capfd):
    """The command in this process, but for one refusal in a process of its own (its start, and nothing
    but the one line on its stderr)."""
    rng = np.random.default_rng(3)
    qubo = _random_qubo(rng, 8, integer=True)
    program = to_quadratic_program(qubo)
    program.maximize(linear=program.objective.linear.to_dict(use_name=True),
                     quadratic=program.objective.quadratic.to_dict(use_name=True), constant=program.objective.constant)
    path = tmp_path / "max.lp"
    path.write_text(_lp_text(program))
    proc = _in_process(capfd, path, "--json", "--seed", 4)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    values = {i: program.objective.evaluate(x) for i, x in enumerate(_strings(8))}
    assert out["sense"] == "maximize" and out["variables"] == 8
    assert out["exact_optimum"] == pytest.approx(max(values.values()))
    chosen = sum(v << i for i, v in enumerate(out["best"][f"x{i}"] for i in range(8)))
    assert out["objective"] == pytest.approx(values[chosen]) and out["queries"] > 0
    assert out["optimal"] == (out["objective"] == pytest.approx(out["exact_optimum"]))
    text = _in_process(capfd, path)
    assert text.returncode == 0 and "exact optimum by enumerating all 2^8 strings" in text.stdout
    bad = tmp_path / "bad.lp"
    bad.write_text("Minimize\n x + y\nSubject To\n c: x + y >= 1\nBinaries\n x y\nEnd\n")
    for proc, match in ((_cli(bad), "line 4: a constraint"),   # a process of its own
                        (_in_process(capfd, tmp_path / "none.lp"), "cannot read the LP file")):
        assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and match in proc.stderr
    proc = _in_process(capfd, path, "--seed", 2**70)
    assert proc.returncode == 2 and "seed" in proc.stderr
    huge = tmp_path / "huge.lp"
    huge.write_text("Minimize\n x0\nBinaries\n " + " ".join(f"x{i}" for i in range(5000)) + "\nEnd\n")
    proc = _in_process(capfd, huge)
    assert proc.returncode == 2 and "more than 4096 binaries" in proc.stderr
    big = tmp_path / "big.lp"
    n = 30
    big.write_text("Minimize\n " + " + ".join(f"x{i}" for i in range(n)) + "\nBinaries\n "
                   + " ".join(f"x{i}" for i in range(n)) + "\nEnd\n")
    proc = _in_process(capfd, big, "--engine", "statevector")
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "30" in proc.stderr, proc.stderr
