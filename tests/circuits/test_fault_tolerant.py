"""Fault-tolerant estimates (qdk's resource estimator) of one iteration and of a whole GroverMin search."""

import math

import numpy as np
import pytest

import quantgraph as qg
from quantgraph import circuits as C
from quantgraph.search.gas import durr_hoyer_bound


def _window():
    """3 variables, every linear and pair term nonzero (no enumeration needed: costs in numpy)."""
    U = np.array([[0, 3, -2], [0, 0, 5], [0, 0, 0]], np.int64)
    return C.IntegerQubo(U, np.array([-4, 2, -1], np.int64), 1, 1.0, math.nan, None)


def _costs(iq):
    bits = (np.arange(2**iq.n_bits)[:, None] >> np.arange(iq.n_bits)) & 1
    return np.einsum("si,ij,sj->s", bits, iq.U, bits) + bits @ iq.v + iq.w


def _finite_positive(estimate):
    for value in estimate:
        assert math.isfinite(value) and value > 0, estimate


def test_estimates_are_positive_finite_and_record_their_assumptions():
    iq = _window()
    tau = int(np.median(_costs(iq)))
    adder = C.fault_tolerant_estimate(iq, tau, "adder", queries=40.5)
    counts = C.adder_counts(iq, tau).iteration
    assert adder.counts["cczCount"] == counts.toffolis and adder.counts["numQubits"] == counts.qubits
    assert adder.counts["tCount"] == adder.counts["rotationCount"] == 0
    assert adder.search_counts["cczCount"] == 41 * counts.toffolis            # ⌈Q⌉ iterations in series
    assert adder.search_counts["numQubits"] == counts.qubits
    phase = C.fault_tolerant_estimate(iq, tau, "phase", queries=40.5, physical="qubit_maj_ns_e4",
                                      qec_scheme="floquet_code", error_budget=1e-3, max_t_factories=4)
    assert phase.counts["rotationCount"] > 0          # the phase arithmetic (its diffusion keeps a CCX)
    for estimate in (adder, phase):
        _finite_positive(estimate.iteration)
        _finite_positive(estimate.search)
        assert estimate.search.runtime_s > estimate.iteration.runtime_s
        assert estimate.search.code_distance >= estimate.iteration.code_distance
        assert estimate.queries == 40.5 and estimate.assumptions["queries_source"] == "given"
        assert "ceil(Q)" in estimate.assumptions["search_model"]
    assert adder.assumptions | {"search_model": None, "counts_source": None} == {
        "physical": "qubit_gate_us_e3", "error_budget": 1e-2, "qec_scheme": "surface_code", "max_t_factories": None,
        "max_distillation_rounds": 3, "queries": 40.5, "queries_source": "given", "search_model": None,
        "counts_source": None, "t_states_per_ccz": 4}
    assert phase.assumptions["physical"] == "qubit_maj_ns_e4" and phase.assumptions["qec_scheme"] == "floquet_code"
    assert phase.assumptions["error_budget"] == 1e-3 and phase.assumptions["max_t_factories"] == 4
    assert phase.iteration.t_factories <= 4 and phase.search.t_factories <= 4
    assert "qdk count" in phase.assumptions["counts_source"] and "closed form" in adder.assumptions["counts_source"]


def test_runtime_grows_with_queries_and_a_tighter_budget_costs_more():
    iq = _window()
    runs = [C.fault_tolerant_estimate(iq, 0, queries=q) for q in (1, 10, 100, 1000, 10_000)]
    runtimes = [r.search.runtime_s for r in runs]
    assert all(a < b for a, b in zip(runtimes, runtimes[1:]))
    assert all(a.search.code_distance <= b.search.code_distance for a, b in zip(runs, runs[1:]))
    assert runs[0].search == runs[0].iteration                               # one query is one iteration
    loose, tight = (C.fault_tolerant_estimate(iq, 0, queries=100, error_budget=e).search for e in (0.1, 1e-6))
    assert tight.code_distance > loose.code_distance and tight.physical_qubits > loose.physical_qubits


def test_default_queries_are_grover_mins_expected_queries():
    iq = _window()
    estimate = C.fault_tolerant_estimate(iq, 0)
    n_total = 2**iq.n_bits
    assert estimate.assumptions["queries_source"].startswith("expected_queries")
    assert estimate.queries == C.expected_queries(_costs(iq))                # the analytic engine's mean, seed 0
    assert 0 < estimate.queries <= durr_hoyer_bound(n_total) + math.sqrt(n_total)


@pytest.mark.parametrize("kwargs,error,match", [
    ({"oracle": "ripple"}, ValueError, r"oracle must be one of \('phase', 'adder'\)"),
    ({"queries": 0}, ValueError, "queries must be a finite number > 0"),
    ({"queries": -3.0}, ValueError, "queries must be a finite number > 0"),
    ({"queries": math.inf}, ValueError, "queries must be a finite number"),
    ({"error_budget": 0.0}, ValueError, "error_budget must be a finite number > 0"),
    ({"error_budget": 1.0}, ValueError, r"error_budget must be a number in \(0, 1\)"),
    ({"error_budget": math.nan}, ValueError, "error_budget must be a finite number"),
    ({"physical": "qubit_gate_xx"}, ValueError, "physical must be one of"),
    ({"qec_scheme": "color_code"}, ValueError, "qec_scheme must be"),
    ({"qec_scheme": "floquet_code"}, ValueError, "needs a Majorana qubit model"),
    ({"max_t_factories": 0}, ValueError, "max_t_factories must be >= 1"),
])
def test_bad_estimate_input(kwargs, error, match):
    with pytest.raises(error, match=match):
        C.fault_tolerant_estimate(_window(), 0, **({"queries": 10} | kwargs))


def test_the_adder_needs_an_integer_window_and_a_clifford_window_has_nothing_to_estimate():
    with pytest.raises(TypeError, match="adder oracle needs an IntegerQubo"):
        C.fault_tolerant_estimate(np.arange(4.0), 1.5, "adder", queries=10)
    with pytest.raises(TypeError, match="made integer first"):
        C.fault_tolerant_estimate(qg.make_qubo(np.zeros((2, 2)), np.ones(2)), 0, "phase", queries=10)
    clifford = C.IntegerQubo(np.zeros((1, 1), np.int64), np.array([1], np.int64), 0, 1.0, math.nan, None)
    with pytest.raises(ValueError, match="Clifford only"):
        C.fault_tolerant_estimate(clifford, 1, "adder", queries=10)


def test_estimate_logical_counts_is_public_and_grows_with_the_program():
    from quantgraph.circuits import estimate_logical_counts

    params = {"qubitParams": {"name": "qubit_gate_ns_e3"}, "errorBudget": 1e-3}
    small, used = estimate_logical_counts({"numQubits": 10, "cczCount": 100, "measurementCount": 10}, params)
    large, _ = estimate_logical_counts({"numQubits": 10, "cczCount": 10_000, "measurementCount": 10}, params)
    assert used["qubitParams"]["name"] == "qubit_gate_ns_e3"
    assert 0 < small.runtime_s < large.runtime_s and small.physical_qubits > 0
    with pytest.raises(TypeError, match="counts and params must be dicts"):
        estimate_logical_counts([("numQubits", 10)], params)
