"""Study ``hardware``: the paper's windows on IBM devices and on a fault-tolerant machine.

Needs Qiskit, qiskit-aer, qiskit-ibm-runtime (the fake backends) and qdk (``quantgraph[hardware]``).

(a) **Devices.**  One Grover iteration (oracle + diffusion, ``circuits.grover_iteration``)
    laid out, routed and translated for ``FakeTorino`` (Heron, ``cz``) and ``FakeBrisbane`` (Eagle,
    ``ecr``) at optimisation levels 1 and 3 (``circuits.resources(circuit, backend, level)``,
    ``seed_transpiler=0``): the double integrator's windows at ``(x₀, t = 0)``
    (``window_qubo``, ``to_integer(max_coefficient=64)``, the phase oracle) and the cart pole's
    (rollout costs without state box, the lookup oracle) for ``M = 4…7``, ``N_c = 1…3``, and random
    dense integer windows (every ``U_ij, v_j`` uniform in ``−64…64``).  Thresholds: the midpoint
    of ``L̃``'s bounds (phase oracle), the median cost (lookup).  A lookup window of more than
    ``LOOKUP_MAX_BITS`` key qubits is skipped (its diagonal gate is ``2^n`` phases).  Fitted:
    ``two-qubit gates ∝ N_c^k`` and ``depth ∝ N_c^k`` at fixed ``M`` (least squares in log–log).
(b) **Noise.**  GroverMin on the 4-bit windows (``M = 4, N_c = 1``) with each fake backend's
    noise (``active_qubit_source``: the circuits ``device_source`` compiles, simulated on the device
    qubits they act on under the backend's noise model), against the ideal search (the analytic
    engine) and random guessing: ``P(min)`` after ``r* = ⌊π/(4θ)⌋`` iterations marking only the
    minimum (``sin²θ = 1/N``; ideal ``sin²((2r*+1)θ)``, random ``1/N``), and GroverMin's success
    over seeds beside ``1 − (1 − k/N)^rounds``, the chance that as many uniform guesses as it
    measured find one of the ``k`` minimisers.
(c) **Fault tolerance.**  Each paper window's iteration for the phase oracle (qdk's count of it
    lowered to ``ccx, cx, rz, h, x``) and the adder oracle (``adder_counts``'s closed form; double
    integrator only: the cart pole's rollout costs have no QUBO), ``circuits.fault_tolerant``
    (``iteration_counts``), estimated by qdk on ``FT_PHYSICAL`` qubits with error budget
    ``FT_ERROR_BUDGET``: one iteration, and a whole search of ``Q = ĉ·√N`` iterations in series
    (``ĉ`` from (d); ``circuits.fault_tolerant``'s search model: the logical counts × ``⌈Q⌉``).
(d) **Crossover.**  Quantum time ``c·√N · T(n) · t_Toffoli`` (GroverMin's expected queries, ``c``
    fitted to the analytic engine's queries on random dense windows, times one iteration's
    Toffolis ``T(n)`` from the adder oracle's closed form, ``circuits.adder.adder_counts``, on a
    random dense ``n``-bit window) against classical time ``a + b·2^n`` (``all_costs`` timed on
    this machine on dense windows, ``b`` the fitted time per string; past the largest measured
    ``n`` it is an extrapolation, labelled so, and it ignores the kernel's per-string work growing
    with ``n``), for ``n = 4…80`` and ``t_Toffoli ∈ TOFFOLI_TIMES``; the crossover is the
    smallest ``n`` from which on the quantum time stays below.

A cell is one circuit, one search seed, one timing or one closed form (``part`` says which); a
transpile is memoized per process (``device_resources``), a window's circuit too.
"""

from __future__ import annotations

import functools
import math
import time
from pathlib import Path

import numpy as np

from quantgraph._extras import require
from quantgraph.studies.common import Study, fit_line, markdown_table, mean_std

BACKENDS = {"fake_torino": "FakeTorino", "fake_brisbane": "FakeBrisbane"}   # name → fake_provider class
LEVELS = (1, 3)
LOOKUP_MAX_BITS = 12
MAX_COEFFICIENT = 64
NOISE_WINDOW = (4, 1)          # (M, N_c) of part (b): 4 key bits
NOISE_SHOTS = 2000
TOFFOLI_TIMES = (170e-6, 17e-6, 1e-6)   # seconds per Toffoli
FT_PHYSICAL = "qubit_gate_ns_e3"        # qdk's superconducting-like qubits: ns gates, 1e-3 errors
FT_ERROR_BUDGET = 1e-2
FT_ORACLES = {"double integrator": ("phase", "adder"), "cart pole": ("phase",)}
CROSSOVER_BITS = range(4, 81)
PROBLEMS = ("double integrator", "cart pole")
ORACLE = {"double integrator": "phase", "cart pole": "lookup", "random dense": "phase"}

FULL = {"M": (4, 5, 6, 7), "N_c": (1, 2, 3), "ft_N_c": (1, 2, 3), "dense": (4, 8, 12, 16), "levels": LEVELS,
        "noise_problems": PROBLEMS, "noise_backends": ("ideal", *BACKENDS), "noise_seeds": range(20),
        "queries": (6, 8, 10, 12, 14, 16), "query_seeds": range(20), "classical": (12, 16, 18, 20, 22, 24)}
# quick: GroverMin only on the noise part's 4-bit windows (one compiled size), no dense transpiles
QUICK = {"M": (2,), "N_c": (1, 2), "ft_N_c": (1,), "dense": (), "levels": (1,),
         "noise_problems": ("double integrator",), "noise_backends": ("ideal", "fake_torino"),
         "noise_seeds": range(2), "queries": (4,), "query_seeds": range(4), "classical": (16, 20)}


def _grid(quick: bool) -> list[dict]:
    g = QUICK if quick else FULL
    cells = []
    for backend in BACKENDS:
        for level in g["levels"]:
            where = {"backend": backend, "level": level, "seed": 0}
            for problem in PROBLEMS:
                cells += [{"part": "transpile", "problem": problem, "M": M, "N_c": n_c, **where}
                          for M in g["M"] for n_c in g["N_c"] if problem != "cart pole" or M * n_c <= LOOKUP_MAX_BITS]
            cells += [{"part": "transpile", "problem": "random dense", "bits": n, **where} for n in g["dense"]]
    for problem in g["noise_problems"]:
        for backend in g["noise_backends"]:
            cells.append({"part": "marked", "problem": problem, "backend": backend, "seed": 0})
            cells += [{"part": "gas", "problem": problem, "backend": backend, "seed": s} for s in g["noise_seeds"]]
    for problem, oracles in FT_ORACLES.items():
        cells += [{"part": "fault-tolerant", "problem": problem, "M": M, "N_c": n_c, "oracle": oracle, "seed": 0}
                  for M in g["M"] for n_c in g["ft_N_c"] for oracle in oracles
                  if problem != "cart pole" or M * n_c <= LOOKUP_MAX_BITS]
    cells += [{"part": "queries", "bits": n, "seed": s} for n in g["queries"] for s in g["query_seeds"]]
    cells += [{"part": "classical", "bits": n, "seed": 0} for n in g["classical"]]
    cells += [{"part": "toffolis", "bits": n, "seed": 0} for n in CROSSOVER_BITS]
    return cells


# --- windows and circuits -------------------------------------------------------------------------

def _circuits():
    require("qiskit", "circuits", "the hardware study")
    require("qiskit_ibm_runtime", "hardware", "the hardware study (IBM's fake backends)")
    from quantgraph import circuits

    return circuits


@functools.lru_cache(maxsize=None)
def backend(name: str):
    """The fake backend ``name`` (``BACKENDS``), one instance per process."""
    if name not in BACKENDS:
        raise ValueError(f"backend must be one of {tuple(BACKENDS)}, got {name!r}")
    fake = require("qiskit_ibm_runtime.fake_provider", "hardware", "the hardware study (IBM's fake backends)")
    return getattr(fake, BACKENDS[name])()


def _cart_pole(M: int):
    from quantgraph.model.examples import cart_pole_problem
    from quantgraph.model.problem import TrajectoryProblem

    cp = cart_pole_problem(bits=M)
    return TrajectoryProblem(cp.system, cp.cost, cp.grid, cp.horizon, cp.x0)   # no state box: every string


@functools.lru_cache(maxsize=None)
def window_costs(problem: str, M: int, n_c: int) -> np.ndarray:
    """Every string's real cost of the window at ``(x₀, 0)``: the double integrator's QUBO
    (``all_costs``) or the cart pole's rollouts (``window.rollout.window_costs``)."""
    from quantgraph.model.examples import double_integrator_problem
    from quantgraph.window.qubo import all_costs, window_qubo
    from quantgraph.window.rollout import window_costs as rollouts

    if problem == "double integrator":
        p = double_integrator_problem(bits=M)
        return np.asarray(all_costs(window_qubo(p, p.x0, 0, n_c)))
    p = _cart_pole(M)
    return np.asarray(rollouts(p, p.x0, 0, n_c))


@functools.lru_cache(maxsize=None)
def di_window(M: int, n_c: int):
    """The double integrator's window at ``(x₀, 0)`` as an ``IntegerQubo`` (largest coefficient 64)."""
    from quantgraph.model.examples import double_integrator_problem
    from quantgraph.window.qubo import window_qubo

    p = double_integrator_problem(bits=M)
    return _circuits().to_integer(window_qubo(p, p.x0, 0, n_c), max_coefficient=MAX_COEFFICIENT)


@functools.lru_cache(maxsize=None)
def dense_window(n: int, seed: int = 0):
    """A random dense integer window of ``n`` bits: every ``U_ij`` (``i < j``) and ``v_j`` uniform in
    ``−64…64``, ``w = 0`` (integer already: scale 1, no rounding)."""
    circuits = _circuits()
    rng = np.random.default_rng([n, seed])
    U = np.triu(rng.integers(-MAX_COEFFICIENT, MAX_COEFFICIENT + 1, size=(n, n)), 1).astype(np.int64)
    v = rng.integers(-MAX_COEFFICIENT, MAX_COEFFICIENT + 1, size=n).astype(np.int64)
    return circuits.IntegerQubo(U, v, 0, 1.0, 0.0, True)


def midpoint(qubo) -> int:
    """``⌊(low + high)/2⌋`` of ``L̃``'s bounds: the threshold of the phase and adder oracles here."""
    low, high = qubo.bounds()
    return (low + high) // 2


def window(cell: dict):
    """``(window, threshold)`` of a cell naming a window (its ``problem`` and ``M, N_c`` or ``bits``):
    an ``IntegerQubo`` and its ``midpoint`` (phase and adder oracles) or a cost vector and its median
    (lookup oracle)."""
    if cell["problem"] == "random dense":
        qubo = dense_window(cell["bits"])
        return qubo, midpoint(qubo)
    if cell["problem"] == "double integrator":
        qubo = di_window(cell["M"], cell["N_c"])
        return qubo, midpoint(qubo)
    costs = window_costs("cart pole", cell["M"], cell["N_c"])
    return costs, float(np.median(costs))


def _window_key(cell: dict) -> tuple:
    return (cell["problem"], cell.get("bits"), cell.get("M"), cell.get("N_c"))


@functools.lru_cache(maxsize=None)
def _iteration(key: tuple):
    problem, bits, M, n_c = key
    return _circuits().grover_iteration(*window({"problem": problem, "bits": bits, "M": M, "N_c": n_c}))


def iteration_circuit(cell: dict):
    """One Grover iteration (oracle + diffusion) of a transpile cell's window, built once per process."""
    return _iteration(_window_key(cell))


@functools.lru_cache(maxsize=None)
def _device_resources(key: tuple, backend_name: str, level: int) -> dict:
    start = time.perf_counter()
    res = _circuits().resources(_iteration(key), backend(backend_name), level)
    return {**res, "seconds": time.perf_counter() - start}


def device_resources(cell: dict) -> dict:
    """``circuits.resources(iteration_circuit(cell), backend, level)`` plus its wall ``seconds``,
    transpiled once per process."""
    return _device_resources(_window_key(cell), cell["backend"], cell["level"])


TRANSPILE_FIELDS = {"qubits": "int", "key_qubits": "int", "value_qubits": "int", "physical_qubits": "int",
                    "depth": "int", "two_qubit_gates": "int", "two_qubit_depth": "int", "duration_s": "number",
                    "success_probability": "number", "idle_fidelity": "number", "seconds": "number"}


def _transpile(config: dict) -> dict:
    res = device_resources(config)
    out = {k: res[k] for k in TRANSPILE_FIELDS}
    if res["missing"]:
        out["missing"] = "; ".join(f"{k}: {v}" for k, v in res["missing"].items())
    return out


# --- (b) noise ------------------------------------------------------------------------------------

def active_target(target, qubits):
    """The part of ``target`` on the device ``qubits``, renumbered ``0 … k−1`` in their order:
    every instruction on those qubits alone with its calibration, their ``T1/T2``, ``dt``."""
    from qiskit.circuit import Instruction
    from qiskit.transpiler import Target

    index = {q: i for i, q in enumerate(qubits)}
    props = target.qubit_properties
    sub = Target(num_qubits=len(qubits), dt=target.dt,
                 qubit_properties=None if props is None else [props[q] for q in qubits])
    for name in target.operation_names:
        op = target.operation_from_name(name)
        if not isinstance(op, Instruction):   # control-flow classes
            continue
        on = {tuple(index[q] for q in qargs): p for qargs, p in target[name].items()
              if qargs is not None and all(q in index for q in qargs)}
        if on:
            sub.add_instruction(op, on, name=name)
    return sub


def active_noise_model(target, qubits: tuple):
    """Aer's ``NoiseModel.from_backend`` errors (each gate's depolarizing error with thermal
    relaxation over its duration, and readout errors) for the device ``qubits`` of ``target``
    only, renumbered ``0 … k−1``."""
    from qiskit_aer.noise import NoiseModel
    from qiskit_aer.noise.device.models import basic_device_gate_errors, basic_device_readout_errors

    sub = active_target(target, qubits)
    model = NoiseModel(basis_gates=list(sub.operation_names))
    for qargs, error in basic_device_readout_errors(target=sub):
        model.add_readout_error(error, qargs)
    for name, qargs, error in basic_device_gate_errors(target=sub):
        model.add_quantum_error(error, name, qargs)
    return model


def on_active_qubits(compiled):
    """``(circuit, qubits)``: ``compiled`` on the device qubits its instructions act on (sorted),
    renumbered ``0 … k−1``; barriers dropped."""
    from qiskit import QuantumCircuit

    executed = [inst for inst in compiled.data if inst.operation.name != "barrier"]
    qubits = sorted({compiled.find_bit(q).index for inst in executed for q in inst.qubits})
    index = {q: i for i, q in enumerate(qubits)}
    qc = QuantumCircuit(len(qubits))
    for creg in compiled.cregs:
        qc.add_register(creg)
    for inst in executed:
        qc.append(inst.operation, [index[compiled.find_bit(q).index] for q in inst.qubits], inst.clbits)
    return qc, tuple(qubits)


@functools.lru_cache(maxsize=1)
def source_class():
    """``ActiveQubitSource(backend, shots, level, seed, cache)``, a ``circuits.DeviceSource`` for any
    local ``BackendV2`` whose target carries calibrations (defined on first use: Qiskit is an extra)."""
    DeviceSource = _circuits().DeviceSource

    class ActiveQubitSource(DeviceSource):
        """``device_source(backend, shots, level, seed)``'s distributions without the runtime's cost:
        the circuit ``DeviceSource.circuit`` compiles for the fake backend, on the device qubits it
        acts on, under the backend's noise model on those qubits (``active_noise_model``), sampled
        ``shots`` times on Aer's density-matrix simulator (``counts / shots``).  ``SamplerV2`` on a
        fake backend runs Aer under ``NoiseModel.from_backend``, the same errors on the same qubits,
        but rebuilds the whole device's model each job (15–20 s on 133 qubits; here under a second)."""

        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.models = {}   # active qubits → their noise model

        def describe(self) -> dict:
            return {**super().describe(), "sampler": "qiskit_aer.AerSimulator(method='density_matrix') under "
                    "the backend's noise model on the circuit's active qubits"}

        def _sample(self, compiled, size: int, seed):
            from qiskit_aer import AerSimulator

            qc, qubits = on_active_qubits(compiled)
            if qubits not in self.models:
                self.models[qubits] = active_noise_model(self.backend.target, qubits)
            sim = AerSimulator(method="density_matrix", noise_model=self.models[qubits])
            counts = sim.run(qc, shots=self.shots, seed_simulator=seed).result().get_counts()
            probs = np.zeros(size)
            for bits, count in counts.items():
                probs[int(bits.replace(" ", ""), 2)] += count
            self.cache.jobs += 1
            self.cache.shots += self.shots
            return probs / self.shots

    return ActiveQubitSource


@functools.lru_cache(maxsize=None)
def active_qubit_source(backend_name: str, shots: int = NOISE_SHOTS, optimization_level: int = 1, seed: int = 0):
    """An ``ActiveQubitSource`` (``source_class``) on the fake backend ``backend_name`` with its own
    ``DeviceCache``, one per setting per process (so one compiled search per source)."""
    return source_class()(backend(backend_name), shots, optimization_level, seed, _circuits().DeviceCache())


def optimal_rotations(n_total: int, marked: int) -> int:
    """``⌊π/(4θ)⌋``, ``sin²θ = marked/N``: the iterations that bring the marked mass closest to 1."""
    return int(math.pi / (4 * math.asin(math.sqrt(marked / n_total))))


def _marked(config: dict) -> dict:
    costs = window_costs(config["problem"], *NOISE_WINDOW)
    values = np.unique(costs)
    tau = float(values[1])                   # marks the minimisers alone
    marked = costs < tau
    k, N = int(marked.sum()), costs.size
    r = optimal_rotations(N, k)
    theta = math.asin(math.sqrt(k / N))
    out = {"rotations": r, "marked_strings": k, "p_ideal": math.sin((2 * r + 1) * theta) ** 2, "p_random": k / N}
    if config["backend"] == "ideal":   # the closed form (what the analytic engine samples)
        return {**out, "p_marked": out["p_ideal"], "two_qubit_gates": 0, "success_probability": 1.0}
    from quantgraph.circuits.resources import device_metrics

    source = active_qubit_source(config["backend"])
    p = source(costs, tau, r)
    metrics = device_metrics(source.circuit(costs, tau, r), backend(config["backend"]).target)
    return {**out, "p_marked": float(p[marked].sum()), "two_qubit_gates": metrics["two_qubit_gates"],
            "success_probability": metrics["success_probability"]}


def _gas(config: dict, seeds: list) -> list[dict]:
    import jax

    from quantgraph.search.engines import LazyTabulated
    from quantgraph.search.gas import GasConfig, grover_min

    costs = window_costs(config["problem"], *NOISE_WINDOW)
    best = float(costs.min())
    k, N = int(np.sum(costs == best)), costs.size
    engine = "analytic" if config["backend"] == "ideal" else LazyTabulated(active_qubit_source(config["backend"]))
    out = []
    for s in seeds:
        res = grover_min(costs, jax.random.key(int(s)), config=GasConfig(engine=engine))
        rounds = int(res.rounds)
        out.append({"success": bool(float(res.cost) == best), "queries": int(res.queries), "rounds": rounds,
                    "random_success": 1.0 - (1.0 - k / N) ** rounds})
    return out


# --- (c) fault tolerance ---------------------------------------------------------------------------

def physical_estimate(counts: dict, repeats: int = 1):
    """qdk's ``PhysicalEstimate`` of ``repeats`` iterations in series (``circuits.fault_tolerant``'s
    search model: every logical count × ``repeats``, ``numQubits`` unchanged) on ``FT_PHYSICAL``."""
    from quantgraph.circuits.fault_tolerant import estimate_logical_counts

    program = {k: (v if k == "numQubits" else v * repeats) for k, v in counts.items()}
    return estimate_logical_counts(program, {"qubitParams": {"name": FT_PHYSICAL}, "errorBudget": FT_ERROR_BUDGET})[0]


COUNT_FIELDS = ("numQubits", "cczCount", "tCount", "rotationCount", "rotationDepth", "measurementCount")
ESTIMATE_FIELDS = ("logical_qubits", "code_distance", "physical_qubits", "runtime_s", "t_states", "t_factories")


def _fault_tolerant(config: dict) -> dict:
    """One iteration's logical counts and estimate; an iteration of Clifford gates alone (a lookup
    oracle on 1–2 key qubits: ``CZ``, ``Z``) needs no magic state and has no estimate (``clifford``)."""
    from quantgraph.circuits.fault_tolerant import iteration_counts

    estimator = require("qdk.estimator", "hardware", "the hardware study (qdk's resource estimator)")
    start = time.perf_counter()
    try:
        counts = iteration_counts(*window(config), config["oracle"])
    except estimator.EstimatorError as err:
        if "AlgorithmHasNoResources" not in str(err):
            raise
        qubits = _circuits().grover_iteration(*window(config), oracle=config["oracle"]).num_qubits
        return {**dict.fromkeys(COUNT_FIELDS, 0), "numQubits": qubits, "ccixCount": 0, "clifford": True,
                **{f"iteration_{k}": None for k in ESTIMATE_FIELDS}, "seconds": time.perf_counter() - start}
    est = physical_estimate(counts)
    return {**{k: int(counts.get(k, 0)) for k in COUNT_FIELDS}, "ccixCount": int(counts.get("ccixCount", 0)),
            "clifford": False, **{f"iteration_{k}": v for k, v in est._asdict().items()},
            "seconds": time.perf_counter() - start}


# --- (d) the crossover ----------------------------------------------------------------------------

def _queries(config: dict, seeds: list) -> list[dict]:
    """GroverMin's queries (analytic engine, default ``GasConfig``) on a random dense window, per seed."""
    import jax

    from quantgraph.search.gas import GasConfig, grover_min

    costs = dense_window(config["bits"]).costs().astype(np.float64)
    best = float(costs.min())
    out = []
    for s in seeds:
        res = grover_min(costs, jax.random.key(int(s)), config=GasConfig())
        out.append({"queries": int(res.queries), "success": bool(float(res.cost) == best)})
    return out


def dense_qubo(n: int):
    """``dense_window(n)`` as a real ``Qubo`` (what ``all_costs`` takes)."""
    from quantgraph.window.qubo import make_qubo

    w = dense_window(n)
    return make_qubo(w.U.astype(float), w.v.astype(float), float(w.w))


def _classical(config: dict) -> dict:
    """The best of 5 timed ``all_costs`` calls (compiled first) on a dense window."""
    from quantgraph.window.qubo import all_costs

    qubo = dense_qubo(config["bits"])
    all_costs(qubo).block_until_ready()
    best = math.inf
    for _ in range(5):
        start = time.perf_counter()
        all_costs(qubo).block_until_ready()
        best = min(best, time.perf_counter() - start)
    return {"seconds": best, "per_string_s": best / 2 ** config["bits"]}


def _toffolis(config: dict) -> dict:
    from quantgraph.circuits.adder import adder_counts

    qubo = dense_window(config["bits"])
    counts = adder_counts(qubo, midpoint(qubo))
    it = counts.iteration
    return {"toffolis": it.toffolis, "cnots": it.cnots, "t_count_and": it.t_count_and, "qubits": it.qubits,
            "oracle_toffolis": counts.oracle.toffolis}


# --- the sweep --------------------------------------------------------------------------------------

def _evaluate(config: dict, seeds: list) -> list[dict]:
    part = config["part"]
    if part == "gas":
        return _gas(config, seeds)
    if part == "queries":
        return _queries(config, seeds)
    one = {"transpile": _transpile, "marked": _marked, "fault-tolerant": _fault_tolerant, "classical": _classical,
           "toffolis": _toffolis}[part]
    return [one(config) for _ in seeds]


FIELDS = {"transpile": {**TRANSPILE_FIELDS, "missing?": "text"},
          "marked": {"rotations": "int", "marked_strings": "int", "p_ideal": "number", "p_random": "number",
                     "p_marked": "number", "two_qubit_gates": "int", "success_probability": "number"},
          "gas": {"success": "bool", "queries": "int", "rounds": "int", "random_success": "number"},
          "fault-tolerant": {**dict.fromkeys((*COUNT_FIELDS, "ccixCount"), "int"), "clifford": "bool",
                             **{f"iteration_{k}": "number" for k in ESTIMATE_FIELDS}, "seconds": "number"},
          "queries": {"queries": "int", "success": "bool"},
          "classical": {"seconds": "number", "per_string_s": "number"},
          "toffolis": {"toffolis": "int", "cnots": "int", "t_count_and": "int", "qubits": "int",
                       "oracle_toffolis": "int"}}


def _memory(config: dict, n: int) -> int:
    if config["part"] == "classical":
        return 8 * 8 * 2 ** config["bits"]   # the costs and the kernel's blocks, a few copies
    return 2**28


# --- summary ----------------------------------------------------------------------------------------

def _loglog(xs, ys) -> dict:
    return fit_line(np.log(xs), np.log(ys))


def growth_fits(transpile: list[dict]) -> list[dict]:
    """Per backend, level and ``M`` (phase oracle, double integrator): ``two-qubit gates ∝ N_c^k``
    and ``depth ∝ N_c^k``; per backend and level: the random dense windows' ``∝ n^k`` and the
    lookup oracle's ``log2(two-qubit gates)`` against ``n = M·N_c``."""
    fits = []
    for b, level in dict.fromkeys((r["backend"], r["level"]) for r in transpile):
        at = [r for r in transpile if (r["backend"], r["level"]) == (b, level)]
        for M in sorted({r["M"] for r in at if r["problem"] == "double integrator"}):
            sel = sorted((r for r in at if r["problem"] == "double integrator" and r["M"] == M),
                         key=lambda r: r["N_c"])
            if len(sel) < 2:
                continue
            n_c = [r["N_c"] for r in sel]
            fits.append({"backend": b, "level": level, "series": "double integrator", "M": M,
                         "exponent": _loglog(n_c, [r["two_qubit_gates"] for r in sel])["slope"],
                         "depth_exponent": _loglog(n_c, [r["depth"] for r in sel])["slope"],
                         "r2": _loglog(n_c, [r["two_qubit_gates"] for r in sel])["r2"]})
        dense = sorted((r for r in at if r["problem"] == "random dense"), key=lambda r: r["key_qubits"])
        if len(dense) >= 2:
            fit = _loglog([r["key_qubits"] for r in dense], [r["two_qubit_gates"] for r in dense])
            fits.append({"backend": b, "level": level, "series": "random dense (in n)", "M": None,
                         "exponent": fit["slope"], "depth_exponent": _loglog(
                             [r["key_qubits"] for r in dense], [r["depth"] for r in dense])["slope"], "r2": fit["r2"]})
        lookup = [r for r in at if r["problem"] == "cart pole" and r["two_qubit_gates"] > 0]
        if len({r["key_qubits"] for r in lookup}) >= 2:
            fit = fit_line([r["key_qubits"] for r in lookup], np.log2([r["two_qubit_gates"] for r in lookup]))
            fits.append({"backend": b, "level": level, "series": "cart pole (log2 in n)", "M": None,
                         "exponent": fit["slope"], "depth_exponent": None, "r2": fit["r2"]})
    return fits


def verdict(fits: list[dict]) -> dict:
    """Per backend, the double integrator's exponents ``k`` in ``N_c`` (every ``M`` and level) and
    whether they are ``1 ± 0.15`` (the paper's "proportional to N_c")."""
    out = {}
    for b in dict.fromkeys(f["backend"] for f in fits):
        ks = [f["exponent"] for f in fits if f["backend"] == b and f["series"] == "double integrator"]
        ds = [f["depth_exponent"] for f in fits if f["backend"] == b and f["series"] == "double integrator"]
        if ks:
            out[b] = {"exponent_min": min(ks), "exponent_max": max(ks), "exponent_mean": float(np.mean(ks)),
                      "depth_exponent_mean": float(np.mean(ds)), "proportional": all(abs(k - 1) <= 0.15 for k in ks)}
    return out


def noise_rows(rows: list) -> list[dict]:
    """The noise part's rows: per problem and backend, the marked probability and GroverMin's success under the device's noise."""
    table = []
    for problem in PROBLEMS:
        for b in dict.fromkeys(c["backend"] for c, _ in rows if c["part"] == "marked"):
            marked = [r for c, r in rows if c["part"] == "marked" and (c["problem"], c["backend"]) == (problem, b)]
            gas = [r for c, r in rows if c["part"] == "gas" and (c["problem"], c["backend"]) == (problem, b)]
            if not marked:
                continue
            m = marked[0]
            table.append({"problem": problem, "backend": b, "rotations": m["rotations"], "p_marked": m["p_marked"],
                          "p_ideal": m["p_ideal"], "p_random": m["p_random"],
                          "two_qubit_gates": m["two_qubit_gates"], "success_probability": m["success_probability"],
                          "seeds": len(gas), "gas_success": mean_std([r["success"] for r in gas])[0],
                          "gas_queries": mean_std([r["queries"] for r in gas])[0],
                          "gas_rounds": mean_std([r["rounds"] for r in gas])[0],
                          "random_success": mean_std([r["random_success"] for r in gas])[0]})
    return table


def queries_fit(rows: list) -> dict:
    """``queries ≈ c·√N``: ``c`` by least squares through the origin over the seeds, and the log–log slope."""
    pts = [(2.0 ** c["bits"], r["queries"]) for c, r in rows if c["part"] == "queries"]
    N = np.array([p[0] for p in pts])
    q = np.array([p[1] for p in pts], dtype=float)
    c = float(np.sum(q * np.sqrt(N)) / np.sum(N)) if pts else math.nan
    bits = sorted({int(math.log2(n)) for n in N})
    means = [float(np.mean(q[N == 2.0**b])) for b in bits]
    return {"c": c, "loglog_slope": fit_line(np.log2([2.0**b for b in bits]), np.log2(means))["slope"]
            if len(bits) >= 2 else math.nan,
            "bits": bits, "queries_mean": means,
            "success": float(np.mean([r["success"] for cc, r in rows if cc["part"] == "queries"])) if pts else math.nan}


def classical_fit(rows: list) -> dict:
    """``seconds ≈ a + b·2^n`` by least squares over the timed windows: ``b`` the time per string."""
    pts = sorted((c["bits"], r["seconds"]) for c, r in rows if c["part"] == "classical")
    fit = fit_line([2.0**n for n, _ in pts], [s for _, s in pts])
    return {"per_string_s": fit["slope"], "overhead_s": fit["intercept"], "r2": fit["r2"],
            "bits": [n for n, _ in pts], "seconds": [s for _, s in pts], "measured_up_to": max(n for n, _ in pts)}


def crossover(rows: list) -> dict:
    """Quantum ``c·√N·T(n)·t`` against classical ``a + b·2^n`` for ``n`` in ``CROSSOVER_BITS``
    (module docstring, (d)); per Toffoli time the smallest ``n`` from which on quantum stays below."""
    q, cl = queries_fit(rows), classical_fit(rows)
    toff = {c["bits"]: r["toffolis"] for c, r in rows if c["part"] == "toffolis"}
    bits = sorted(toff)
    classical = [cl["overhead_s"] + cl["per_string_s"] * 2.0**n for n in bits]
    out = {"bits": bits, "toffolis": [toff[n] for n in bits], "classical_s": classical,
           "queries": [q["c"] * math.sqrt(2.0**n) for n in bits], "c": q["c"], "per_string_s": cl["per_string_s"],
           "measured_up_to": cl["measured_up_to"], "times": []}
    if not cl["per_string_s"] > 0:   # timings all overhead: no time per string to extrapolate
        out["problem"] = (f"the classical fit's time per string is {cl['per_string_s']:.3g} s, not positive: "
                          f"time larger windows than n = {cl['bits']}")
    for t in TOFFOLI_TIMES:
        quantum = [q["c"] * math.sqrt(2.0**n) * toff[n] * t for n in bits]
        below = [qs < cs for qs, cs in zip(quantum, classical)]
        start = next((i for i in range(len(bits)) if all(below[i:])), None) if "problem" not in out else None
        row = {"toffoli_s": t, "quantum_s": quantum, "n": None, "quantum_at_s": None, "classical_at_s": None,
               "extrapolated": None}
        if start is not None:
            row.update(n=bits[start], quantum_at_s=quantum[start], classical_at_s=classical[start],
                       extrapolated=bits[start] > cl["measured_up_to"])
        out["times"].append(row)
    return out


def _summarize(rows: list) -> dict:
    transpile = [{**{k: c.get(k) for k in ("problem", "M", "N_c", "bits", "backend", "level")},
                  "oracle": ORACLE[c["problem"]], **r} for c, r in rows if c["part"] == "transpile"]
    fits = growth_fits(transpile)
    per_backend = verdict(fits)
    di = {(r["M"], r["N_c"]) for r in transpile if r["problem"] == "double integrator"}
    cp = {(r["M"], r["N_c"]) for r in transpile if r["problem"] == "cart pole"}
    skipped = [{"problem": "cart pole", "M": M, "N_c": n_c, "key_qubits": M * n_c} for M, n_c in sorted(di - cp)]
    noise = noise_rows(rows)
    cross = crossover(rows)
    fault = fault_tolerant_rows(rows, cross["c"])
    return {"transpile": transpile, "fits": fits, "verdict": per_backend, "skipped": skipped, "noise": noise,
            "queries_fit": queries_fit(rows), "classical_fit": classical_fit(rows), "crossover": cross,
            "fault_tolerant": fault,
            "conclusion": _conclusion(per_backend, noise, cross, skipped)}


def _conclusion(per_backend: dict, noise: list, cross: dict, skipped: list) -> str:
    parts = []
    for b, v in per_backend.items():
        parts.append(f"{b}: two-qubit gates ∝ N_c^{v['exponent_mean']:.2f} ({v['exponent_min']:.2f}…"
                     f"{v['exponent_max']:.2f}), depth ∝ N_c^{v['depth_exponent_mean']:.2f}")
    proportional = all(v["proportional"] for v in per_backend.values()) if per_backend else None
    claim = ("consistent with" if proportional else "not") if proportional is not None else "untested against"
    text = (f"Hardware (one Grover iteration, phase oracle, double-integrator windows at fixed M): "
            f"{'; '.join(parts)}: {claim} the paper's 'proportional to N_c' (k = 1 ± 0.15)"
            + ("" if proportional or not per_backend else
               f": {'super' if np.mean([v['exponent_mean'] for v in per_backend.values()]) > 1 else 'sub'}linear")
            + ".")
    for r in noise:
        if r["backend"] != "ideal" and r["problem"] == "double integrator":
            text += (f" On {r['backend']}'s noise the 4-bit window's minimum is measured with probability "
                     f"{r['p_marked']:.3f} after r*={r['rotations']} iterations (ideal {r['p_ideal']:.3f}, random "
                     f"{r['p_random']:.3f}); GroverMin succeeds in {r['gas_success']:.2f} of {r['seeds']} seeds "
                     f"(as many random guesses: {r['random_success']:.2f}).")
    found = [f"{t['toffoli_s'] * 1e6:g} µs/Toffoli: n = {t['n']} ({t['quantum_at_s']:.3g} s quantum against "
             f"{t['classical_at_s']:.3g} s classical{', extrapolated' if t['extrapolated'] else ''})"
             if t["n"] is not None else f"{t['toffoli_s'] * 1e6:g} µs/Toffoli: none up to n = {cross['bits'][-1]}"
             for t in cross["times"]]
    text += (f" No crossover: {cross['problem']}." if "problem" in cross else
             f" Crossover with exhaustive classical evaluation (queries ≈ {cross['c']:.2f}·√N, adder-oracle "
             f"Toffolis): {'; '.join(found)}.")
    if skipped:
        text += f" Skipped (lookup oracle past {LOOKUP_MAX_BITS} key qubits): {len(skipped)} cart-pole windows."
    return text


def fault_tolerant_rows(rows: list, c: float) -> list[dict]:
    """Part (c): per window and oracle, one iteration's estimate (the cell's) and a whole search's,
    ``Q = c·√N`` iterations in series (``physical_estimate``)."""
    out = []
    for cell, r in rows:
        if cell["part"] != "fault-tolerant":
            continue
        n = cell["M"] * cell["N_c"]
        queries = c * math.sqrt(2.0**n)
        oracle = "lookup" if cell["problem"] == "cart pole" else cell["oracle"]   # a cost vector's "phase"
        row = {"problem": cell["problem"], "M": cell["M"], "N_c": cell["N_c"], "oracle": oracle,
               "key_qubits": n, **{k: r[k] for k in COUNT_FIELDS},
               **{k: r[k] for k in r if k.startswith("iteration_")}, "queries": queries}
        row["clifford"] = r["clifford"]
        if math.isfinite(queries) and not r["clifford"]:
            counts = {k: r[k] for k in (*COUNT_FIELDS, "ccixCount")}
            search = physical_estimate(counts, math.ceil(queries))
            row.update({f"search_{k}": v for k, v in search._asdict().items()})
        out.append(row)
    return out


# --- table and figure -------------------------------------------------------------------------------

def _size(row: dict) -> str:
    return f"n={row['bits']}" if row["problem"] == "random dense" else f"M={row['M']}, N_c={row['N_c']}"


def _table(summary: dict) -> str:
    out = ["## (a) One Grover iteration on the fake devices", "",
           markdown_table(["problem", "oracle", "window", "backend", "level", "key+value qubits", "physical qubits",
                           "two-qubit gates", "depth", "two-qubit depth", "duration [s]", "success prob.",
                           "transpile [s]"],
                          [[r["problem"], r["oracle"], _size(r), r["backend"], r["level"],
                            f"{r['key_qubits']}+{r['value_qubits']}", r["physical_qubits"], r["two_qubit_gates"],
                            r["depth"], r["two_qubit_depth"], r["duration_s"], r["success_probability"],
                            r["seconds"]] for r in summary["transpile"]]), "",
           markdown_table(["backend", "level", "series", "M", "k (two-qubit gates)", "k (depth)", "R²"],
                          [[f["backend"], f["level"], f["series"], f["M"], f["exponent"], f["depth_exponent"], f["r2"]]
                           for f in summary["fits"]])]
    if summary["skipped"]:
        out += ["", "Skipped: " + ", ".join(f"cart pole M={s['M']}, N_c={s['N_c']} ({s['key_qubits']} key qubits)"
                                           for s in summary["skipped"])]
    out += ["", "## (b) GroverMin on the 4-bit windows under each backend's noise", "",
            markdown_table(["problem", "backend", "r*", "P(min) at r*", "ideal", "random", "two-qubit gates",
                            "calibrated success", "GroverMin success", "queries", "rounds", "random with as many"],
                           [[r["problem"], r["backend"], r["rotations"], r["p_marked"], r["p_ideal"], r["p_random"],
                             r["two_qubit_gates"], r["success_probability"], r["gas_success"], r["gas_queries"],
                             r["gas_rounds"], r["random_success"]] for r in summary["noise"]])]
    out += ["", f"## (c) Fault-tolerant cost (qdk, {FT_PHYSICAL}, error budget {FT_ERROR_BUDGET:g})", "",
            markdown_table(["problem", "oracle", "window", "logical qubits", "Toffolis", "T", "rotations",
                            "physical qubits", "code distance", "iteration [s]", "queries Q", "search: physical qubits",
                            "code distance", "search [s]"],
                           [[r["problem"], r["oracle"], f"M={r['M']}, N_c={r['N_c']}", r["numQubits"], r["cczCount"],
                             r["tCount"], r["rotationCount"], r["iteration_physical_qubits"],
                             r["iteration_code_distance"], r["iteration_runtime_s"], r["queries"],
                             r.get("search_physical_qubits"), r.get("search_code_distance"), r.get("search_runtime_s")]
                            for r in summary["fault_tolerant"]])]
    cross = summary["crossover"]
    out += ["", "## (d) Crossover with exhaustive classical evaluation", "",
            f"GroverMin's queries ≈ {cross['c']:.3g}·√N (analytic engine, random dense windows); classical "
            f"{cross['per_string_s']:.3g} s per string (all_costs on this machine, measured to n = "
            f"{cross['measured_up_to']}, extrapolated beyond); Toffolis per iteration: the adder oracle's closed "
            "form.", "",
            markdown_table(["s per Toffoli", "crossover n", "quantum [s]", "classical [s]", "classical extrapolated"],
                           [[t["toffoli_s"], t["n"], t["quantum_at_s"], t["classical_at_s"], t["extrapolated"]]
                            for t in cross["times"]])]
    return "\n".join(out)


def _figure(summary: dict, path: Path) -> Path:
    from quantgraph.studies.plotting import _save, _subplots

    fig, ((a, b), (c, d)) = _subplots(2, 2, figsize=(12, 8))
    for (backend_name, level, M), style in zip(dict.fromkeys(
            (r["backend"], r["level"], r["M"]) for r in summary["transpile"] if r["problem"] == "double integrator"),
            ["o-", "s--", "^-.", "v:"] * 8):
        sel = [r for r in summary["transpile"] if r["problem"] == "double integrator"
               and (r["backend"], r["level"], r["M"]) == (backend_name, level, M)]
        a.loglog([r["N_c"] for r in sel], [r["two_qubit_gates"] for r in sel], style,
                 label=f"{backend_name} L{level} M={M}")
    a.set_xticks([1, 2, 3], ["1", "2", "3"])
    a.minorticks_off()
    a.set_xlabel("N_c")
    a.set_ylabel("two-qubit gates per iteration")
    a.set_title("(a) double integrator, phase oracle")
    a.legend(fontsize=6, ncol=2)
    noise = summary["noise"]
    labels = ["\n".join([*r["problem"].split(), r["backend"].replace("fake_", "")]) for r in noise]
    x = np.arange(len(noise))
    b.bar(x - 0.2, [r["p_marked"] for r in noise], 0.4, label="P(min) at r*")
    b.bar(x + 0.2, [r["gas_success"] for r in noise], 0.4, label="GroverMin success")
    b.plot(x, [r["p_random"] for r in noise], "k_", markersize=20, label="random guess")
    b.set_xticks(x, labels, fontsize=7)
    b.set_ylim(0, 1.35)
    b.set_title("(b) 4-bit windows under device noise")
    b.legend(fontsize=7, loc="upper center", ncol=3)
    for (problem, oracle), style in zip(dict.fromkeys((r["problem"], r["oracle"]) for r in summary["fault_tolerant"]),
                                        ["o", "s", "^"] * 4):
        sel = sorted((r for r in summary["fault_tolerant"] if (r["problem"], r["oracle"]) == (problem, oracle)),
                     key=lambda r: r["key_qubits"])
        label = f"{problem}, {oracle}"
        (line,) = c.semilogy([r["key_qubits"] for r in sel], [r.get("search_runtime_s") for r in sel], style,
                             label=f"{label}: search")
        c.semilogy([r["key_qubits"] for r in sel], [r["iteration_runtime_s"] for r in sel], style,
                   color=line.get_color(), markerfacecolor="none", label=f"{label}: one iteration")
    c.set_xlabel("key qubits n = M·N_c")
    c.set_ylabel(f"fault-tolerant runtime [s] ({FT_PHYSICAL})")
    c.set_title("(c) surface-code estimates (qdk)")
    c.legend(fontsize=6)
    cross = summary["crossover"]
    split = sum(n <= cross["measured_up_to"] for n in cross["bits"])
    d.semilogy(cross["bits"][:split], cross["classical_s"][:split], "k-", label="classical all_costs (fitted)")
    d.semilogy(cross["bits"][split - 1:], cross["classical_s"][split - 1:], "k--", label="classical, extrapolated")
    for t in cross["times"]:
        (line,) = d.semilogy(cross["bits"], t["quantum_s"], label=f"GroverMin, {t['toffoli_s'] * 1e6:g} µs/Toffoli")
        if t["n"] is not None:
            d.plot([t["n"]], [t["quantum_at_s"]], "o", color=line.get_color())
            d.annotate(f"n={t['n']}", (t["n"], t["quantum_at_s"]), fontsize=7, xytext=(4, -10),
                       textcoords="offset points")
    d.set_xlabel("window bits n")
    d.set_ylabel("seconds per window search")
    d.set_title("(d) crossover")
    d.legend(fontsize=7)
    return _save(fig, path)


def _fields(cell: dict) -> dict:
    return FIELDS[cell["part"]]


STUDY = Study("hardware", _grid, _evaluate, _summarize, _memory, _table, _figure, _fields, batch=20)
