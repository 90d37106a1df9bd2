"""Classical dynamic programming over the merged trajectory tree.

The tree of a discretised problem has ``L^k`` nodes at depth ``k``
(``L = 2^(M·n_u)`` control strings), but nodes with the same state have the
same future, so they merge:  ``S_{k+1} = {f(x, u) : x ∈ S_k, u ∈ grid}`` with
the cost-to-come ``V_{k+1}(y) = min_{f(x,u)=y} V_k(x) + ℓ_k(x, u)``.  The
monolithic optimum is ``min_x V_T(x) + φ(x)``; the work is
``Σ_k |S_k|·L`` stage evaluations.  On a uniform grid an LTI system's states
lie on a lattice, so ``|S_k|`` grows polynomially in ``k`` (the double
integrator: ``O(k³L²)``); a nonlinear system's states rarely coincide and the
work is the tree's ``Σ L^k``.  States are merged when equal to ``decimals``
decimal places.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

from quantgraph._checks import check_int
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.search.results import RESULTS, SolveError
from quantgraph.window.spec import masked


class TooManyStates(SolveError, ValueError):
    """A step would expand more ``(state, control)`` pairs than ``max_expansions``
    (``RESULTS.too_many_states``)."""

    def __init__(self, detail: str):
        super().__init__(RESULTS.too_many_states, detail)


class DPResult(NamedTuple):
    """Exact optimum of the discretised problem over the whole horizon.

    ``cost`` ``Σ ℓ_k + φ(x_T)``; ``us`` ``(T, n_u)`` its controls;
    ``evaluations`` ``Σ_k |S_k|·L``; ``states`` ``|S_k|`` for ``k = 0 … T``.
    """

    cost: float
    us: np.ndarray
    evaluations: int
    states: tuple[int, ...]


def dynamic_programming(problem: TrajectoryProblem, max_expansions: int = 2**24,
                        decimals: int = 9) -> DPResult:
    """Forward DP with state merging (module docstring).

    Args:
      problem: a ``TrajectoryProblem``; its grid's bits fix ``L``.
      max_expansions: refuse a step that would expand more than this many
        ``(state, control)`` pairs (memory: ``~ 8·n_x`` bytes each, times a few).
      decimals: states equal to this many decimals are one node.
    """
    if not isinstance(problem, TrajectoryProblem):
        raise TypeError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    check_int("max_expansions", max_expansions, 1)
    check_int("decimals", decimals, 0, 15)
    grid = problem.grid
    n_strings = 2 ** grid.window_bits(1)
    controls = np.asarray(jax.vmap(lambda i: grid.controls_from_index(i, 1)[0])(np.arange(n_strings)))  # (L, n_u)
    step = jax.vmap(jax.vmap(problem.system.step, (None, 0)), (0, None))
    stage = jax.vmap(jax.vmap(problem.cost.stage, (None, 0, None)), (0, None, None))
    inside = jax.vmap(problem.inside)

    states = np.asarray(problem.x0, dtype=np.float64)[None]
    value = np.zeros(1)
    parents, choices, sizes, evaluations = [], [], [1], 0
    for k in range(problem.horizon):
        pairs = states.shape[0] * n_strings
        if pairs > max_expansions:
            raise TooManyStates(f"dynamic programming: step {k} would expand {states.shape[0]} states × "
                             f"{n_strings} controls = {pairs} pairs, more than max_expansions={max_expansions}")
        nxt = np.asarray(step(states, controls)).reshape(pairs, -1)
        total = (value[:, None] + np.asarray(stage(states, controls, k))).reshape(pairs)
        total = masked(total, np.asarray(inside(nxt)))
        evaluations += pairs
        _, node = np.unique(np.round(nxt, decimals), axis=0, return_inverse=True)
        node = node.reshape(-1)
        order = np.lexsort((total, node))  # by node, cheapest first
        first = order[np.r_[True, node[order][1:] != node[order][:-1]]]
        states, value = nxt[first], total[first]
        parents.append(first // n_strings)
        choices.append(first % n_strings)
        sizes.append(len(first))
    final = value + np.asarray(jax.vmap(problem.cost.terminal)(states))
    best = int(np.argmin(final))
    if not np.isfinite(final[best]):
        raise ValueError("dynamic programming: no control sequence keeps the state in the box")
    picks, node = [], best
    for parent, choice in zip(reversed(parents), reversed(choices)):
        picks.append(choice[node])
        node = parent[node]
    us = controls[np.asarray(picks[::-1])]
    return DPResult(float(final[best]), us, int(evaluations), tuple(sizes))
