"""QUBOs in and out: qiskit-optimization's ``QuadraticProgram`` and LP files.

A quantgraph ``Qubo`` is ``L(b) = bᵀQb + qᵀb + c`` over bits ``b_0 … b_{n−1}``, string index
``Σ b_i 2^i``.  A ``QuadraticProgram`` of binary variables ``x_0 … x_{n−1}`` (in its variable
order) with objective ``Σ_{i≤j} A_ij x_i x_j + Σ a_i x_i + a_0`` is the same function with
``Q = A``, ``q = a``, ``c = a_0``; a maximisation becomes the minimisation of its negation (the
``sense`` is kept, and ``ProgramQubo.objective`` turns a cost back).  Constraints and integer
variables go through qiskit-optimization's ``QuadraticProgramToQubo`` only with a stated
``penalty``; continuous variables are refused.

``read_lp`` parses the LP files that describe a QUBO (the CPLEX LP format that docplex and
qiskit-optimization write): one objective (``Minimize``/``Maximize``, an optional ``label:``,
linear terms ``3 x``, ``3x``, ``3 * x``, a constant, and ``[ … ]`` or ``[ … ]/2`` quadratic parts of
``4 x * y`` and ``2 x ^ 2`` terms), no constraints, every variable binary (a ``Binaries`` section,
bounds that restate ``[0, 1]`` at most; ``Subject To``, ``Generals``, ``Semi-Continuous`` and
``SOS`` sections may be present when empty).  The variables take the order of the ``Binaries``
section, which is the order those writers use.  It needs neither CPLEX nor docplex.

What an LP file may hold, and what is refused with its line and column:

* Lines end at ``\\n``, ``\\r\\n`` or ``\\r`` only; a backslash starts a comment, to the end of the
  line.  Outside comments the file is printable ASCII, spaces and tabs (CPLEX's names are ASCII):
  any other character (a form feed, ``U+0085``, a non-ASCII letter) is refused, never taken for a
  line break, a space or part of a name.  Comments may hold anything.
* Files are read as bytes: a UTF-8 byte-order mark is skipped, and outside comments the text must be
  ASCII, so no encoding question arises there (a non-ASCII character or a byte that is not UTF-8 is
  refused with its line, column and byte offset); the bytes of comments are never decoded (docplex
  writes them in ISO-8859-1).  A UTF-16 or UTF-32 file is refused.
* Numbers are ASCII digits with an optional fraction and exponent (``3``, ``.5``, ``5.``,
  ``1.5e-3``); ``1e``, ``2example`` (a number glued to a name starting with ``e``), ``1_000`` and
  numbers beyond a float's range are refused.
* Names follow ``lp_name_problem``: ASCII letters, digits and ``!"#$%&(),.;?@_`'{}|~``, not starting
  with a digit or a period, at most 255 characters, not an LP keyword, not exponent-like (``e``,
  ``e9``, ``E8cats``, ``eels``).
"""

from __future__ import annotations

import math
import os
import re
import unicodedata
from decimal import Decimal
from pathlib import Path
from typing import NamedTuple

import numpy as np

from quantgraph._checks import (MEMORY_VARIABLE, QUBO_SMALLEST, QUBO_TINY_REASON, SMALLEST_NORMAL, check_int,
                                check_number, format_bytes, memory_limit_bytes)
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

    def objective(self, cost) -> float:
        """The program's objective value (a float) of a string of QUBO cost ``cost`` (a finite real
        number: Python, numpy or a 0-d array)."""
        cost = check_number("cost", cost)
        return -cost if self.maximize else cost

    def assignment(self, index) -> dict:
        """``{name: 0 or 1}`` of string ``index`` (an integer in ``0 … 2**n − 1``, Python, numpy or a 0-d
        array; bit ``i`` is ``(index >> i) & 1``)."""
        n = len(self.names)
        index = check_int("index", index, 0, 2**n - 1)
        return {name: (index >> i) & 1 for i, name in enumerate(self.names)}


def to_quadratic_program(qubo, names=None, name: str = "quantgraph"):
    """A ``QuadraticProgram`` of binary variables (``names``, default ``x0 … x{n−1}``) minimising
    the QUBO: linear ``q_i + Q_ii`` (``b_i² = b_i``), quadratic ``Q_ij + Q_ji`` for ``i < j``, constant
    ``c``.

    The names must survive an LP file unchanged, so that ``read_lp`` of the program's LP text
    (``export_as_lp_string``, ``write_to_lp_file``) gives them back exactly: each must pass
    ``lp_name_problem`` and must not start with ``e``, ``E`` or ``~`` (docplex's LP writer renames
    those).  ``name``, the program's name, is printable ASCII (docplex writes it into a comment
    line)."""
    qo = require("qiskit_optimization", "optimization", "to_quadratic_program")
    if not isinstance(name, str):
        raise TypeError(f"name must be a str (the program's name), got {type(name).__name__} {name!r}")
    if not all(" " <= ch <= "~" for ch in name):
        raise ValueError(f"name must be printable ASCII (docplex writes it into a comment line of the LP "
                         f"text, where a line break or another character would break or rename it), got {name!r}")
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
    for v in names:
        why = lp_name_problem(v)
        if why is None and v[0] in "eE~":
            why = f"docplex's LP writer renames a name that starts with {v[0]!r} (e and E to _e…, ~ to x1, x2, …)"
        if why is not None:
            raise ValueError(f"names must survive an LP file unchanged, and {v[:40]!r} does not: {why}")
    program = qo.QuadraticProgram(name)
    for v in names:
        program.binary_var(v)
    upper = np.triu(Q + Q.T, 1)
    quadratic = {(names[i], names[j]): float(upper[i, j]) for i, j in zip(*np.nonzero(upper))}
    linear = {names[i]: float(v) for i, v in enumerate(q + np.diag(Q)) if v != 0}
    program.minimize(constant=float(c), linear=linear, quadratic=quadratic)
    return program


def from_quadratic_program(program, penalty=None) -> ProgramQubo:
    """The ``ProgramQubo`` of a ``QuadraticProgram``.  A program with constraints or integer
    variables is converted by ``QuadraticProgramToQubo(penalty)`` when ``penalty`` (a finite
    number > 0: Python, numpy or a 0-d array; not a bool) is given and refused otherwise; continuous
    variables are refused, and so are more than ``MAX_LP_VARIABLES`` binaries after conversion."""
    qo = require("qiskit_optimization", "optimization", "from_quadratic_program")
    if not isinstance(program, qo.QuadraticProgram):
        raise TypeError(f"program must be a qiskit_optimization.QuadraticProgram, got {type(program).__name__}")
    if penalty is not None:
        penalty = check_number("penalty", penalty, low=0.0, low_open=True)
    kinds = {v.name: v.vartype.name for v in program.variables}
    continuous = [v for v, k in kinds.items() if k == "CONTINUOUS"]
    if continuous:
        raise ValueError(f"program has continuous variables ({', '.join(continuous[:5])}): a QUBO takes binary "
                         "variables (integers with a penalty); continuous ones have no exact binary form")
    if not kinds:
        raise ValueError("program has no variables")
    narrowed = [f"{v.name} in [{v.lowerbound:g}, {v.upperbound:g}]" for v in program.variables
                if v.vartype.name == "BINARY" and (v.lowerbound, v.upperbound) != (0, 1)]
    if narrowed:   # the QUBO would search both values of a bit the program fixes
        raise ValueError(f"program has binary variables with bounds other than [0, 1] ({', '.join(narrowed[:5])}): "
                         "a QUBO searches both values of every bit; substitute a fixed bit's value, or make it a "
                         "constraint and pass penalty=P")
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
        from qiskit_optimization.converters import QuadraticProgramToQubo

        converter = QuadraticProgramToQubo(penalty=penalty)
        try:
            program = converter.convert(program)   # a minimisation: a maximised objective is negated
        except qo.QiskitOptimizationError as err:
            raise ValueError(f"qiskit-optimization cannot fold this program into a QUBO: {err}") from None
    elif penalty is not None:
        raise ValueError("penalty= is for a program with constraints or integer variables; this one is a QUBO")
    n = program.get_num_vars()
    if n > MAX_LP_VARIABLES:   # before the dense (n, n) matrix is made
        raise ValueError(f"program has {n} binary variables{' after conversion' if converter else ''}, more than "
                         f"{MAX_LP_VARIABLES}; a QUBO window is searched over at most 44 bits (streamed) and held "
                         "as a dense matrix")
    objective = program.objective
    sign = -1.0 if objective.sense.name == "MAXIMIZE" else 1.0
    A = np.asarray(objective.quadratic.to_array(), float)
    a = np.asarray(objective.linear.to_array(), float)
    A = A if A.size else np.zeros((n, n))
    _check_magnitude(A, a, float(objective.constant), "program", [v.name for v in program.variables])
    qubo = make_qubo(sign * A, sign * a, sign * float(objective.constant))
    return ProgramQubo(qubo, [v.name for v in program.variables], maximize, penalty, converter)


# ---- LP files -----------------------------------------------------------------------------------

_SECTIONS = {
    "minimize": "min", "minimise": "min", "minimum": "min", "min": "min",
    "maximize": "max", "maximise": "max", "maximum": "max", "max": "max",
    "subject to": "st", "such that": "st", "st": "st", "s.t.": "st", "st.": "st",
    "lazy constraints": "st", "user cuts": "st",
    "bounds": "bounds", "bound": "bounds",
    "binaries": "bin", "binary": "bin", "bin": "bin",
    "generals": "gen", "general": "gen", "gen": "gen", "integers": "gen", "integer": "gen",
    "semi-continuous": "semi", "semis": "semi", "semi": "semi", "sos": "sos",
    "end": "end",
}
_HEADER = re.compile(r"(subject[ \t]+to|such[ \t]+that|lazy[ \t]+constraints|user[ \t]+cuts|s\.t\.|st\.?"
                     r"|minimi[sz]e|minimum|min|maximi[sz]e|maximum|max|bounds?|binaries|binary|bin|generals?|gen"
                     r"|integers?|semi-continuous|semis?|sos|end)(?=[ \t]|$)", re.IGNORECASE | re.ASCII)
# CPLEX's variable names: ASCII letters, digits and these symbols (and '|', which docplex writes), not
# starting with a digit or a period.
NAME_SYMBOLS = "!\"#$%&(),.;?@_`'{}|~"
_NAME = r"[A-Za-z_!\"#$%&(),;?@`'{}|~][A-Za-z0-9_!\"#$%&(),.;?@`'{}|~]*"
_TOKEN = re.compile(r"(?P<num>(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?)"
                    r"|(?P<op><=|>=|=<|=>|[-+*/^\[\]:<>=])"
                    rf"|(?P<name>{_NAME})", re.ASCII)
_NAME_ONLY = re.compile(_NAME, re.ASCII)
_EXPONENT_LIKE = re.compile(r"[eE](?:[0-9eE]|$)")   # CPLEX: e or E alone, or followed by a digit or an e
MAX_NAME_LENGTH = 255   # CPLEX truncates longer names
_KEYWORDS = frozenset(w for w in _SECTIONS if " " not in w) | {"subject", "such", "free", "inf", "infinity"}
_LINE_BREAK = re.compile(r"\r\n|\r|\n")
_NOT_LP_TEXT = re.compile(r"[^\t\x20-\x7e]")   # outside comments an LP file is printable ASCII and tabs
_ALLOWED_TEXT = ("an LP file holds printable ASCII (names of ASCII letters, digits and "
                 f"{NAME_SYMBOLS}), spaces and tabs outside its comments")


class LpError(ValueError):
    """An LP file that does not parse, or that is not an unconstrained binary program."""


class _Token(NamedTuple):
    kind: str   # "num", "op", "name", or (in a bound) "kw" for inf, infinity, free
    text: str
    line: int
    column: int   # 1-based, in characters of the line


def lp_name_problem(name: str) -> str | None:
    """Why ``name`` is not a variable name that an LP file holds unambiguously (``None`` if it is):
    ASCII letters, digits and ``NAME_SYMBOLS``, not starting with a digit or a period; at most 255
    characters; not an LP keyword (``st``, ``bounds``, ``free``, ``inf``, …, any case); not ``e``
    or ``E`` alone or followed by a digit or another ``e`` (CPLEX reads those as exponents)."""
    if not _NAME_ONLY.fullmatch(name):
        bad = next((ch for ch in name if not _NAME_ONLY.fullmatch("x" + ch)), None)
        what = (f"its character {bad!r} (U+{ord(bad):04X}) is not allowed" if bad is not None
                else "it is empty" if not name else f"it starts with {name[0]!r}")
        return (f"{what}: an LP name is ASCII letters, digits and {NAME_SYMBOLS}, and starts with neither "
                "a digit nor a period")
    if len(name) > MAX_NAME_LENGTH:
        return f"it has {len(name)} characters; CPLEX truncates LP names to {MAX_NAME_LENGTH}"
    if name.lower() in _KEYWORDS:
        return "it is an LP keyword (a section header or a bound's free/inf), which readers take for that"
    if _EXPONENT_LIKE.match(name):
        return "CPLEX reserves e or E alone or followed by a digit or another e for exponents (as in 2e3)"
    return None


def read_lp(path) -> ProgramQubo:
    """The ``ProgramQubo`` of an LP file (see the module docstring); ``LpError`` names the line
    (and column, and byte offset) of what does not parse and says why a program that is not a QUBO
    is refused.

    Examples:
        ``3 x y − x − 2 y + 0.5`` over binaries ``x`` (bit 0) and ``y`` (bit 1):

        >>> from pathlib import Path
        >>> import quantgraph as qg
        >>> from quantgraph.interop import read_lp
        >>> _ = Path("tiny.lp").write_text('''Minimize
        ...  obj: - x - 2 y + [ 6 x * y ]/2 + 0.5
        ... Binaries
        ...  x y
        ... End
        ... ''')
        >>> program = read_lp("tiny.lp")
        >>> program.names, program.qubo.Q.tolist(), program.qubo.q.tolist(), float(program.qubo.c)
        (['x', 'y'], [[0.0, 3.0], [0.0, 0.0]], [-1.0, -2.0], 0.5)
        >>> costs = qg.all_costs(program.qubo)
        >>> program.assignment(int(costs.argmin())), program.objective(costs.min())
        ({'x': 0, 'y': 1}, -1.5)

        A ``Maximize`` program becomes the minimisation of its negation, and ``objective`` turns
        a cost back:

        >>> _ = Path("max.lp").write_text('''Maximize
        ...  obj: x + 2 y - [ 6 x * y ]/2
        ... Binaries
        ...  x y
        ... End
        ... ''')
        >>> program = read_lp("max.lp")
        >>> costs = qg.all_costs(program.qubo)
        >>> program.maximize, program.assignment(int(costs.argmin())), program.objective(costs.min())
        (True, {'x': 0, 'y': 1}, 2.0)
    """
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"path must be a file path (str or os.PathLike), got {type(path).__name__} {path!r}")
    path = Path(path)
    shown = str(path) if str(path).isprintable() else repr(str(path))
    try:
        if path.exists() and not path.is_file():   # a FIFO blocks, a device reads without end
            raise LpError(f"the LP file {shown} is not a regular file (a folder, FIFO or device): pass an LP file")
        _check_text_size(path.stat().st_size, shown)   # before reading it
        data = path.read_bytes()
    except (OSError, ValueError) as err:   # ValueError: a NUL in the path
        if isinstance(err, LpError):
            raise
        raise LpError(f"cannot read the LP file {str(path)!r}: {getattr(err, 'strerror', None) or err}") from None
    return parse_lp(data, shown)


def parse_lp(text, source: str = "<string>") -> ProgramQubo:
    """``read_lp`` of the LP text ``text``: a ``str``, or ``bytes`` as in a file (UTF-8, with or
    without a byte-order mark; the bytes of comments are not decoded).  ``source`` names it in errors."""
    if not isinstance(source, str):
        raise TypeError(f"source must be a str naming the text in errors, got {type(source).__name__}")
    if isinstance(text, (bytes, bytearray, memoryview)):
        data = bytes(text)
        if data.startswith((b"\xff\xfe", b"\xfe\xff")):
            raise LpError(f"{source}: the file starts with a UTF-16 or UTF-32 byte-order mark; an LP file is "
                          "ASCII (or UTF-8) text: save it as UTF-8")
        base = 3 if data.startswith(b"\xef\xbb\xbf") else 0   # a UTF-8 byte-order mark
        return _parse(data[base:].decode("utf-8", "surrogateescape"), source, base)
    if not isinstance(text, str):
        raise TypeError(f"text must be the LP file's text (str or bytes), got {type(text).__name__}")
    return _parse(text[1:] if text.startswith("\ufeff") else text, source, None)


def _lines(text: str):
    """``(number, offset, line)`` of each line: lines end at ``\\n``, ``\\r\\n`` or ``\\r`` only."""
    at, number = 0, 1
    for match in _LINE_BREAK.finditer(text):
        yield number, at, text[at:match.start()]
        at, number = match.end(), number + 1
    yield number, at, text[at:]


_CONTROL_NAMES = {"\x00": "null", "\x0b": "vertical tab", "\x0c": "form feed", "\x1c": "file separator",
                  "\x1d": "group separator", "\x1e": "record separator", "\x1f": "unit separator",
                  "\x7f": "delete", "\x85": "next line"}


def _bad_character(text: str, source: str, number: int, offset: int, column: int, base) -> LpError:
    ch = text[offset + column]
    if 0xDC80 <= ord(ch) <= 0xDCFF:   # an undecodable byte, kept by surrogateescape
        what = f"the byte 0x{ord(ch) - 0xDC00:02X}, which is not valid UTF-8,"
    else:
        label = _CONTROL_NAMES.get(ch) or unicodedata.name(ch, "").lower() or (
            "a control character" if unicodedata.category(ch) == "Cc" else "unnamed")
        what = f"the character {ch!r} (U+{ord(ch):04X}, {label})"
    where = f"line {number}, column {column + 1}"
    if base is not None:
        where += f", byte offset {base + len(text[:offset + column].encode('utf-8', 'surrogateescape'))}"
    return LpError(f"{source}, {where}: {what} is not allowed outside a comment: {_ALLOWED_TEXT}, and its "
                   r"lines end at \n, \r\n or \r")


BYTES_PER_CHARACTER = 100   # what parsing holds per character of LP text, at most (its tokens as objects)


def _check_text_size(characters: int, source: str) -> None:
    need, limit = characters * BYTES_PER_CHARACTER, memory_limit_bytes()
    if need > limit:
        raise LpError(f"{source}: {characters} characters of LP text would take about {format_bytes(need)} to "
                      f"parse ({BYTES_PER_CHARACTER} bytes a character); the limit is {format_bytes(limit)} (half "
                      f"the RAM, or {MEMORY_VARIABLE}); at most {limit // BYTES_PER_CHARACTER} characters fit")


def _parse(text: str, source: str, base) -> ProgramQubo:
    _check_text_size(len(text), source)
    section, sense, objective = None, None, []
    bounds, binaries = [], []
    for number, offset, raw in _lines(text):
        content = raw.split("\\", 1)[0]   # a backslash starts a comment, to the end of the line
        bad = _NOT_LP_TEXT.search(content)
        if bad is not None:
            raise _bad_character(text, source, number, offset, bad.start(), base)
        shown = content.strip(" \t")
        if not shown:
            continue
        start = len(content) - len(content.lstrip(" \t"))
        if section == "end":
            raise LpError(f"{source}, line {number}: {shown!r} after End (only comments and blank lines may follow)")
        header = _HEADER.match(content, start)
        if header is not None:
            head = _SECTIONS[re.sub(r"[ \t]+", " ", header.group(1).lower())]
            if head in ("min", "max"):
                if sense is not None:
                    raise LpError(f"{source}, line {number}: a second objective section ({shown!r}); an LP file "
                                  "has one objective")
                sense = head
            elif section is None:
                raise LpError(f"{source}, line {number}: {shown!r} before the objective section (Minimize or "
                              "Maximize)")
            section, start = head, header.end()
            if not content[start:].strip(" \t"):
                continue
        if section is None:
            raise LpError(f"{source}, line {number}: {shown!r} before the objective section (Minimize or "
                          "Maximize)")
        rest = content[start:].strip(" \t")
        if section == "end":
            raise LpError(f"{source}, line {number}: {rest!r} after End (on its line)")
        if section in ("min", "max"):
            objective.append((number, content, start))
        elif section == "st":
            raise LpError(f"{source}, line {number}: a constraint ({rest!r}): an LP file with constraints "
                          "is not a QUBO (fold them in with qiskit-optimization's QuadraticProgramToQubo and a "
                          "stated penalty: from_quadratic_program(program, penalty=P))")
        elif section in ("gen", "semi", "sos"):
            raise LpError(f"{source}, line {number}: {rest!r} in a General, Semi-Continuous or SOS section: the "
                          "program has integer, semi-continuous or SOS variables, not a QUBO's binaries (convert "
                          "it to a QuadraticProgram with qiskit-optimization and pass penalty= to "
                          "from_quadratic_program); such a section may only be empty")
        elif section == "bounds":
            bounds.append((number, content, start))
        elif section == "bin":
            for token in _tokens(number, content, source, start):
                if token.kind != "name":
                    raise LpError(f"{source}, line {number}, column {token.column}: {token.text!r} in the "
                                  "Binaries section, which lists variable names")
                binaries.append(token)
    if sense is None:
        raise LpError(f"{source}: no objective section (Minimize or Maximize)")
    index: dict = {}
    for token in binaries:
        if token.text in index:
            raise LpError(f"{source}, line {token.line}, column {token.column}: binary {token.text!r} declared "
                          "twice")
        if len(index) == MAX_LP_VARIABLES:
            raise LpError(f"{source}, line {token.line}: more than {MAX_LP_VARIABLES} binaries; a QUBO window is "
                          "searched over at most 44 bits (streamed) and held as a dense matrix")
        index[token.text] = len(index)
    names = list(index)
    Q, q, c = _objective(objective, index, source)
    for number, content, start in bounds:
        _check_bound(number, content, start, index, source)
    _check_magnitude(Q, q, c, source, names)
    return ProgramQubo(make_qubo(Q if sense == "min" else -Q, q if sense == "min" else -q,
                                 c if sense == "min" else -c), names, sense == "max")


MAX_LP_VARIABLES = 4096
MAX_MAGNITUDE = 1e300   # Σ|coefficients| below this: no string's cost overflows


def _check_magnitude(Q, q, c, source: str, names: list) -> None:
    """Refuse NaN, a sum of magnitudes that could overflow a cost, and a nonzero coefficient below
    ``QUBO_SMALLEST`` (``2**-970``: ``check_qubo_coefficients``, whose costs could be subnormal, which XLA
    flushes to 0 on CPU), named by its variables."""
    for label, part in (("the coefficient of", q), ("the coefficient of", Q), ("the constant", np.asarray(c))):
        small = (part != 0) & (np.abs(part) < QUBO_SMALLEST)
        if small.any():
            at = tuple(int(i) for i in np.argwhere(small)[0])
            what = label if not at else f"{label} {' * '.join(names[i] for i in at)}"
            v = float(part[at])
            raise LpError(f"{source}: {what} is {v!r}, {'subnormal' if abs(v) < SMALLEST_NORMAL else 'tiny'} "
                          f"(nonzero, magnitude below 2**-970 ≈ {QUBO_SMALLEST:.3g}): {QUBO_TINY_REASON}")
    with np.errstate(over="ignore", invalid="ignore"):
        total = float(np.abs(Q).sum() + np.abs(q).sum() + abs(c))
    if math.isnan(total):
        raise LpError(f"{source}: a coefficient of the objective is NaN")
    if not total < MAX_MAGNITUDE:
        raise LpError(f"{source}: the coefficients' magnitudes sum to {total:g}; a string's cost could overflow "
                      f"(the sum must stay below {MAX_MAGNITUDE:g})")


def _tokens(number: int, line: str, source: str, start: int = 0, bound: bool = False) -> list[_Token]:
    """The tokens of ``line[start:]`` (comment already cut): numbers (ASCII digits, an optional
    fraction and exponent: ``3``, ``.5``, ``5.``, ``1.5e-3``), the operators ``+ - * / ^ [ ] : < <= =<
    > >= => =``, and names (``lp_name_problem``); in a bound, ``inf``, ``infinity`` and ``free``."""
    out, at = [], start
    where = f"{source}, line {number}, column"
    while True:
        while at < len(line) and line[at] in " \t":
            at += 1
        if at >= len(line):
            return out
        match = _TOKEN.match(line, at)
        if match is None:
            raise LpError(f"{where} {at + 1}: cannot read {line[at:at + 30].rstrip(' ')!r}: an LP file holds "
                          "numbers, names and the operators + - * / ^ [ ] : < <= > >= =")
        kind, text, end = match.lastgroup, match.group(), match.end()
        glued = _NAME_ONLY.match(line, end)
        if kind == "num":
            if glued and glued.group()[0] in "eE":
                raise LpError(f"{where} {at + 1}: {line[at:glued.end()]!r} is neither a number nor a coefficient "
                              "and a name: an exponent needs digits (2e3, 1.5E-2), and a name starting with e "
                              "or E needs a space before it")
            if glued and glued.group()[0] == "_" and glued.group()[1:2].isdigit():
                raise LpError(f"{where} {at + 1}: {line[at:glued.end()]!r}: LP numbers have no digit separators "
                              "(write 1000, not 1_000)")
            if not math.isfinite(float(text)):
                raise LpError(f"{where} {at + 1}: the number {text!r} overflows a float (its magnitude must "
                              "stay below 1.8e308)")
        elif kind == "name":
            if bound and text.lower() in ("inf", "infinity", "free"):
                kind = "kw"
            else:
                why = lp_name_problem(text)
                if why is not None:
                    raise LpError(f"{where} {at + 1}: {text[:40]!r} is not a usable variable name: {why}")
        out.append(_Token(kind, text, number, at + 1))
        at = end


def _objective(lines, index: dict, source: str):
    """``(Q, q, c)`` of the objective's terms: ``[+|−]… [coef [*]] name``, ``[+|−]… coef`` and
    bracketed parts ``[ … ]`` of ``coef [*] name * name`` or ``coef [*] name ^ 2`` terms, halved by
    a ``/2`` (or ``/2.0``) after the ``]``.  Signs multiply (``+ -x`` is ``−x``)."""
    n = len(index)
    if n == 0:
        raise LpError(f"{source}: no binary variables (a QUBO's variables go in a Binaries section)")
    tokens = [t for number, line, start in lines for t in _tokens(number, line, source, start)]
    if len(tokens) >= 2 and tokens[0].kind == "name" and tokens[1].text == ":" and tokens[0].line == tokens[1].line:
        tokens = tokens[2:]   # the objective's label
    Q, q, c = np.zeros((n, n)), np.zeros(n), 0.0
    last = lines[-1][0] if lines else 0

    def fail(message, k=None):
        if k is not None and k < len(tokens):
            raise LpError(f"{source}, line {tokens[k].line}, column {tokens[k].column}: {message}")
        raise LpError(f"{source}, line {last}: {message}")

    def text(k):
        return tokens[k].text if k < len(tokens) else None

    def variable(k):
        if k >= len(tokens) or tokens[k].kind != "name":
            fail("a variable name expected" + (f", got {tokens[k].text!r}" if k < len(tokens) else
                                               " at the end of the objective"), k)
        v = tokens[k].text
        if v not in index:
            fail(f"variable {v!r} is not declared binary (a QUBO's variables are all in the Binaries section)", k)
        return index[v]

    def two(k, after):
        if k >= len(tokens) or tokens[k].kind != "num" or float(tokens[k].text) != 2.0:
            fail(f"{after} may only be followed by 2" + (f", got {tokens[k].text!r}" if k < len(tokens) else ""), k)

    at, inside, bracket, bracket_sign, expect_term = 0, False, [], 1.0, True
    while at < len(tokens):
        if not expect_term and text(at) not in ("+", "-", "]"):
            fail(f"{text(at)!r}: terms are joined by + or −", at)
        sign, signed = 1.0, at
        while text(at) in ("+", "-"):
            sign *= -1.0 if text(at) == "-" else 1.0
            at += 1
        if at >= len(tokens):
            fail("the objective ends with a sign")
        if text(at) == "[":
            if inside:
                fail("a '[' inside a quadratic bracket", at)
            inside, bracket_sign, at, expect_term = True, sign, at + 1, True
            continue
        if text(at) == "]":
            if at > signed:
                fail("a sign before ']'", at)
            if not inside:
                fail("a ']' without its '['", at)
            inside, at, half = False, at + 1, False
            if text(at) == "/":
                two(at + 1, "a quadratic bracket's '/' (CPLEX's [ … ]/2 halves the bracket)")
                half, at = True, at + 2
            for i, j, v in bracket:
                Q[i, j] += bracket_sign * (v / 2 if half else v)
            bracket, expect_term = [], False
            continue
        coef = 1.0
        if tokens[at].kind == "num":
            coef, at = float(tokens[at].text), at + 1
            if coef == 0 and any(d in "123456789" for d in tokens[at - 1].text.lower().split("e")[0]):
                fail(f"the coefficient {tokens[at - 1].text!r} is nonzero but rounds to 0 in float64 (a nonzero "
                     f"coefficient below 2**-970 ≈ {QUBO_SMALLEST:.3g} is refused): {QUBO_TINY_REASON}", at - 1)
            if text(at) == "*":
                at += 1
                if at >= len(tokens) or tokens[at].kind != "name":
                    fail("a variable name expected after '*'", at)
            elif at >= len(tokens) or tokens[at].kind != "name":
                if inside:
                    fail("a constant inside a quadratic bracket", at - 1)
                c += sign * coef
                expect_term = False
                continue
        i = variable(at)
        at += 1
        if inside:
            if text(at) == "^":
                two(at + 1, "'^' (only squares are quadratic terms)")
                bracket.append((i, i, sign * coef))
                at += 2
            elif text(at) == "*":
                bracket.append((i, variable(at + 1), sign * coef))
                at += 2
            else:
                fail("a linear term inside a quadratic bracket", at - 1)
        else:
            if text(at) in ("*", "^"):
                fail("a quadratic term outside '[ … ]'", at)
            q[i] += sign * coef
        expect_term = False
    if inside:
        fail("a '[' without its ']'")
    if not (np.all(np.isfinite(Q)) and np.all(np.isfinite(q)) and math.isfinite(c)):
        fail("the coefficients overflow a float when summed")
    return Q, q, c


_BOUND_FORMS = "'0 <= x <= 1', 'x <= 1', 'x >= 0', '0 <= x' or '1 >= x >= 0'"


def _check_bound(number: int, line: str, start: int, index: dict, source: str) -> None:
    """A binary's bound may only restate ``[0, 1]`` (CPLEX's default lower bound is 0): ``0 <= x <= 1``,
    ``x <= 1``, ``x >= 0``, ``1 >= x >= 0``, … with ``<``/``=<`` for ``<=``, ``>``/``=>`` for
    ``>=``, and any spelling of the numbers 0 and 1 themselves (``-0``, ``1.0``, ``+1e0``; compared as
    decimals, so ``1e-400`` is not 0 and ``1.00000000000000001`` is not 1)."""
    shown = line[start:].strip(" \t")
    same = {"<": "<=", "=<": "<=", ">": ">=", "=>": ">="}
    items, k, raw = [], 0, _tokens(number, line, source, start, bound=True)
    while k < len(raw):   # fold signs into the numbers (and infinities) they precede
        sign = 1.0
        while k < len(raw) and raw[k].text in ("+", "-") and k + 1 < len(raw) and \
                (raw[k + 1].kind == "num" or raw[k + 1].text.lower() in ("inf", "infinity", "+", "-")):
            sign *= -1.0 if raw[k].text == "-" else 1.0
            k += 1
        token = raw[k]
        if token.kind == "num" or (token.kind == "kw" and token.text.lower() != "free"):
            value = Decimal(token.text if token.kind == "num" else "Infinity")   # exact: 1e-400 is not 0
            items.append(("num", value if sign > 0 else -value))
        elif token.kind == "name":
            items.append(("var", token.text))
        elif token.kind == "kw":
            items.append(("free", token.text))
        elif token.text in ("<=", ">=", "=") or token.text in same:
            items.append(("rel", same.get(token.text, token.text)))
        else:
            raise LpError(f"{source}, line {number}, column {token.column}: {token.text!r} in the bound {shown!r}; "
                          f"a bound is one of {_BOUND_FORMS} (on a binary)")
        k += 1
    variables = [v for kind, v in items if kind == "var"]
    if len(variables) != 1 or variables[0] not in index:
        raise LpError(f"{source}, line {number}: the bound {shown!r} is not on one binary variable")
    v = variables[0]
    kinds = [kind for kind, _ in items]
    low, high = Decimal(0), Decimal(1)
    if kinds == ["var", "free"]:
        low, high = Decimal("-Infinity"), Decimal("Infinity")
    elif kinds in (["var", "rel", "num"], ["num", "rel", "var"], ["num", "rel", "var", "rel", "num"]):
        if len(items) == 5 and (items[1][1] != items[3][1] or items[1][1] == "="):
            raise LpError(f"{source}, line {number}: the bound {shown!r} mixes its senses; a two-sided bound "
                          "reads 'l <= x <= u' or 'u >= x >= l'")
        flip = {"<=": ">=", ">=": "<=", "=": "="}
        pairs = [(items[1][1], items[2][1])] if kinds[0] == "var" else \
                [(flip[items[1][1]], items[0][1])] + ([(items[3][1], items[4][1])] if len(items) == 5 else [])
        for relation, value in pairs:
            if relation in ("<=", "="):
                high = value
            if relation in (">=", "="):
                low = value
    else:
        raise LpError(f"{source}, line {number}: the bound {shown!r} is not of the form {_BOUND_FORMS}")
    if not (low == 0 and high == 1):
        raise LpError(f"{source}, line {number}: the bound {shown!r} narrows or widens the binary {v!r}; a QUBO's "
                      f"variables range over {{0, 1}} (a bound may restate it: {_BOUND_FORMS})")
