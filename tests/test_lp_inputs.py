"""Hostile LP inputs and the QuadraticProgram in/out path (issue 27): line breaks, characters and
encodings, number and name forms, legal syntax and sections, numeric keyword arguments.  Costs are
checked against the objective written out by hand and evaluated on every binary assignment in numpy."""

import json
import re
import warnings

import numpy as np
import pytest

from quantgraph.interop import LpError, ProgramQubo, from_quadratic_program, parse_lp, read_lp, to_quadratic_program
from quantgraph.window.qubo import all_costs, make_qubo


def _costs(program):
    return np.asarray(all_costs(program.qubo))


def _truth(f, n):
    """``f(bits)`` of every string, indexed by ``Σ b_i 2^i``: the independent reading of the objective."""
    return np.array([f(*[(index >> i) & 1 for i in range(n)]) for index in range(2**n)], float)


def _lp(objective, tail="Binaries\n x y\nEnd\n"):
    return f"Minimize\n obj: {objective}\n{tail}"


# ---- line breaks and characters ------------------------------------------------------------------

EXOTIC_BREAKS = ["\x0b", "\x0c", "\x1c", "\x1d", "\x1e", "\x85", "\u2028", "\u2029"]


@pytest.mark.parametrize("separator", EXOTIC_BREAKS)
def test_a_comment_runs_past_characters_that_splitlines_breaks_at(separator):
    """``str.splitlines`` ends a line at these; an LP comment ends only at \\n, \\r\\n or \\r."""
    got = parse_lp(_lp(f"x \\ c {separator} + 9 y"))
    assert got.names == ["x", "y"]
    np.testing.assert_array_equal(_costs(got), _truth(lambda x, y: x, 2))   # [0, 1, 0, 1], not [0, 1, 9, 10]


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_a_comment_ends_at_a_real_line_break(newline):
    text = f"Minimize{newline} obj: x \\ c{newline} + 9 y{newline}Binaries{newline} x y{newline}End{newline}"
    np.testing.assert_array_equal(_costs(parse_lp(text)), _truth(lambda x, y: x + 9 * y, 2))


@pytest.mark.parametrize("character", EXOTIC_BREAKS + [
    "\x00", "\x7f", "\u00a0", "\u3000", "\ufeff", "\u016a", "\u0663", "\uff13", "\u017f", "\u0131", "\U0001d465"])
def test_characters_outside_ascii_outside_a_comment_are_refused_with_line_and_column(character):
    """No exotic character is read as a space, a line break, a digit (U+0663, U+FF13) or part of a
    name or keyword (U+017F folds to 's', U+0131 to 'i' under re.IGNORECASE)."""
    text = f"Minimize\n x{character}+ 9 y\nBinaries\n x y\nEnd\n"
    with pytest.raises(LpError, match=f"line 2, column 3: the character .*U\\+{ord(character):04X}.* is not allowed "
                                      "outside a comment: an LP file holds printable ASCII"):
        parse_lp(text)


@pytest.mark.parametrize("text", ["Minimize\n x\n\u017ft\nBinaries\n x\nEnd\n",   # 'ſt' is not 'st'
                                  "M\u0131nimize\n x\nBinaries\n x\nEnd\n",        # 'Mınimize' is not 'Minimize'
                                  "Minimize\n x + \u0663 y\nBinaries\n x y\nEnd\n"])   # '٣' is not 3
def test_unicode_case_folding_and_digits_do_not_make_keywords_or_numbers(text):
    with pytest.raises(LpError, match="is not allowed outside a comment"):
        parse_lp(text)


# ---- encodings -----------------------------------------------------------------------------------

def test_a_utf8_byte_order_mark_is_skipped(tmp_path):
    path = tmp_path / "bom.lp"
    path.write_bytes(b"\xef\xbb\xbf" + _lp("2 x - y").encode())
    for got in (read_lp(path), parse_lp(path.read_bytes()), parse_lp(path.read_text(encoding="utf-8"))):
        assert got.names == ["x", "y"]
        np.testing.assert_array_equal(_costs(got), _truth(lambda x, y: 2 * x - y, 2))


@pytest.mark.parametrize("data, match", [
    ("Minimize\n x\u016a\nBinaries\n x\u016a\nEnd\n".encode(), "line 2, column 3, byte offset 11: the character 'Ū' "
                                                                "\\(U\\+016A"),
    (b"\xef\xbb\xbfMinimize\n x\xc5\xaa\nBinaries\n x\nEnd\n", "line 2, column 3, byte offset 14: .*U\\+016A"),
    ("Minimize\n x\u016a\nBinaries\n x\u016a\nEnd\n".encode("latin-1", "replace").replace(b"?", b"\xaa"),
     "line 2, column 3, byte offset 11: the byte 0xAA, which is not valid UTF-8"),
    ("Minimize\n x\nBinaries\n x\u00e9\nEnd\n".encode("latin-1"), "line 4, column 3, byte offset 23: the byte 0xE9"),
    ("Minimize\n x\nBinaries\n x\nEnd\n".encode("utf-16"), "UTF-16 or UTF-32 byte-order mark"),
])
def test_non_ascii_names_and_bytes_that_are_not_utf8_are_refused_with_the_byte_offset(tmp_path, data, match):
    """Never mojibake: a UTF-8 'Ū' is not read as latin-1 'Åª', and a latin-1 byte is not guessed."""
    path = tmp_path / "bad.lp"
    path.write_bytes(data)
    with pytest.raises(LpError, match=f"{re.escape(str(path))}, {match}" if "offset" in match else match):
        read_lp(path)


def test_comments_may_hold_any_bytes():
    """docplex writes its comments in ISO-8859-1; they are never decoded."""
    data = b"\\ Problem name: Q\xfcad\n" + _lp("x + 2 y \\ caf\xc3\xa9 \x0c \xff").encode("latin-1")
    np.testing.assert_array_equal(_costs(parse_lp(data)), _truth(lambda x, y: x + 2 * y, 2))


def test_solve_qubo_reports_the_names_of_a_bom_file_and_refuses_a_non_ascii_name(tmp_path, capsys):
    from quantgraph.cli import main

    path = tmp_path / "bom.lp"
    path.write_bytes(b"\xef\xbb\xbf" + _lp("x_1 - 2 y.z", "Binaries\n x_1 y.z\nEnd\n").encode())
    assert main(["solve-qubo", str(path), "--json"]) == 0, capsys.readouterr().err
    out = json.loads(capsys.readouterr().out)
    assert set(out["best"]) == {"x_1", "y.z"} and out["exact_optimum"] == -2.0
    path.write_bytes(_lp("x\u016a", "Binaries\n x\u016a\nEnd\n").encode())
    assert main(["solve-qubo", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "line 2, column 8, byte offset 16" in err and "U+016A" in err


# ---- numbers -------------------------------------------------------------------------------------

@pytest.mark.parametrize("objective, f", [
    (".5 x + 5. y", lambda x, y: 0.5 * x + 5 * y),
    ("1.5e-1 x + 1E+1 y - 2e0", lambda x, y: 0.15 * x + 10 * y - 2),
    ("2x + 3.5y", lambda x, y: 2 * x + 3.5 * y),   # CPLEX: '2x2' is 2 x2
    ("x +- y", lambda x, y: x - y),
    ("x - - y + - 3", lambda x, y: x + y - 3),
    ("- x + + 2 y", lambda x, y: -x + 2 * y),
    ("3 * x - 2 * y", lambda x, y: 3 * x - 2 * y),
    ("3 *x + 1e1*y", lambda x, y: 3 * x + 10 * y),
    ("x\t+\t0.0000001 y", lambda x, y: x + 1e-7 * y),
])
def test_number_forms_mean_what_they_say(objective, f):
    np.testing.assert_allclose(_costs(parse_lp(_lp(objective))), _truth(f, 2), rtol=1e-15)


@pytest.mark.parametrize("objective, match", [
    ("x + 1e", "column 11: '1e' is neither a number nor a coefficient and a name"),
    ("x + 1e+ y", "column 11: '1e' is neither"),
    ("x + 2example", "column 11: '2example' is neither"),
    ("x + 1_000", "column 11: '1_000': LP numbers have no digit separators"),
    ("x + 1e999 y", "column 11: the number '1e999' overflows a float"),
    ("x + inf", "column 11: 'inf' is not a usable variable name: it is an LP keyword"),
    ("x + \uff13 y", "column 11: the character '３'"),
    ("x + 3 * 4", "column 15: a variable name expected after '\\*'"),
    ("x * 3", "column 9: a quadratic term outside"),
    ("x + . y", "column 11: cannot read '. y'"),
    ("[ 2 x ^ 2.5 ]", "column 15: '\\^' \\(only squares are quadratic terms\\) may only be followed by 2, got '2.5'"),
])
def test_malformed_numbers_are_refused_with_line_column_and_token(objective, match):
    with pytest.raises(LpError, match=f"line 2, {match}"):
        parse_lp(_lp(objective))


# ---- legal syntax that was refused ---------------------------------------------------------------

def test_legal_syntax_explicit_star_float_divisor_negative_zero_and_empty_sections():
    text = """Minimize
 obj: 3 * x - 2 * y + [ 4 * x * y + 6 y ^ 2 - 2 x * z ]/2.0 + 1.5
Subject To
Generals
Bounds
 x >= -0
 -0 <= y <= 1.0
 z <= +1
Semi-Continuous
Binaries
Binary
 x y z
SOS
Lazy Constraints
User Cuts
Generals
End
"""
    got = parse_lp(text)
    assert got.names == ["x", "y", "z"]
    want = _truth(lambda x, y, z: 3 * x - 2 * y + (4 * x * y + 6 * y - 2 * x * z) / 2 + 1.5, 3)
    np.testing.assert_array_equal(_costs(got), want)


@pytest.mark.parametrize("divisor, half", [("/2", True), ("/2.0", True), ("/2.", True), ("/ 2e0", True),
                                           ("/20e-1", True), ("", False)])
def test_a_bracket_is_halved_by_any_spelling_of_2(divisor, half):
    got = parse_lp(_lp(f"x + [ 4 x * y - 2 y ^ 2 ]{divisor} - 1"))
    k = 0.5 if half else 1.0
    np.testing.assert_array_equal(_costs(got), _truth(lambda x, y: x + k * (4 * x * y - 2 * y) - 1, 2))


@pytest.mark.parametrize("divisor, match", [("/3", "column 19: .*may only be followed by 2, got '3'"),
                                            ("/ -2", "column 20: .*may only be followed by 2, got '-'"),
                                            ("/x", "column 19: .*may only be followed by 2, got 'x'"),
                                            ("/2/2", "column 20: '/': terms are joined")])
def test_other_divisors_are_refused(divisor, match):
    with pytest.raises(LpError, match=f"line 2, {match}"):
        parse_lp(_lp(f"[ 4 x * y ]{divisor}"))


def test_an_empty_lazy_or_user_cut_section_is_not_read_as_variable_names():
    """Before, 'Lazy Constraints' inside Binaries declared two more binaries, 'Lazy' and 'Constraints'."""
    got = parse_lp("Minimize\n x\nBinaries\n x\nLazy Constraints\nUser Cuts\nEnd\n")
    assert got.names == ["x"]
    with pytest.raises(LpError, match="line 6: a constraint"):
        parse_lp("Minimize\n x\nBinaries\n x\nUser Cuts\n c1: x <= 1\nEnd\n")


@pytest.mark.parametrize("section", ["Generals", "General", "Integers", "Semi-Continuous", "Semis", "SOS"])
def test_a_section_of_integer_semi_continuous_or_sos_variables_is_refused_only_when_it_lists_some(section):
    assert parse_lp(f"Minimize\n x\n{section}\nBinaries\n x\nEnd\n").names == ["x"]
    with pytest.raises(LpError, match="line 5: 'k' in a General, Semi-Continuous or SOS section"):
        parse_lp(f"Minimize\n x + k\nBinaries\n x\n{section} k\nEnd\n")


# ---- bounds --------------------------------------------------------------------------------------

@pytest.mark.parametrize("bound", ["x >= -0", "x >= +0.0", "0 <= x <= 1e0", "1 >= x >= 0", "x < 1", "x =< 1",
                                   "0 =< x", "-0.0 < x < 1.", "x >= - - 0", "x <= 10e-1", "0 <= x", "1 >= x"])
def test_bounds_that_restate_a_binary(bound):
    got = parse_lp(_lp("x - y", f"Bounds\n {bound}\nBinaries\n x y\nEnd\n"))
    np.testing.assert_array_equal(_costs(got), _truth(lambda x, y: x - y, 2))


@pytest.mark.parametrize("bound", ["x >= 1e-400", "x <= 1.00000000000000001", "x <= 0.9999996", "-inf <= x",
                                   "x <= +infinity", "x free", "x = 1", "x >= -1", "x <= 2", "-0 <= x <= -0"])
def test_bounds_that_change_a_binary_are_refused_exactly(bound):
    """Compared as decimals: 1e-400 is not 0 (it rounds to 0.0 as a float, and x >= 1e-400 makes x = 1)."""
    with pytest.raises(LpError, match="line 4: the bound .* narrows or widens the binary 'x'"):
        parse_lp(_lp("x - y", f"Bounds\n {bound}\nBinaries\n x y\nEnd\n"))


@pytest.mark.parametrize("bound, match", [("0 <= x >= 1", "mixes its senses"), ("x <= 1 2", "is not of the form"),
                                          ("- x <= 1", "column 2: '-' in the bound"),
                                          ("x + y <= 1", "column 4: '\\+' in the bound"),
                                          ("z <= 1", "not on one binary")])
def test_malformed_bounds_are_refused(bound, match):
    with pytest.raises(LpError, match=f"line 4.*{match}"):
        parse_lp(_lp("x - y", f"Bounds\n {bound}\nBinaries\n x y\nEnd\n"))


# ---- names ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("name, match", [
    ("e", "reserves e or E"), ("E8cats", "reserves e or E"), ("eels", "reserves e or E"), ("e9", "reserves e or E"),
    ("bin", "LP keyword"), ("FREE", "LP keyword"), ("Infinity", "LP keyword"), ("subject", "LP keyword"),
    ("x" * 256, "has 256 characters"),
])
def test_names_an_lp_reader_cannot_hold_unambiguously_are_refused(name, match):
    with pytest.raises(LpError, match=f"line 4, column 4: .*not a usable variable name: .*{match}"):
        parse_lp(_lp("x", f"Binaries\n x {name}\nEnd\n"))


def test_odd_but_legal_names_read_exactly():
    names = ["example", "_e", "x.y", "a(b)", "!x", "x'", 'x"', "a{b}", "a|b", "~a", "#1", "d,e;f", "`q`", "?@$%&",
             "x" * 255]
    text = "Minimize\n obj: " + " + ".join(f"{k + 1} {v}" for k, v in enumerate(names[:4])) + \
           "\nBinaries\n " + " ".join(names) + "\nEnd\n"
    got = parse_lp(text)
    assert got.names == names
    assert got.assignment(0b1011) == {v: int(k in (0, 1, 3)) for k, v in enumerate(names)}
    assert float(_costs(got)[0b1011]) == 1 + 2 + 4


# ---- QuadraticProgram in and out -----------------------------------------------------------------

qo = pytest.importorskip("qiskit_optimization")


def _lp_text(program):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return program.export_as_lp_string()


RENAMED_BY_DOCPLEX = ["e", "E1", "example", "end", "Energy", "~a", "x\u016a", "x" * 256, "a b", "x-1", "x/y", "a[1]",
                      "st", "bin", "free", "inf", "Minimize", "1x", ".x", ""]


@pytest.mark.parametrize("name", RENAMED_BY_DOCPLEX)
def test_to_quadratic_program_refuses_names_that_an_lp_file_would_change(name):
    with pytest.raises(ValueError, match="names must survive an LP file unchanged"):
        to_quadratic_program(make_qubo(np.eye(2), np.ones(2)), names=[name, "y"])


def test_names_docplex_keeps_round_trip_exactly_through_lp_text(tmp_path):
    """The accepted names come back from docplex's LP text, read by read_lp, exactly, with the costs
    qiskit-optimization evaluates.  (The refused ones above come back renamed: 'e' as '_e', 'xŪ' as 'x1'.)"""
    names = ["_e", "x.y", "a(b)", "!x", "x'", 'x"', "a{b}", "a|b", "a~b", "#1", "d,e;f", "`q`", "?@$%&", "x" * 255]
    n = len(names)
    rng = np.random.default_rng(5)
    Q = np.triu(rng.integers(-3, 4, (n, n)), 1).astype(float) * (rng.random((n, n)) < 0.2)
    program = to_quadratic_program(make_qubo(Q, rng.integers(-3, 4, n).astype(float), 2.0), names=names)
    text = _lp_text(program)
    assert text.split("Binaries")[1].split("End")[0].split() == names
    path = tmp_path / "names.lp"
    path.write_text(text)
    got = read_lp(path)
    assert got.names == names
    strings = rng.integers(0, 2**n, 64)
    want = [program.objective.evaluate([(int(s) >> i) & 1 for i in range(n)]) for s in strings]
    np.testing.assert_allclose(_costs(got)[strings], want, rtol=0, atol=1e-9)
    renamed = qo.QuadraticProgram("renamed")
    for v in ("e", "y"):
        renamed.binary_var(v)
    renamed.minimize(linear={"e": 1, "y": 2})
    assert parse_lp(_lp_text(renamed)).names == ["_e", "y"]   # why 'e' is refused


@pytest.mark.parametrize("name, error", [("p\nEnd", ValueError), ("p\rMaximize", ValueError), ("Q\u00fcad", ValueError),
                                         (3, TypeError), (None, TypeError)])
def test_to_quadratic_program_refuses_a_program_name_that_breaks_its_lp_comment(name, error):
    with pytest.raises(error, match="name must be"):
        to_quadratic_program(make_qubo(np.eye(1), np.ones(1)), name=name)


def _constrained():
    program = qo.QuadraticProgram("pick")
    for v in "abc":
        program.binary_var(v)
    program.minimize(linear={"a": -3, "b": -2, "c": -4}, quadratic={("a", "c"): 2})
    program.linear_constraint({"a": 1, "b": 1, "c": 1}, "==", 2, "two")
    return program


@pytest.mark.parametrize("penalty", [np.float32(10), np.float64(10), np.float16(10), np.int64(10), np.int8(10),
                                     np.uint16(10), 10, 10.0, np.array(10.0), np.array(10, dtype=np.int32)])
def test_penalty_takes_any_real_number(penalty):
    """QuadraticProgramToQubo folds an equality in as P (Σ x − 2)², checked string by string."""
    got = from_quadratic_program(_constrained(), penalty=penalty)
    assert got.penalty == 10.0 and type(got.penalty) is float
    np.testing.assert_allclose(_costs(got), _truth(lambda a, b, c: -3 * a - 2 * b - 4 * c + 2 * a * c
                                                   + 10 * (a + b + c - 2) ** 2, 3), atol=1e-12)


@pytest.mark.parametrize("penalty, error", [(True, TypeError), (np.bool_(True), TypeError), (1 + 0j, TypeError),
                                            (np.complex64(10), TypeError), ("10", TypeError),
                                            (np.array([10.0]), TypeError), (0, ValueError), (-1, ValueError),
                                            (np.float32(-1), ValueError), (np.inf, ValueError),
                                            (np.nan, ValueError)])
def test_penalty_refuses_what_is_not_a_positive_finite_real(penalty, error):
    with pytest.raises(error, match="penalty must be a"):
        from_quadratic_program(_constrained(), penalty=penalty)


def test_a_penalty_for_a_qubo_program_is_checked_before_it_is_refused_as_unneeded():
    program = to_quadratic_program(make_qubo(np.eye(2), np.ones(2)))
    with pytest.raises(TypeError, match="penalty must be a number"):
        from_quadratic_program(program, penalty="10")
    with pytest.raises(ValueError, match="this one is a QUBO"):
        from_quadratic_program(program, penalty=np.float32(1))


def test_program_qubo_index_and_cost_take_numpy_scalars_and_refuse_the_rest():
    program = ProgramQubo(make_qubo(np.zeros((2, 2)), np.array([1.0, -1.0])), ["a", "b"], maximize=True)
    for index in (2, np.int64(2), np.uint8(2), np.array(2)):
        got = program.assignment(index)
        assert got == {"a": 0, "b": 1} and all(type(v) is int for v in got.values())
    for cost in (1.5, np.float32(1.5), np.array(1.5), 3 / 2):
        assert program.objective(cost) == -1.5 and type(program.objective(cost)) is float
    for index, error in ((2.0, TypeError), (True, TypeError), (4, ValueError), (-1, ValueError), ("1", TypeError)):
        with pytest.raises(error, match="index must be"):
            program.assignment(index)
    for cost, error in ((np.nan, ValueError), (1j, TypeError), ("1", TypeError)):
        with pytest.raises(error, match="cost must be"):
            program.objective(cost)


def test_a_program_with_a_nan_coefficient_is_refused_as_such():
    program = qo.QuadraticProgram("nan")
    program.binary_var("x")
    program.minimize(linear={"x": float("nan")})
    with pytest.raises(ValueError, match="a coefficient of the objective is NaN"):
        from_quadratic_program(program)


def test_read_lp_and_parse_lp_refuse_what_is_not_a_path_or_text():
    with pytest.raises(TypeError, match="path must be a file path"):
        read_lp(3)
    with pytest.raises(TypeError, match="text must be the LP file's text"):
        parse_lp(["Minimize x"])


def test_every_assignment_of_a_random_lp_against_its_hand_evaluation():
    """A randomly spelled objective (coefficient forms, signs, '*', brackets halved or not) against
    the same objective evaluated term by term."""
    rng = np.random.default_rng(11)
    names = ["a", "b_1", "c.d", "!x"]
    for _ in range(10):
        terms, f_terms = [], []
        for _ in range(6):
            coef = float(rng.integers(-9, 10)) / 4
            sign, text = ("-", f"{abs(coef)!r}") if coef < 0 else ("+", rng.choice([f"{coef!r}", f"{coef:.2e}"]))
            i, j = rng.integers(0, 4, 2)
            kind = rng.integers(0, 3)
            star = rng.choice(["", "* "])
            if kind == 0:
                terms.append(f"{sign} {text} {star}{names[i]}")
                f_terms.append((coef, i, None, 1.0))
            elif kind == 1:
                half = bool(rng.integers(0, 2))
                terms.append(f"{sign} [ {text} {star}{names[i]} * {names[j]} ]{'/2.0' if half else ''}")
                f_terms.append((coef, i, j, 0.5 if half else 1.0))
            else:
                terms.append(f"{sign} [ {text} {names[i]} ^ 2 ]/2")
                f_terms.append((coef, i, i, 0.5))
        got = parse_lp("Minimize\n obj: " + "\n ".join(terms) + "\nBinaries\n " + " ".join(names) + "\nEnd\n")

        def f(*bits):
            return sum(c * k * bits[i] * (1 if j is None else bits[j]) for c, i, j, k in f_terms)

        np.testing.assert_allclose(_costs(got), _truth(f, 4), atol=1e-12)


@pytest.mark.parametrize("text, match", [
    ("End\nMinimize\n x\nBinaries\n x\nEnd\n", "line 1: 'End' before the objective section"),
    ("Minimize\n x\nBinaries\n x\nEnd\nMinimize\n y\n", "line 6: 'Minimize' after End"),
    ("Minimize\n x\nBinaries\n x\nEnd\nBinaries\n y\n", "line 6: 'Binaries' after End"),
    # an objective's label and its colon share a line
    ("Minimize\n obj\n: x\nBinaries\n x\nEnd\n", "line 2, column 2: variable 'obj' is not declared"),
])
def test_sections_out_of_place_are_refused(text, match):
    """Before, a section after End (or an End before the objective) was read on as if End were not there."""
    with pytest.raises(LpError, match=match):
        parse_lp(text)


def test_sizes_are_checked_before_anything_is_allocated(tmp_path, monkeypatch):
    import quantgraph.interop as interop

    path = tmp_path / "small.lp"
    path.write_text(_lp("x + y"))
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", "1000")
    with pytest.raises(LpError, match="would take about .* to parse .* the limit is 1000 bytes"):
        read_lp(path)
    monkeypatch.delenv("QUANTGRAPH_MAX_BYTES")
    with pytest.raises(LpError, match="cannot read the LP file .*embedded null byte"):
        read_lp(str(tmp_path / "a\x00b.lp"))
    monkeypatch.setattr(interop, "MAX_LP_VARIABLES", 2)
    program = to_quadratic_program(make_qubo(np.eye(3), np.ones(3)))
    with pytest.raises(ValueError, match="program has 3 binary variables, more than 2"):
        from_quadratic_program(program)


# ------------------------------------------------------------------ the hostile review after the fixes
def test_an_lp_path_that_is_not_a_regular_file_is_refused_without_reading(tmp_path):
    """A FIFO would block forever, a device read without end: refused before any read."""
    import os

    fifo = tmp_path / "pipe.lp"
    os.mkfifo(fifo)
    for path in (fifo, tmp_path, "/dev/zero"):
        with pytest.raises(LpError, match="is not a regular file"):
            read_lp(path)


def test_a_binary_with_tightened_bounds_is_refused():
    """A QUBO searches both values of every bit: a binary fixed by its bounds would let an infeasible
    string win (min a - b with a >= 1 is a=1, b=1; the bare QUBO says a=0)."""
    pytest.importorskip("qiskit_optimization")
    from qiskit_optimization import QuadraticProgram

    for bound in ("lowerbound", "upperbound"):
        program = QuadraticProgram()
        program.binary_var("a")
        program.binary_var("b")
        program.minimize(linear={"a": 1, "b": -1})
        setattr(program.variables[0], bound, 1 if bound == "lowerbound" else 0)
        with pytest.raises(ValueError, match=r"bounds other than \[0, 1\] \(a in"):
            from_quadratic_program(program)


@pytest.mark.parametrize("call", ["penalty", "objective"])
def test_integers_too_large_for_a_float_are_a_value_error(call):
    big = 10**400
    with pytest.raises(ValueError, match="too large for a float64"):
        if call == "objective":
            parse_lp("Minimize\n obj: x\nBinaries\n x\nEnd").objective(big)
        else:
            pytest.importorskip("qiskit_optimization")
            from qiskit_optimization import QuadraticProgram

            program = QuadraticProgram()
            program.binary_var("a")
            program.binary_var("b")
            program.linear_constraint({"a": 1, "b": 1}, "==", 1)
            from_quadratic_program(program, penalty=big)


def test_solve_qubo_says_why_rounds_can_outnumber_queries(tmp_path, capsys):
    """Issue 30: "8 oracle queries (22 rounds)" read as a contradiction."""
    from quantgraph.cli import main

    path = tmp_path / "small.lp"
    path.write_text(_lp("x - 2 y + 3 x * y", "Binaries\n x y\nEnd\n").replace("3 x * y", "[ 6 x * y ] / 2"))
    assert main(["solve-qubo", str(path)]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "oracle queries in" in out and "rounds can outnumber queries" in out
