"""The circuits room: gate-level Grover circuits on Qiskit Aer, the verification of the JAX engines.

One module per concept, re-exported here (``from quantgraph import circuits``):

* ``integer``: real QUBO windows scaled and rounded to integers (``to_integer``);
* ``oracles``: the arithmetic and lookup phase oracles, the diffusion, ``grover_circuit``;
* ``adder``: the Toffoli-arithmetic oracle (``grover_circuit(..., oracle="adder")``) and its
  closed-form gate counts;
* ``simulation``: ideal statevector runs on Aer and the agreement suite with the JAX engines;
* ``noisy``: noisy outcome distributions on Aer's density-matrix simulator, tabulated or lazy;
* ``resources``: what a circuit costs after transpilation, on a gate basis or a device's calibrations;
* ``device``: outcome distributions sampled on a device (or its simulated noise) through a SamplerV2;
* ``fault_tolerant``: surface-code estimates of one iteration and a whole search (qdk's estimator).
"""

from quantgraph._extras import require

for _module in ("qiskit", "qiskit_aer"):
    require(_module, "circuits", "quantgraph.circuits (the Qiskit/Aer verification)")

from quantgraph.circuits.device import DEVICE_CACHE, DeviceCache, DeviceSource, device_source  # noqa: E402
from quantgraph.circuits.adder import (AdderCounts, GateCounts, adder_counts, adder_iteration,  # noqa: E402
                                      adder_oracle, ladder_diffusion)
from quantgraph.circuits.fault_tolerant import (PHYSICAL_MODELS, FaultTolerantEstimate,  # noqa: E402
                                               PhysicalEstimate, estimate_logical_counts, expected_queries,
                                               fault_tolerant_estimate, iteration_counts)
from quantgraph.circuits.integer import IntegerQubo, to_integer, value_register_width  # noqa: E402
from quantgraph.circuits.noisy import (DEFAULT_CACHE, MAX_DENSITY_MATRIX_QUBITS, DistributionCache,  # noqa: E402
                                       LazySource, depolarizing_noise, lazy_source, table_source, tabulate)
from quantgraph.circuits.oracles import (ORACLES, arithmetic_oracle, diffusion, grover_circuit,  # noqa: E402
                                        grover_iteration, lookup_oracle)
from quantgraph.circuits.resources import resources  # noqa: E402
from quantgraph.circuits.simulation import (MAX_SIMULATED_QUBITS, Simulation, simulate,  # noqa: E402
                                            simulate_rotations, verify_instances)

__all__ = ["DEFAULT_CACHE", "DEVICE_CACHE", "MAX_DENSITY_MATRIX_QUBITS", "MAX_SIMULATED_QUBITS", "ORACLES",
           "PHYSICAL_MODELS", "AdderCounts", "DeviceCache", "DeviceSource", "DistributionCache",
           "FaultTolerantEstimate", "GateCounts", "IntegerQubo", "LazySource", "PhysicalEstimate", "Simulation",
           "adder_counts", "adder_iteration", "adder_oracle", "arithmetic_oracle", "depolarizing_noise",
           "device_source", "diffusion", "estimate_logical_counts", "expected_queries", "fault_tolerant_estimate", "grover_circuit",
           "grover_iteration", "iteration_counts", "ladder_diffusion", "lazy_source", "lookup_oracle", "resources",
           "simulate", "simulate_rotations", "table_source", "tabulate", "to_integer", "value_register_width",
           "verify_instances"]
