"""Fault-tolerant resource estimates of one Grover iteration and of a whole GroverMin search.

The physical estimate is Microsoft's resource estimator (``qdk.estimator``, surface or
Floquet code, T/CCZ factories), fed logical counts:

* ``oracle="adder"``: the closed form of ``adder.adder_counts`` (``cczCount`` = Toffolis,
  no T gates, no rotations; equal to qdk's own count of the lowered circuit, as the tests check);
* ``oracle="phase"``: qdk's count of the iteration lowered to ``{ccx, cx, rz, h, x}``
  (``transpile``, ``optimization_level=0``): the phase arithmetic's rotations and T gates.

**A whole search** is ``Q`` Grover iterations run one after the other on the same qubits
(GroverMin's rounds are sequential, and so are a round's iterations): its logical counts are one
iteration's times ``⌈Q⌉`` (``rotationDepth`` too; ``numQubits`` unchanged), estimated as one
program, so the code distance is the one that keeps the whole search within the error budget.
The rounds' state preparations and measurements (Clifford) and the classical evaluation of each
measured string are left out.  ``Q`` is GroverMin's expected oracle queries ``Σ r`` on the window
(``expected_queries``: the analytic engine's mean over seeds), unless given.
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_int, check_number
from quantgraph._extras import require
from quantgraph.circuits.adder import adder_counts
from quantgraph.circuits.integer import IntegerQubo
from quantgraph.circuits.oracles import ORACLES, grover_iteration

PHYSICAL_MODELS = ("qubit_gate_ns_e3", "qubit_gate_ns_e4", "qubit_gate_us_e3", "qubit_gate_us_e4",
                   "qubit_maj_ns_e4", "qubit_maj_ns_e6")
LOWERED_BASIS = ("ccx", "cx", "rz", "h", "x")


class PhysicalEstimate(NamedTuple):
    """qdk's estimate of one program: ``logical_qubits`` after its layout (``algorithmicLogicalQubits``),
    ``code_distance``, ``physical_qubits`` (algorithm and factories), ``runtime_s`` (wall time),
    ``t_states`` (T states consumed, 4 per CCZ) and ``t_factories``."""

    logical_qubits: int
    code_distance: int
    physical_qubits: int
    runtime_s: float
    t_states: int
    t_factories: int


class FaultTolerantEstimate(NamedTuple):
    """One iteration and a whole search: ``counts``/``search_counts`` are qdk's logical counts
    (``numQubits``, ``cczCount``, ``tCount``, ``rotationCount``, ...); ``queries`` the ``Q`` used;
    ``assumptions`` every setting the estimate rests on."""

    oracle: str
    queries: float
    counts: dict
    search_counts: dict
    iteration: PhysicalEstimate
    search: PhysicalEstimate
    assumptions: dict


def expected_queries(costs, samples: int = 256, seed: int = 0, config=None) -> float:
    """GroverMin's mean oracle queries ``Σ r`` on ``costs`` from a cold start, over ``samples``
    seeds (``config``: a ``GasConfig``, default the analytic engine)."""
    from quantgraph.search.gas import GasConfig

    samples = check_int("samples", samples, 1)
    config = GasConfig() if config is None else config
    if not isinstance(config, GasConfig):
        raise TypeError(f"config must be a GasConfig, got {type(config).__name__}")
    costs = jnp.asarray(np.asarray(costs, dtype=np.float64))
    keys = jax.random.split(jax.random.key(check_int("seed", seed, 0)), samples)
    return float(np.mean(np.asarray(_queries(costs, keys, config))))


@partial(jax.jit, static_argnums=2)
def _queries(costs, keys, config):
    """``Σ r`` of one GroverMin per key (one compiled program per table size, batch and config)."""
    from quantgraph.search.gas import grover_min_traced

    return jax.vmap(lambda key: grover_min_traced(costs, key, jnp.inf, config).queries)(keys)


def iteration_counts(window, threshold, oracle: str = "adder", value_qubits: int | None = None) -> dict:
    """qdk's logical counts of one Grover iteration (see the module docstring for each oracle)."""
    if oracle not in ORACLES:
        raise ValueError(f"oracle must be one of {ORACLES}, got {oracle!r}")
    if oracle == "adder":
        it = adder_counts(window, threshold, value_qubits).iteration
        return {"numQubits": it.qubits, "tCount": 0, "rotationCount": 0, "rotationDepth": 0,
                "cczCount": it.toffolis, "ccixCount": 0, "measurementCount": 0}
    from qiskit import transpile

    estimate = require("qdk.qiskit", "hardware", "fault_tolerant_estimate (qdk's resource estimator)").estimate
    lowered = transpile(grover_iteration(window, threshold, value_qubits, "phase"),
                        basis_gates=list(LOWERED_BASIS), optimization_level=0)
    return dict(estimate(lowered, skip_transpilation=True)["logicalCounts"])


def fault_tolerant_estimate(window, threshold, oracle: str = "adder", queries: float | None = None,
                            physical: str = "qubit_gate_us_e3", error_budget: float = 1e-2,
                            qec_scheme: str | None = None, max_t_factories: int | None = None,
                            value_qubits: int | None = None) -> FaultTolerantEstimate:
    """Surface-code (or Floquet-code) estimate of one iteration and of a whole GroverMin search.

    Args:
      window: an ``IntegerQubo`` (either oracle) or a cost vector (``"phase"``: the lookup oracle).
      threshold: ``τ`` of the iteration estimated (an integer for an ``IntegerQubo``).
      oracle: ``"adder"`` (Toffoli arithmetic) or ``"phase"`` (phase arithmetic / lookup).
      queries: ``Q`` iterations of the whole search (``> 0``); ``None``: ``expected_queries``.
      physical: qdk's qubit model, one of ``PHYSICAL_MODELS``.
      error_budget: the total failure probability allowed, in ``(0, 1)``, per program estimated.
      qec_scheme: ``"surface_code"`` or ``"floquet_code"`` (Majorana models only); ``None``: qdk's default.
      max_t_factories: a cap on parallel T factories (``None``: qdk's choice).
    """
    from quantgraph.search.grover import check_costs

    if oracle not in ORACLES:
        raise ValueError(f"oracle must be one of {ORACLES}, got {oracle!r}")
    if physical not in PHYSICAL_MODELS:
        raise ValueError(f"physical must be one of {PHYSICAL_MODELS}, got {physical!r}")
    error_budget = check_number("error_budget", error_budget, 0, 1, low_open=True)
    if error_budget >= 1:
        raise ValueError(f"error_budget must be a number in (0, 1), got {error_budget!r}")
    if qec_scheme not in (None, "surface_code", "floquet_code"):
        raise ValueError(f"qec_scheme must be None, 'surface_code' or 'floquet_code', got {qec_scheme!r}")
    if qec_scheme == "floquet_code" and not physical.startswith("qubit_maj"):
        raise ValueError(f"qec_scheme='floquet_code' needs a Majorana qubit model (qubit_maj_*), got {physical!r}")
    if max_t_factories is not None:
        max_t_factories = check_int("max_t_factories", max_t_factories, 1)
    if queries is not None:
        queries = check_number("queries", queries, 0, low_open=True)
    counts = iteration_counts(window, threshold, oracle, value_qubits)
    if not any(counts[k] for k in ("tCount", "rotationCount", "cczCount", "ccixCount", "measurementCount")):
        raise ValueError(f"the {oracle} iteration on this window is Clifford only (no T, CCZ or rotation): "
                         "qdk's estimator has no magic state to count")
    given = queries is not None
    if not given:
        costs = window.costs() if isinstance(window, IntegerQubo) else np.asarray(check_costs(window, 0.0)[0])
        queries = expected_queries(costs)
    rounds = math.ceil(queries)
    search_counts = {k: (v if k == "numQubits" else v * rounds) for k, v in counts.items()}
    params = {"qubitParams": {"name": physical}, "errorBudget": error_budget}
    if qec_scheme is not None:
        params["qecScheme"] = {"name": qec_scheme}
    if max_t_factories is not None:
        params["constraints"] = {"maxTFactories": max_t_factories}
    iteration, job = estimate_logical_counts(counts, params)
    search, _ = estimate_logical_counts(search_counts, params)
    assumptions = {"physical": physical, "error_budget": error_budget,
                   "qec_scheme": job["qecScheme"]["name"], "max_t_factories": max_t_factories,
                   "max_distillation_rounds": job.get("constraints", {}).get("maxDistillationRounds"),
                   "queries": queries, "queries_source": "given" if given else "expected_queries (analytic engine)",
                   "search_model": "ceil(Q) iterations in series: one iteration's logical counts × ceil(Q), "
                                   "qubits unchanged; state preparation, measurement and classical evaluation "
                                   "left out",
                   "counts_source": ("closed form (adder_counts)" if oracle == "adder" else
                                     f"qdk count of the iteration lowered to {list(LOWERED_BASIS)}"),
                   "t_states_per_ccz": 4}
    return FaultTolerantEstimate(oracle, float(queries), counts, search_counts, iteration, search, assumptions)


def estimate_logical_counts(counts: dict, params: dict) -> tuple[PhysicalEstimate, dict]:
    """qdk's physical estimate of a program's logical ``counts`` (qdk's ``LogicalCounts`` keys:
    ``numQubits``, ``tCount``, ``rotationCount``, ``rotationDepth``, ``cczCount``, ``ccixCount``,
    ``measurementCount``) under job ``params`` (e.g. ``{"qubitParams": {"name": "qubit_gate_ns_e3"},
    "errorBudget": 1e-3}``), and the job parameters qdk used (its defaults filled in)."""
    if not isinstance(counts, dict) or not isinstance(params, dict):
        raise TypeError(f"counts and params must be dicts, got {type(counts).__name__} and {type(params).__name__}")
    estimator = require("qdk.estimator", "hardware", "fault_tolerant_estimate (qdk's resource estimator)")
    result = estimator.LogicalCounts(counts).estimate(params)
    physical, breakdown = result["physicalCounts"], result["physicalCounts"]["breakdown"]
    return PhysicalEstimate(int(breakdown["algorithmicLogicalQubits"]), int(result["logicalQubit"]["codeDistance"]),
                            int(physical["physicalQubits"]), float(physical["runtime"]) * 1e-9,
                            int(breakdown["numTstates"]), int(breakdown["numTfactories"])), result["jobParams"]
