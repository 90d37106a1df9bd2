"""The circuits room: gate-level Grover circuits on Qiskit Aer, the verification of the JAX engines.

Everything lives in ``grover_circuits`` (imports Qiskit and Aer itself); the
names are re-exported here: ``from quantgraph import circuits``.
"""

from quantgraph.circuits.grover_circuits import (MAX_SIMULATED_QUBITS, IntegerQubo, Simulation,
                                                 arithmetic_oracle, depolarizing_noise, diffusion, grover_circuit,
                                                 lookup_oracle, resources, simulate, simulate_rotations, tabulate,
                                                 table_source, to_integer, value_register_width, verify_instances)

__all__ = ["MAX_SIMULATED_QUBITS", "IntegerQubo", "Simulation", "arithmetic_oracle", "depolarizing_noise", "diffusion",
           "grover_circuit", "lookup_oracle", "resources", "simulate", "simulate_rotations", "table_source", "tabulate", "to_integer",
           "value_register_width", "verify_instances"]
