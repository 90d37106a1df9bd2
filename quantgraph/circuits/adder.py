"""The adder oracle: ``(−1)^[L̃(b) < τ]`` by reversible integer arithmetic (Toffoli, CNOT, X).

An ``m``-qubit two's-complement value register ``y`` (``m = value_register_width``, sign
last) is set to ``w − τ`` by ``X`` gates; each nonzero linear term adds ``v_j`` controlled
by ``b_j``; each nonzero pair term computes ``a = b_i ∧ b_j`` into an AND ancilla, adds
``U_ij`` controlled by ``a`` and uncomputes ``a``; ``Z`` on the sign qubit marks
``L̃ − τ < 0``; then everything is undone in reverse, so every ancilla returns to ``|0⟩``.

**Controlled constant adder** ``y ← y + q·k mod 2^m``: a ripple-carry chain with the
constant's bits known classically, the carries ``c_{i+1} = maj(y_i, q·k_i, c_i)`` held in
``m − 1`` clean carry qubits (Cuccaro's majority, written as in Gidney's adder:
``c_{i+1} = c_i ⊕ (y_i ⊕ c_i)(q ⊕ c_i)``), computed upwards and uncomputed downwards
while the sum bits are written.  The bits below the constant's lowest set bit ``t`` are
untouched, so over the ``L = m − t`` bits it acts on it costs exactly ``2(L − 1)``
Toffolis and ``8·ones + zeros + 2 + top`` CNOTs (``ones``/``zeros``: the set/unset bits of
``k`` strictly between bit ``t`` and the sign bit, ``top``: the sign bit of ``k``); ``L = 1``
is one CNOT.  Loading the constant by CNOTs into an ``m``-qubit register for Qiskit's
``CDKMRippleCarryAdder(m, kind="fixed")`` would cost ``2m`` Toffolis per addition on ``m + 1``
ancillas (that register and a carry-in); this chain needs no addend register, ``m − 1``
ancillas, and its counts are a closed form in the constants.

**Diffusion** ``H X (C^{n−1}Z) X H``: ``C^{n−1}Z`` is an AND ladder into ``n − 3`` clean
ancillas (the carries, the AND ancilla and the value register, all ``|0⟩`` after the oracle),
one ``CCZ``, and the ladder undone: ``2n − 5`` Toffolis for ``n ≥ 3`` (``CZ``, ``Z`` below).

Layout: keys ``0 … n−1``, value ``n … n+m−1``, carries ``c_1 … c_{m−1}``, the AND ancilla,
and ``max(0, n − 3 − 2m)`` extra ladder qubits: ``n + 2m`` in all on any window of interest.

Every Toffoli but the diffusion's ``CCZ`` either computes an AND into a clean qubit or
exactly uncomputes one, so Gidney's logical AND (4 T, uncomputed by a measurement and a
classically controlled ``CZ``, 0 T) applies to all of them.
"""

from __future__ import annotations

from typing import NamedTuple

from quantgraph.circuits.integer import IntegerQubo, value_register_width


class GateCounts(NamedTuple):
    """Exact gate counts of a circuit part.

    ``toffolis``: Toffoli gates (the diffusion's ``CCZ`` counted as one); ``cnots``: CNOTs once
    lowered to ``{ccx, cx, rz, h, x}`` (``CZ`` = one CNOT); ``t_count``: 7 T per Toffoli (the
    ancilla-free Clifford+T Toffoli); ``t_count_and``: with Gidney's logical AND, 4 T per
    computed AND, 0 per uncomputed one, 7 per ``CCZ``; ``qubits``: logical qubits of the circuit.
    """

    toffolis: int
    cnots: int
    t_count: int
    t_count_and: int
    qubits: int


class AdderCounts(NamedTuple):
    """``GateCounts`` of one adder-oracle call, one diffusion and one Grover iteration (their sum)."""

    oracle: GateCounts
    diffusion: GateCounts
    iteration: GateCounts


class _Layout(NamedTuple):
    n: int
    m: int

    @property
    def value(self) -> list[int]:
        return list(range(self.n, self.n + self.m))

    @property
    def carries(self) -> list[int]:   # c_1 … c_{m−1}
        return list(range(self.n + self.m, self.n + 2 * self.m - 1))

    @property
    def and_qubit(self) -> int:
        return self.n + 2 * self.m - 1

    @property
    def qubits(self) -> int:
        return self.n + 2 * self.m + max(0, self.n - 3 - 2 * self.m)

    @property
    def clean(self) -> list[int]:
        """Qubits at ``|0⟩`` between oracle calls: the diffusion's ladder ancillas."""
        return self.carries + [self.and_qubit] + self.value + list(range(self.n + 2 * self.m, self.qubits))


def _checked(qubo, threshold, value_qubits) -> tuple[int, int]:
    """``(τ, m)`` after the arithmetic oracle's checks."""
    if not isinstance(qubo, IntegerQubo):
        raise TypeError("the adder oracle needs an IntegerQubo: call to_integer(qubo) first, "
                        f"got {type(qubo).__name__}")
    if isinstance(threshold, bool) or not float(threshold).is_integer():
        raise ValueError(f"threshold must be an integer for the adder oracle, got {threshold!r}")
    threshold = int(threshold)
    need = value_register_width(qubo, threshold)
    if value_qubits is None:
        return threshold, need
    if isinstance(value_qubits, bool) or not float(value_qubits).is_integer() or value_qubits < need:
        raise ValueError(f"value_qubits={value_qubits!r} is too small or not an integer: L(b) - threshold "
                         f"spans {[b - threshold for b in qubo.bounds()]}, which needs {need} qubits in two's "
                         "complement; fewer would wrap around and flip the oracle's sign")
    return threshold, int(value_qubits)


def _terms(qubo: IntegerQubo) -> tuple[list[tuple[int, int]], list[tuple[int, int, int]]]:
    """Nonzero linear terms ``(j, v_j)`` and pair terms ``(i, j, U_ij)``, ``i < j``."""
    n = qubo.n_bits
    linear = [(j, int(qubo.v[j])) for j in range(n) if qubo.v[j] != 0]
    pairs = [(i, j, int(qubo.U[i, j])) for i in range(n) for j in range(i + 1, n) if qubo.U[i, j] != 0]
    return linear, pairs


def _add_constant(qc, k: int, control: int, y: list[int], carries: list[int]) -> None:
    """Append ``y ← y + control·k mod 2^m`` (``carries[i−1]`` holds ``c_i``, clean before and after)."""
    m = len(y)
    k %= 1 << m
    if k == 0:
        return
    t = (k & -k).bit_length() - 1          # the lowest set bit: bits below it are untouched
    c = {i: carries[i - 1] for i in range(1, m)}
    if t == m - 1:
        qc.cx(control, y[t])
        return
    for i in range(t, m - 1):              # carries upwards
        if i == t:
            qc.ccx(control, y[i], c[i + 1])
        elif (k >> i) & 1:
            qc.cx(c[i], y[i])
            qc.cx(c[i], control)               # y_i ⊕ c_i and q ⊕ c_i: their AND ⊕ c_i is maj(y_i, q, c_i)
            qc.ccx(y[i], control, c[i + 1])
            qc.cx(c[i], c[i + 1])
            qc.cx(c[i], control)
        else:
            qc.ccx(y[i], c[i], c[i + 1])
    qc.cx(c[m - 1], y[m - 1])              # the sign bit: y ⊕ k ⊕ carry
    if (k >> (m - 1)) & 1:
        qc.cx(control, y[m - 1])
    for i in range(m - 2, t - 1, -1):      # carries uncomputed downwards, sum bits written
        if i == t:
            qc.ccx(control, y[i], c[i + 1])
            qc.cx(control, y[i])
        elif (k >> i) & 1:
            qc.cx(c[i], control)
            qc.cx(c[i], c[i + 1])
            qc.ccx(y[i], control, c[i + 1])
            qc.cx(c[i], control)
            qc.cx(control, y[i])               # y_i ⊕ c_i ⊕ q: the sum bit
        else:
            qc.ccx(y[i], c[i], c[i + 1])
            qc.cx(c[i], y[i])


def _adder_counts(k: int, m: int) -> tuple[int, int]:
    """``(Toffolis, CNOTs)`` of ``_add_constant`` for the constant ``k`` on ``m`` bits."""
    k %= 1 << m
    if k == 0:
        return 0, 0
    t = (k & -k).bit_length() - 1
    if t == m - 1:
        return 0, 1
    middle = [(k >> i) & 1 for i in range(t + 1, m - 1)]
    return 2 * (m - 1 - t), 8 * sum(middle) + (len(middle) - sum(middle)) + 2 + ((k >> (m - 1)) & 1)


def adder_oracle(qubo: IntegerQubo, threshold: int, value_qubits: int | None = None):
    """Phase oracle ``(−1)^[L̃(b) < τ]`` by Toffoli arithmetic on the layout above (ancillas end at ``|0⟩``)."""
    from qiskit import QuantumCircuit

    threshold, m = _checked(qubo, threshold, value_qubits)
    layout = _Layout(qubo.n_bits, m)
    y, carries, a = layout.value, layout.carries, layout.and_qubit
    linear, pairs = _terms(qubo)
    compute = QuantumCircuit(layout.qubits)
    start = (qubo.w - threshold) % (1 << m)
    for i in range(m):
        if (start >> i) & 1:
            compute.x(y[i])
    for j, v in linear:
        _add_constant(compute, v, j, y, carries)
    for i, j, u in pairs:
        compute.ccx(i, j, a)
        _add_constant(compute, u, a, y, carries)
        compute.ccx(i, j, a)
    qc = QuantumCircuit(layout.qubits, name="O_adder")
    qc.compose(compute, inplace=True)
    qc.z(y[m - 1])
    qc.compose(compute.inverse(), inplace=True)
    return qc


def ladder_diffusion(n: int, ancillas: list[int] | None = None, qubits: int | None = None):
    """``2|u⟩⟨u| − I`` on keys ``0 … n−1`` up to a global phase, ``C^{n−1}Z`` as an AND ladder
    into the clean ``ancillas`` (``n − 3`` of them; default ``n … 2n−4``) and one ``CCZ``."""
    from qiskit import QuantumCircuit

    need = max(0, n - 3)
    ancillas = list(range(n, n + need)) if ancillas is None else list(ancillas)[:need]
    if len(ancillas) < need:
        raise ValueError(f"the ladder diffusion on {n} qubits needs {need} clean ancillas, got {len(ancillas)}")
    qc = QuantumCircuit(qubits if qubits is not None else max([n - 1, *ancillas]) + 1, name="D_ladder")
    keys = list(range(n))
    qc.h(keys)
    qc.x(keys)
    if n == 1:
        qc.z(0)
    elif n == 2:
        qc.cz(0, 1)
    else:
        ladder = QuantumCircuit(qc.num_qubits)
        top = 0
        for k in range(need):                  # d_{k+1} = d_k ∧ x_{k+1}, d_0 = x_0
            ladder.ccx(top, k + 1, ancillas[k])
            top = ancillas[k]
        qc.compose(ladder, inplace=True)
        qc.h(n - 1)
        qc.ccx(top, n - 2, n - 1)              # CCZ(top, x_{n−2}, x_{n−1})
        qc.h(n - 1)
        qc.compose(ladder.inverse(), inplace=True)
    qc.x(keys)
    qc.h(keys)
    return qc


def adder_iteration(qubo: IntegerQubo, threshold: int, value_qubits: int | None = None):
    """One Grover iteration ``D·O_τ`` with the adder oracle and the ladder diffusion."""
    m = _checked(qubo, threshold, value_qubits)[1]
    layout = _Layout(qubo.n_bits, m)
    oracle = adder_oracle(qubo, threshold, m)
    return oracle.compose(ladder_diffusion(layout.n, layout.clean, layout.qubits))


def adder_counts(qubo: IntegerQubo, threshold: int, value_qubits: int | None = None) -> AdderCounts:
    """Closed-form ``GateCounts`` of the adder oracle, the ladder diffusion and one iteration.

    Oracle: ``Toffolis = 2·[Σ_j T(v_j) + Σ_{i<j} (T(U_ij) + 2)]`` over the nonzero terms, with
    ``T(k) = 2(m − 1 − t_k)`` (``t_k`` the lowest set bit of ``k mod 2^m``; 0 when ``t_k = m − 1``);
    diffusion: ``2n − 5`` for ``n ≥ 3`` (one of them the ``CCZ``), 0 below; qubits ``n + 2m``
    (plus ``n − 3 − 2m`` ladder qubits where that is positive).
    """
    threshold, m = _checked(qubo, threshold, value_qubits)
    layout = _Layout(qubo.n_bits, m)
    n = layout.n
    linear, pairs = _terms(qubo)
    adds = [_adder_counts(v, m) for _, v in linear] + [_adder_counts(u, m) for *_, u in pairs]
    toffolis = 2 * (sum(t for t, _ in adds) + 2 * len(pairs))
    oracle = GateCounts(toffolis, 2 * sum(c for _, c in adds), 7 * toffolis, 4 * toffolis // 2, layout.qubits)
    ladder = 2 * (n - 3) if n >= 3 else 0
    ccz = int(n >= 3)
    diffusion = GateCounts(ladder + ccz, int(n == 2), 7 * (ladder + ccz), 4 * ladder // 2 + 7 * ccz, layout.qubits)
    iteration = GateCounts(*(a + b for a, b in zip(oracle[:4], diffusion[:4])), layout.qubits)
    return AdderCounts(oracle, diffusion, iteration)
