"""The circuits room: gate-level Grover circuits on Qiskit Aer, the verification of the JAX engines.

Everything lives in ``grover_circuits`` (imports Qiskit and Aer itself); the
names are re-exported here: ``from quantgraph import circuits``.
"""

from quantgraph.circuits.grover_circuits import (DEFAULT_CACHE, MAX_DENSITY_MATRIX_QUBITS, MAX_SIMULATED_QUBITS,
                                                 DistributionCache, IntegerQubo, LazySource, Simulation,
                                                 arithmetic_oracle, depolarizing_noise, diffusion, grover_circuit,
                                                 lazy_source, lookup_oracle, resources, simulate, simulate_rotations,
                                                 table_source, tabulate, to_integer, value_register_width,
                                                 verify_instances)

__all__ = ["DEFAULT_CACHE", "MAX_DENSITY_MATRIX_QUBITS", "MAX_SIMULATED_QUBITS", "DistributionCache", "IntegerQubo",
           "LazySource", "Simulation", "arithmetic_oracle", "depolarizing_noise", "diffusion", "grover_circuit",
           "lazy_source", "lookup_oracle", "resources", "simulate", "simulate_rotations", "table_source", "tabulate",
           "to_integer", "value_register_width", "verify_instances"]
