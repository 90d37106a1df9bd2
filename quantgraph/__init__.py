"""quantgraph: receding-horizon Grover adaptive search for trajectory optimisation.

Implements QuantGraph (arXiv 2512.15476) with JAX kernels: exact window QUBOs,
an all-costs kernel, exact Grover simulation and GroverMin.

float64: costs with 1e8 terminal weights next to unit differences need it.
Importing the package enables JAX's float64 unless the environment sets
``JAX_ENABLE_X64``; a user who turns it off gets a warning at import, since
window costs then tie or reorder in float32.
"""

import os as _os
import warnings as _warnings

import jax as _jax

if "JAX_ENABLE_X64" not in _os.environ:
    _jax.config.update("jax_enable_x64", True)
elif not _jax.config.jax_enable_x64:
    _warnings.warn("quantgraph: JAX_ENABLE_X64 turns float64 off, so window costs are float32: terminal weights "
                   "like the paper's 1e8 swamp the unit differences that order the strings, and argmins can move. "
                   "Unset JAX_ENABLE_X64 (quantgraph then enables float64) or set it to 1.", stacklevel=2)

from quantgraph.model.encoding import ControlGrid, bits_from_index, index_from_bits  # noqa: E402
from quantgraph.model.ops import JAX_OPS, MathOps  # noqa: E402
from quantgraph.model.systems import CartPole, LinearSystem, cart_pole, double_integrator, rollout, system  # noqa: E402
from quantgraph.model.costs import AngleCost, FunctionCost, QuadraticCost, SumCost  # noqa: E402
from quantgraph.model.problem import TrajectoryProblem, trajectory_cost  # noqa: E402
from quantgraph.model.examples import cart_pole_bits, cart_pole_problem, double_integrator_problem  # noqa: E402
from quantgraph.window.qubo import Qubo, all_costs, evaluate, make_qubo, window_qubo  # noqa: E402
from quantgraph.window.rollout import plan_cost, window_costs  # noqa: E402
from quantgraph.search.grover import marked_probability, outcome_probabilities, statevector  # noqa: E402
from quantgraph.search.gas import GasConfig, GasResult, durr_hoyer_bound, grover_min  # noqa: E402
from quantgraph.solver.config import QuantGraphConfig  # noqa: E402
from quantgraph.solver.results import LocalResult, Solution  # noqa: E402
from quantgraph.solver.local import local_stage  # noqa: E402
from quantgraph.solver.receding import solve  # noqa: E402
from quantgraph.solver.batch import solve_batch  # noqa: E402
from quantgraph.graphs.dag import (GraphSolution, WeightedDAG, WeightedDigraph, dag_shortest_path,  # noqa: E402
                                   paper_static_graph, solve_graph)
from quantgraph.graphs.receding import GraphWalk, consistent_closure, dijkstra, landmark_heuristic  # noqa: E402
from quantgraph.cache import enable_compilation_cache  # noqa: E402

# circuits/ (Qiskit, Aer), references/continuous (CasADi) and studies/plotting (matplotlib)
# import their libraries themselves: `from quantgraph import circuits`.

__version__ = "0.1.0"

__all__ = [
    "ControlGrid", "bits_from_index", "index_from_bits",
    "JAX_OPS", "MathOps",
    "LinearSystem", "CartPole", "cart_pole", "double_integrator", "rollout", "system",
    "QuadraticCost", "AngleCost", "FunctionCost", "SumCost",
    "TrajectoryProblem",
    "Qubo", "make_qubo", "evaluate", "all_costs", "window_qubo",
    "plan_cost", "window_costs",
    "marked_probability", "outcome_probabilities", "statevector",
    "GasConfig", "GasResult", "grover_min", "durr_hoyer_bound",
    "QuantGraphConfig", "LocalResult", "Solution", "local_stage", "solve", "solve_batch",
    "trajectory_cost",
    "WeightedDAG", "WeightedDigraph", "GraphSolution", "GraphWalk", "solve_graph", "dag_shortest_path",
    "dijkstra", "landmark_heuristic", "consistent_closure", "paper_static_graph",
    "double_integrator_problem", "cart_pole_problem", "cart_pole_bits",
    "enable_compilation_cache",
]
