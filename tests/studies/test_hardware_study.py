"""Study ``hardware`` (quick grid, through the command line), checked against what does not come from
the study: ``circuits.resources`` called directly on a circuit built here, Grover's closed form,
``device_source`` (SamplerV2 on a fake backend) for the active-qubit noise simulation, and the sweep
file itself for a resume."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("qiskit_ibm_runtime")
pytest.importorskip("qdk")

from quick_study import run_quick_study  # noqa: E402

from quantgraph.studies import run_study  # noqa: E402


def _lines(path):
    return path.read_text().splitlines(keepends=True)


def test_hardware_study(tmp_path):
    from qiskit_ibm_runtime.fake_provider import FakeTorino

    from quantgraph import circuits as C
    from quantgraph.model.examples import double_integrator_problem
    from quantgraph.studies import hardware
    from quantgraph.window.qubo import window_qubo

    s = run_quick_study("hardware", tmp_path)
    # (a) a finite growth exponent in N_c per backend, every metric priced
    assert set(s["verdict"]) == {"fake_torino", "fake_brisbane"}
    assert all(math.isfinite(f["exponent"]) for f in s["fits"])
    for row in s["transpile"]:
        assert row["physical_qubits"] >= row["qubits"] == row["key_qubits"] + row["value_qubits"]
        assert 0 < row["success_probability"] < 1 and "missing" not in row
    # the numbers: a count the study recorded equals circuits.resources on a circuit built here, afresh
    row = next(r for r in s["transpile"] if (r["problem"], r["backend"], r["M"], r["N_c"]) ==
               ("double integrator", "fake_torino", 2, 1))
    p = double_integrator_problem(bits=2)
    qubo = C.to_integer(window_qubo(p, p.x0, 0, 1), max_coefficient=64)
    low, high = qubo.bounds()
    direct = C.resources(C.grover_iteration(qubo, (low + high) // 2), FakeTorino(), 1)
    for key in ("qubits", "physical_qubits", "two_qubit_gates", "depth", "two_qubit_depth", "duration_s"):
        assert row[key] == direct[key], key
    # (b) the ideal row is Grover's closed form; the device's noise lies between it and a guess
    ideal, noisy = s["noise"]
    theta = math.asin(math.sqrt(1 / 16))
    assert ideal["p_marked"] == pytest.approx(math.sin(7 * theta) ** 2, abs=1e-12) and ideal["rotations"] == 3
    assert ideal["p_random"] < noisy["p_marked"] < ideal["p_marked"]
    # (c) the adder oracle's Toffolis are its closed form; the cart pole's 2-bit lookup is Clifford only
    ft = {(r["problem"], r["oracle"]): r for r in s["fault_tolerant"]}
    adder = ft[("double integrator", "adder")]
    assert adder["cczCount"] == C.adder_counts(qubo, (low + high) // 2).iteration.toffolis > 0
    assert adder["search_runtime_s"] > adder["iteration_runtime_s"] > 0
    assert ft[("cart pole", "lookup")]["clifford"] and "search_runtime_s" not in ft[("cart pole", "lookup")]
    # (d) a finite crossover at 1 µs per Toffoli, where the two runtimes cross
    cross = s["crossover"]
    assert math.isfinite(cross["c"]) and cross["per_string_s"] > 0
    fast = cross["times"][-1]
    assert fast["toffoli_s"] == 1e-6 and fast["n"] is not None
    assert fast["quantum_at_s"] < fast["classical_at_s"] and fast["extrapolated"]
    i = cross["bits"].index(fast["n"])
    assert i > 0
    assert fast["quantum_s"][i - 1] >= cross["classical_s"][i - 1]
    # resume: a deleted cell is run again, alone, and the summary is the same
    results = tmp_path / "hardware-quick.jsonl"
    lines = _lines(results)
    drop = next(k for k, line in enumerate(lines) if json.loads(line)["cell"] == {
        "part": "transpile", "problem": "double integrator", "M": 2, "N_c": 2, "backend": "fake_brisbane",
        "level": 1, "seed": 0})
    results.write_text("".join(lines[:drop] + lines[drop + 1:]))
    hardware._device_resources.cache_clear()   # transpile it again, not from this process's memo
    again = run_study("hardware", tmp_path, quick=True, progress=False)
    assert _lines(results) == lines[:drop] + lines[drop + 1:] + [_lines(results)[-1]]
    redone = json.loads(_lines(results)[-1])
    assert redone["cell"] == json.loads(lines[drop])["cell"]
    assert {k: v for k, v in redone["result"].items() if k != "seconds"} == \
        {k: v for k, v in json.loads(lines[drop])["result"].items() if k != "seconds"}
    assert again["crossover"] == s["crossover"] and again["noise"] == s["noise"]


def test_active_qubit_noise_is_the_fake_backends_sampler_bit_for_bit():
    """The active-qubit simulation (the backend's noise model on the qubits the circuit uses) gives
    the counts SamplerV2 gives on the whole fake backend, with the same seed (FakeManilaV2: 5 qubits)."""
    from qiskit_ibm_runtime.fake_provider import FakeManilaV2

    from quantgraph import circuits as C
    from quantgraph.studies import hardware

    manila = FakeManilaV2()
    costs = np.random.default_rng(0).permutation(16) + 0.5
    ours = hardware.source_class()(manila, 500, 1, 3, C.DeviceCache())
    runtime = C.device_source(manila, 500, 1, 3, C.DeviceCache())
    for r in (1, 3):
        assert np.array_equal(ours(costs, 2.0, r), runtime(costs, 2.0, r))
    assert ours.describe()["sampler"].startswith("qiskit_aer.AerSimulator")
