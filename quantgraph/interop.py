"""QUBOs in and out: qiskit-optimization's ``QuadraticProgram`` and LP files.

A quantgraph ``Qubo`` is ``L(b) = bᵀQb + qᵀb + c`` over bits ``b_0 … b_{n−1}``, string index
``Σ b_i 2^i``.  A ``QuadraticProgram`` of binary variables ``x_0 … x_{n−1}`` (in its variable
order) with objective ``Σ_{i≤j} A_ij x_i x_j + Σ a_i x_i + a_0`` is the same function with
``Q = A``, ``q = a``, ``c = a_0``; a maximisation becomes the minimisation of its negation (the
``sense`` is kept, and ``ProgramQubo.objective`` turns a cost back).  Constraints and integer
variables go through qiskit-optimization's ``QuadraticProgramToQubo`` only with a stated
``penalty``; continuous variables are refused.

``read_lp`` parses the LP files that describe a QUBO (the CPLEX LP format that docplex and
qiskit-optimization write): one objective (``Minimize``/``Maximize``, linear terms, a
``[ … ]`` or ``[ … ]/2`` quadratic part, a constant), no constraints, every variable binary
(a ``Binaries`` section, ``0 <= x <= 1`` bounds at most).  The variables take the order of the
``Binaries`` section, which is the order those writers use.  It needs neither CPLEX nor
docplex.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quantgraph._extras import require
from quantgraph.window.qubo import Qubo, make_qubo


class ProgramQubo(NamedTuple):
    """A program's QUBO: ``qubo`` (minimised), its variable ``names`` (bit ``i`` is ``names[i]``),
    ``maximize`` (the program maximises ``−L``), ``penalty`` (the factor its constraints were folded
    in with, ``None`` if it had none) and ``converter`` (qiskit-optimization's, to ``interpret`` a
    string of the QUBO as the original variables; ``None`` when the program was a QUBO)."""

    qubo: Qubo
    names: list
    maximize: bool = False
    penalty: float | None = None
    converter: object = None

    def objective(self, cost: float) -> float:
        """The program's objective value of a string of QUBO cost ``cost``."""
        return -cost if self.maximize else cost

    def assignment(self, index: int) -> dict:
        """``{name: 0 or 1}`` of string ``index`` (bit ``i`` is ``(index >> i) & 1``)."""
        n = len(self.names)
        if not 0 <= index < 2**n:
            raise ValueError(f"index must be in 0 … 2**{n} − 1, got {index}")
        return {name: (index >> i) & 1 for i, name in enumerate(self.names)}


def to_quadratic_program(qubo, names=None, name: str = "quantgraph"):
    """A ``QuadraticProgram`` of binary variables (``names``, default ``x0 … x{n−1}``) minimising
    the QUBO: linear ``q_i + Q_ii`` (``b_i² = b_i``), quadratic ``Q_ij + Q_ji`` for ``i < j``, constant
    ``c``."""
    qo = require("qiskit_optimization", "optimization", "to_quadratic_program")
    qubo = make_qubo(*qubo)
    Q, q, c = (np.asarray(a, float) for a in qubo)
    n = q.shape[0]
    if names is None:
        names = [f"x{i}" for i in range(n)]
    elif isinstance(names, str) or not all(isinstance(v, str) for v in names):
        raise TypeError(f"names must be a list of {n} strings, one per bit, got {names!r}")
    names = list(names)
    if len(names) != n or len(set(names)) != n:
        raise ValueError(f"names must be {n} distinct names, one per bit, got {len(names)} "
                         f"({len(set(names))} distinct)")
    bad = next((v for v in names if not _is_name(v)), None)
    if bad is not None:
        raise ValueError(f"names must be LP variable names (a letter or one of _!\"#$%&(),;?@`'{{}}|~ first, no "
                         f"spaces), got {bad!r}")
    program = qo.QuadraticProgram(name)
    for v in names:
        program.binary_var(v)
    upper = np.triu(Q + Q.T, 1)
    quadratic = {(names[i], names[j]): float(upper[i, j]) for i, j in zip(*np.nonzero(upper))}
    linear = {names[i]: float(v) for i, v in enumerate(q + np.diag(Q)) if v != 0}
    program.minimize(constant=float(c), linear=linear, quadratic=quadratic)
    return program


def from_quadratic_program(program, penalty: float | None = None) -> ProgramQubo:
    """The ``ProgramQubo`` of a ``QuadraticProgram``.  A program with constraints or integer
    variables is converted by ``QuadraticProgramToQubo(penalty)`` when ``penalty`` (a positive
    number) is given and refused otherwise; continuous variables are refused."""
    qo = require("qiskit_optimization", "optimization", "from_quadratic_program")
    if not isinstance(program, qo.QuadraticProgram):
        raise TypeError(f"program must be a qiskit_optimization.QuadraticProgram, got {type(program).__name__}")
    kinds = {v.name: v.vartype.name for v in program.variables}
    continuous = [v for v, k in kinds.items() if k == "CONTINUOUS"]
    if continuous:
        raise ValueError(f"program has continuous variables ({', '.join(continuous[:5])}): a QUBO takes binary "
                         "variables (integers with a penalty); continuous ones have no exact binary form")
    if not kinds:
        raise ValueError("program has no variables")
    maximize = program.objective.sense.name == "MAXIMIZE"   # the original's sense, before any conversion
    constraints = program.get_num_linear_constraints() + program.get_num_quadratic_constraints()
    integers = [v for v, k in kinds.items() if k == "INTEGER"]
    converter = None
    if constraints or integers:
        why = ", ".join(filter(None, [f"{constraints} constraints" if constraints else "",
                                      f"integer variables ({', '.join(integers[:5])})" if integers else ""]))
        if penalty is None:
            raise ValueError(f"program has {why}: pass penalty=P to fold them into the objective with "
                             "qiskit-optimization's QuadraticProgramToQubo (P times each constraint's squared "
                             "violation; too small a P lets infeasible strings win)")
        if isinstance(penalty, bool) or not isinstance(penalty, (int, float)) or not math.isfinite(penalty) \
                or penalty <= 0:
            raise ValueError(f"penalty must be a positive number, got {penalty!r}")
        from qiskit_optimization.converters import QuadraticProgramToQubo

        converter = QuadraticProgramToQubo(penalty=float(penalty))
        try:
            program = converter.convert(program)   # a minimisation: a maximised objective is negated
        except qo.QiskitOptimizationError as err:
            raise ValueError(f"qiskit-optimization cannot fold this program into a QUBO: {err}") from None
    elif penalty is not None:
        raise ValueError("penalty= is for a program with constraints or integer variables; this one is a QUBO")
    objective = program.objective
    sign = -1.0 if objective.sense.name == "MAXIMIZE" else 1.0
    A = np.asarray(objective.quadratic.to_array(), float)
    a = np.asarray(objective.linear.to_array(), float)
    n = program.get_num_vars()
    A = A if A.size else np.zeros((n, n))
    _check_magnitude(A, a, float(objective.constant), "program")
    qubo = make_qubo(sign * A, sign * a, sign * float(objective.constant))
    return ProgramQubo(qubo, [v.name for v in program.variables], maximize,
                       None if converter is None else float(penalty), converter)


# ---- LP files -----------------------------------------------------------------------------------

_SECTIONS = {
    "minimize": "min", "minimise": "min", "minimum": "min", "min": "min",
    "maximize": "max", "maximise": "max", "maximum": "max", "max": "max",
    "subject to": "st", "such that": "st", "st": "st", "s.t.": "st", "st.": "st",
    "bounds": "bounds", "bound": "bounds",
    "binaries": "bin", "binary": "bin", "bin": "bin",
    "generals": "gen", "general": "gen", "gen": "gen", "integers": "gen", "integer": "gen",
    "semi-continuous": "semi", "semis": "semi", "semi": "semi", "sos": "sos",
    "end": "end",
}
_TOKEN = re.compile(r"\s*(?:(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<op><=|>=|=<|=>|[-+*/^\[\]:<>=])"
                    r"|(?P<name>[A-Za-z_!\"#$%&(),;?@`'{}|~][\w!\"#$%&(),.;?@`'{}|~]*))")


class LpError(ValueError):
    """An LP file that does not parse, or that is not an unconstrained binary program."""


def read_lp(path) -> ProgramQubo:
    """The ``ProgramQubo`` of an LP file (see the module docstring); ``LpError`` names the line of
    what does not parse and says why a program that is not a QUBO is refused."""
    path = Path(path)
    try:
        text = path.read_text(encoding="latin-1")
    except OSError as err:
        raise LpError(f"cannot read the LP file {str(path)!r}: {err.strerror or err}") from None
    return parse_lp(text, str(path))


def parse_lp(text: str, source: str = "<string>") -> ProgramQubo:
    """``read_lp`` of the LP text ``text`` (``source`` names it in errors)."""
    section, sense, objective = None, None, []
    bounds, binaries = [], []
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("\\", 1)[0].strip()
        if not line:
            continue
        head, rest = _section(line)
        if head is not None:
            if head in ("min", "max"):
                if sense is not None:
                    raise LpError(f"{source}, line {number}: a second objective section ({raw.strip()!r})")
                sense = head
            elif head in ("gen", "semi", "sos"):
                raise LpError(f"{source}, line {number}: a {raw.strip()!r} section: the program has integer, "
                              "semi-continuous or SOS variables, not a QUBO's binaries (convert it to a "
                              "QuadraticProgram with qiskit-optimization and pass penalty= to "
                              "from_quadratic_program)")
            elif head == "end":
                if rest:
                    raise LpError(f"{source}, line {number}: {rest!r} after End")
                section = "end"
                continue
            section, line = head, rest
            if not line:
                continue
        if section is None:
            raise LpError(f"{source}, line {number}: {raw.strip()!r} before the objective section (Minimize or "
                          "Maximize)")
        if section == "end":
            raise LpError(f"{source}, line {number}: {raw.strip()!r} after End")
        if section in ("min", "max"):
            objective.append((number, line))
        elif section == "st":
            raise LpError(f"{source}, line {number}: a constraint ({raw.strip()!r}): an LP file with constraints "
                          "is not a QUBO (fold them in with qiskit-optimization's QuadraticProgramToQubo and a "
                          "stated penalty: from_quadratic_program(program, penalty=P))")
        elif section == "bounds":
            bounds.append((number, line))
        elif section == "bin":
            binaries += [(number, v) for v in line.split()]
    if sense is None:
        raise LpError(f"{source}: no objective section (Minimize or Maximize)")
    index: dict = {}
    for number, v in binaries:
        if not _is_name(v):
            raise LpError(f"{source}, line {number}: {v!r} is not a variable name")
        if v in index:
            raise LpError(f"{source}, line {number}: binary {v!r} declared twice")
        if len(index) == MAX_LP_VARIABLES:
            raise LpError(f"{source}, line {number}: more than {MAX_LP_VARIABLES} binaries; a QUBO window is searched "
                          "over at most 44 bits (streamed) and held as a dense matrix")
        index[v] = len(index)
    names = list(index)
    Q, q, c = _objective(objective, index, source)
    for number, line in bounds:
        _check_bound(number, line, index, source)
    _check_magnitude(Q, q, c, source)
    return ProgramQubo(make_qubo(Q if sense == "min" else -Q, q if sense == "min" else -q,
                                 c if sense == "min" else -c), names, sense == "max")


MAX_LP_VARIABLES = 4096
MAX_MAGNITUDE = 1e300   # Σ|coefficients| below this: no string's cost overflows


def _check_magnitude(Q, q, c, source: str) -> None:
    with np.errstate(over="ignore"):
        total = float(np.abs(Q).sum() + np.abs(q).sum() + abs(c))
    if not total < MAX_MAGNITUDE:
        raise LpError(f"{source}: the coefficients' magnitudes sum to {total:g}; a string's cost could overflow "
                      f"(the sum must stay below {MAX_MAGNITUDE:g})")


_HEADER = re.compile(r"(?i)\s*(subject\s+to|such\s+that|s\.t\.|st\.?|minimi[sz]e|minimum|min|maximi[sz]e|maximum|max"
                     r"|bounds?|binaries|binary|bin|generals?|gen|integers?|semi-continuous|semis?|sos|end)(?=\s|$)(.*)")


def _section(line: str) -> tuple[str | None, str]:
    """``(section, the rest of the line)`` when ``line`` starts with a section keyword (CPLEX allows
    content after it on the same line), else ``(None, line)``."""
    match = _HEADER.match(line)
    if match is None:
        return None, line
    word = re.sub(r"\s+", " ", match.group(1).lower())
    return _SECTIONS[word], match.group(2).strip()


def _is_name(token: str) -> bool:
    match = _TOKEN.fullmatch(token)
    return bool(match and match.group("name"))


def _tokens(number: int, line: str, source: str) -> list[tuple[str, str, int]]:
    out, at = [], 0
    while at < len(line):
        match = _TOKEN.match(line, at)
        if match is None or match.end() == at:
            if not line[at:].strip():
                break
            raise LpError(f"{source}, line {number}: cannot read {line[at:].strip()[:30]!r}")
        kind = match.lastgroup
        out.append((kind, match.group(kind), number))
        at = match.end()
    return out


def _objective(lines, index: dict, source: str):
    """``(Q, q, c)`` of the objective's terms: ``[+|−] [coef] name``, ``[+|−] coef`` and a bracketed
    part of ``coef name * name`` or ``coef name ^ 2`` terms, halved by a ``/2`` after it."""
    n = len(index)
    if n == 0:
        raise LpError(f"{source}: no binary variables (a QUBO's variables go in a Binaries section)")
    tokens = [t for number, line in lines for t in _tokens(number, line, source)]
    if len(tokens) >= 2 and tokens[0][0] == "name" and tokens[1][1] == ":":
        tokens = tokens[2:]   # the objective's label
    Q, q, c = np.zeros((n, n)), np.zeros(n), 0.0
    at, inside, bracket = 0, False, []
    last = lines[-1][0] if lines else 0

    def fail(message, k=None):
        number = tokens[k][2] if k is not None and k < len(tokens) else last
        raise LpError(f"{source}, line {number}: {message}")

    def variable(k):
        if k >= len(tokens) or tokens[k][0] != "name":
            fail("a variable name expected", k)
        v = tokens[k][1]
        if v not in index:
            fail(f"variable {v!r} is not declared binary (a QUBO's variables are all in the Binaries section)", k)
        return index[v]

    bracket_sign, expect_term = 1.0, True
    while at < len(tokens):
        kind, value, _ = tokens[at]
        if not expect_term and not (kind == "op" and value in "+-]"):
            fail(f"'{value}': terms are joined by + or −", at)
        sign, signed = 1.0, at
        while at < len(tokens) and tokens[at][0] == "op" and tokens[at][1] in "+-":
            sign *= -1.0 if tokens[at][1] == "-" else 1.0
            at += 1
        if at > signed and at < len(tokens) and tokens[at][1] == "]":
            fail("a sign before ']'", at)
        if at < len(tokens) and tokens[at][1] == "[":
            if inside:
                fail("a '[' inside a quadratic bracket", at)
            inside, bracket_sign, at, expect_term = True, sign, at + 1, True
            continue
        if at < len(tokens) and tokens[at][1] == "]":
            if not inside:
                fail("a ']' without its '['", at)
            inside, at = False, at + 1
            half = at + 1 < len(tokens) and tokens[at][1] == "/" and tokens[at + 1][1] == "2"
            if at < len(tokens) and tokens[at][1] == "/" and not half:
                fail("a quadratic bracket may only be followed by '/2'", at)
            for i, j, v in bracket:
                Q[i, j] += bracket_sign * (v / 2 if half else v)
            bracket, at, expect_term = [], at + (2 if half else 0), False
            continue
        if at >= len(tokens):
            fail("the objective ends with a sign")
        coef = 1.0
        if tokens[at][0] == "num":
            coef, at = float(tokens[at][1]), at + 1
            if at >= len(tokens) or tokens[at][0] != "name":
                if inside:
                    fail("a constant inside a quadratic bracket", at - 1)
                c += sign * coef
                expect_term = False
                continue
        i = variable(at)
        at += 1
        if inside:
            if at < len(tokens) and tokens[at][1] == "^":
                if at + 1 >= len(tokens) or tokens[at + 1][1] != "2":
                    fail("only squares (^2) are quadratic terms", at)
                bracket.append((i, i, sign * coef))
                at += 2
            elif at < len(tokens) and tokens[at][1] == "*":
                bracket.append((i, variable(at + 1), sign * coef))
                at += 2
            else:
                fail("a linear term inside a quadratic bracket", at - 1)
        else:
            if at < len(tokens) and tokens[at][1] in ("*", "^"):
                fail("a quadratic term outside '[ … ]'", at)
            q[i] += sign * coef
        expect_term = False
    if inside:
        fail("a '[' without its ']'")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(q)) and math.isfinite(c)):
        fail("a coefficient is not finite")
    return Q, q, c


def _check_bound(number: int, line: str, index: dict, source: str) -> None:
    """A binary's bound may only restate ``[0, 1]``: ``0 <= x <= 1``, ``x <= 1``, ``x >= 0``."""
    same = {"<": "<=", "=<": "<=", ">": ">=", "=>": ">="}
    raw = _tokens(number, line, source)
    names = [t for k, t, _ in raw if k == "name"]
    if len(names) != 1 or names[0] not in index:
        raise LpError(f"{source}, line {number}: the bound {line!r} is not on one binary variable")
    v = names[0]
    exact = {0.0: "0", 1.0: "1"}   # only the numbers 0 and 1 themselves restate a binary's range
    tokens = [exact.get(float(t), "?") if k == "num" else same.get(t, t) for k, t, _ in raw]
    text = " ".join(tokens)
    allowed = {f"0 <= {v} <= 1", f"{v} <= 1", f"{v} >= 0", f"0 <= {v}", f"1 >= {v}", f"1 >= {v} >= 0"}
    if text not in allowed:
        raise LpError(f"{source}, line {number}: the bound {line!r} narrows or widens the binary {v!r}; a QUBO's "
                      "variables range over {0, 1}")
