"""What a circuit costs once compiled: qubits, depth and two-qubit gates, on a basis or on a device.

Without a target the circuit is transpiled to a gate basis (``cx, rz, sx, x``).  With a
Qiskit ``Target`` or ``BackendV2`` it is laid out, routed and translated for that device
(``seed_transpiler=0``), and the device's calibrations price it:

* ``duration_s``: ``QuantumCircuit.estimate_duration(target)``, the longest path through the
  compiled circuit's DAG weighted by each instruction's duration on its qubits (a barrier
  aligns the qubits it spans);
* ``success_probability``: ``Π_k (1 − ε_k)`` over every compiled instruction ``k`` (gates,
  and readout where the circuit measures) with ``ε_k`` its calibrated error on its qubits;
  it ignores decoherence while qubits idle, priced apart by
* ``idle_fidelity``: ``Π_q F(t_q)`` over the active qubits, ``t_q`` = ``duration_s`` − the
  time of ``q``'s own instructions (each active qubit held the whole circuit) and
  ``F(t) = (3 + e^{−t/T1} + 2e^{−t/T2})/6`` the average fidelity of thermal relaxation over
  ``t`` (the target's ``qubit_properties``); ``success_probability · idle_fidelity`` estimates both.

A metric the target cannot price (no duration, error or ``T1/T2`` for an instruction or qubit
the circuit uses) is ``None``, and ``missing`` says which and why.  One optimization level per
call (a loop over levels stays a loop: one circuit, one dict).
"""

from __future__ import annotations

import math

from quantgraph._checks import check_int

BASIS = ("cx", "rz", "sx", "x")
ACCEPTED = ("a qiskit Target, a qiskit BackendV2 (e.g. qiskit_ibm_runtime.fake_provider.FakeTorino()) "
            "or None (transpile to basis=)")


def resolve_target(target):
    """``(Target, name)`` of a ``Target`` or ``BackendV2``; anything else is a ``TypeError``."""
    from qiskit.providers import BackendV2
    from qiskit.transpiler import Target

    if isinstance(target, BackendV2):
        return target.target, target.name
    if isinstance(target, Target):
        return target, target.description or "target"
    hint = " (pass the gate basis as basis=)" if isinstance(target, (list, tuple, set)) else ""
    raise TypeError(f"target must be {ACCEPTED}, got {type(target).__name__}{hint}")


def check_fits(n_qubits: int, target, name: str, what: str = "the circuit") -> None:
    """A ``ValueError`` naming both counts when ``target`` has fewer than ``n_qubits`` qubits."""
    if target.num_qubits is not None and n_qubits > target.num_qubits:
        raise ValueError(f"{what} needs {n_qubits} qubits but the target {name!r} has only {target.num_qubits}")


def resources(circuit, target=None, optimization_level: int = 1, basis=None) -> dict:
    """Qubits, depth and two-qubit gates after transpiling to ``basis`` (default ``cx, rz, sx, x``)
    or, given ``target`` (a ``Target`` or ``BackendV2``), the device metrics of the module docstring.

    Keys without a target: ``qubits, key_qubits, value_qubits, depth, two_qubit_gates, basis,
    optimization_level``.  With one, also ``target, physical_qubits, two_qubit_depth, duration_s,
    success_probability, idle_fidelity, missing`` (``qubits``: the circuit's logical qubits;
    ``physical_qubits``: the device qubits the compiled circuit acts on, routing ancillas included).
    """
    from qiskit import QuantumCircuit, transpile

    if not isinstance(circuit, QuantumCircuit):
        raise TypeError(f"circuit must be a qiskit QuantumCircuit, got {type(circuit).__name__}")
    level = check_int("optimization_level", optimization_level, 0, 3)
    n = (circuit.metadata or {}).get("key_qubits", circuit.num_qubits)
    common = {"qubits": circuit.num_qubits, "key_qubits": n, "value_qubits": circuit.num_qubits - n}
    if target is None:
        basis = list(BASIS if basis is None else basis)
        compiled = transpile(circuit, basis_gates=basis, optimization_level=level, seed_transpiler=0)
        return {**common, "depth": compiled.depth(), "two_qubit_gates": _two_qubit_count(compiled),
                "basis": basis, "optimization_level": level}
    if basis is not None:
        raise ValueError(f"give a target or a basis, not both (got basis={basis!r} with a target)")
    compiled = compile_for(circuit, target, level)
    target, name = resolve_target(target)
    return {**common, "target": name, "optimization_level": level, **device_metrics(compiled, target)}


def compile_for(circuit, target, optimization_level: int = 1):
    """``circuit`` laid out, routed and translated for ``target`` (a ``Target`` or ``BackendV2``),
    ``seed_transpiler=0``; a target with fewer qubits than the circuit is refused."""
    from qiskit import transpile

    target, name = resolve_target(target)
    check_fits(circuit.num_qubits, target, name)
    level = check_int("optimization_level", optimization_level, 0, 3)
    return transpile(circuit, target=target, optimization_level=level, seed_transpiler=0)


def _is_gate_like(instruction) -> bool:
    """Not a barrier or other directive, nor a delay: an instruction the device executes."""
    op = instruction.operation
    return not getattr(op, "_directive", False) and op.name != "delay"


def _two_qubit_count(compiled) -> int:
    return sum(1 for inst in compiled.data if _is_gate_like(inst) and len(inst.qubits) == 2)


def _properties(target, name: str, qargs: tuple):
    """The target's ``InstructionProperties`` of ``name`` on ``qargs`` (a global instruction's), or ``None``."""
    table = target[name] if name in target else {}
    return table.get(qargs, table.get(None))


def device_metrics(compiled, target) -> dict:
    """Metrics of a circuit already compiled for ``target`` (see the module docstring)."""
    executed = [inst for inst in compiled.data if _is_gate_like(inst)]
    where = [(inst.operation.name, tuple(compiled.find_bit(q).index for q in inst.qubits)) for inst in executed]
    props = [_properties(target, name, qargs) for name, qargs in where]
    active = sorted({q for _, qargs in where for q in qargs})
    missing = {}

    def first_without(field):
        for (name, qargs), p in zip(where, props):
            if p is None or getattr(p, field) is None:
                return f"the target has no {field} for {name} on qubits {qargs}"
        return None

    duration = success = idle = None
    if (why := first_without("duration")) is None:
        duration = float(compiled.estimate_duration(target, unit="s"))
    else:
        missing["duration_s"] = why
    if (why := first_without("error")) is None:
        success = math.prod(1.0 - p.error for p in props)
    else:
        missing["success_probability"] = why
    if duration is None:
        missing["idle_fidelity"] = "it needs duration_s: " + missing["duration_s"]
    elif (why := _without_coherence(target, active)) is not None:
        missing["idle_fidelity"] = why
    else:
        busy = dict.fromkeys(active, 0.0)
        for (_, qargs), p in zip(where, props):
            for q in qargs:
                busy[q] += p.duration
        idle = math.prod(_idle_fidelity(max(duration - busy[q], 0.0), target.qubit_properties[q]) for q in active)
    twoq = lambda inst: _is_gate_like(inst) and len(inst.qubits) == 2  # noqa: E731
    return {"physical_qubits": len(active), "depth": compiled.depth(), "two_qubit_gates": _two_qubit_count(compiled),
            "two_qubit_depth": compiled.depth(filter_function=twoq), "duration_s": duration,
            "success_probability": success, "idle_fidelity": idle, "missing": missing}


def _without_coherence(target, qubits) -> str | None:
    """Why ``T1/T2`` are unknown for one of ``qubits``, or ``None``."""
    qp = target.qubit_properties
    for q in qubits:
        if qp is None or qp[q] is None or getattr(qp[q], "t1", None) is None or getattr(qp[q], "t2", None) is None:
            return f"the target has no T1/T2 for qubit {q}"
    return None


def _idle_fidelity(t: float, qubit) -> float:
    """Average fidelity ``(3 + e^{−t/T1} + 2e^{−t/T2})/6`` of thermal relaxation over an idle ``t``."""
    return (3.0 + math.exp(-t / qubit.t1) + 2.0 * math.exp(-t / qubit.t2)) / 6.0
