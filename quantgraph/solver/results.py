"""What the solver returns: ``LocalResult`` and ``Solution`` (closed loop, per-window records)."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph.search.results import RESULTS, SolveError

class LocalResult(NamedTuple):
    """Local stage: states ``(T+1, n_x)``, controls ``(T, n_u)``, true cost ``J_loc``,
    per-step queries and rounds ``(T,)``."""

    xs: jax.Array
    us: jax.Array
    cost: jax.Array
    queries: jax.Array
    rounds: jax.Array


class Solution(NamedTuple):
    """Closed loop of the global stage (``W = T − N_c + 1`` windows).

    ``xs`` ``(T+1, n_x)``, ``us`` ``(T, n_u)``, ``cost`` the true closed-loop
    cost by rollout, ``feasible`` whether ``xs`` is finite and stays in the state box and ``cost`` is finite;
    per window ``(W,)``: ``queries``, ``rounds``, ``thresholds`` (start
    threshold), ``window_cost`` (chosen string's window cost),
    ``window_min`` (the window's exact optimum), ``window_optimal`` (a finite
    cost equal to ``window_min``: a window with no feasible string is never optimal),
    ``status`` (a ``search.results.RESULTS`` code: how the window's search
    ended, or ``infeasible`` when its chosen string costs ``+inf``),
    ``improved`` (GroverMin beat the start threshold), ``fallback``
    (nothing beat it: the incumbent (``shifted``) or the best measured string
    (``paper``) was kept); ``plans`` ``(W, N_c, n_u)``; ``local`` the
    ``LocalResult`` or ``None``; ``streamed`` ``(W,)``: the window's costs were recomputed from its
    QUBO pass by pass (``engines.Streaming``: chosen, or picked because the window did not fit);
    ``window_states`` ``(W, n_x)``: the state each window planned from (the measured state under
    measurement noise; its prediction is the model's rollout of its plan from there);
    ``window_excess`` ``(W,)``: ``window_cost − window_min`` (``excess_costs``: ``≥ 0``, exactly 0
    where ``window_optimal``, NaN unchecked).  With a plant or a noise (``solve``'s ``plant``,
    ``process_noise``, ``measurement_noise``) ``xs`` are the true states of the plant and ``cost``
    their cost.
    The classical searches (``search="anneal"``/``"miqp"``, ``solver.host``) also record, per window,
    ``work`` (annealing: ``sweeps·n·reads`` spin updates or cost lookups; the MIQP: SCIP's nodes) and
    ``seconds`` (the search's wall time); both are ``None`` for the other searches.
    """

    xs: jax.Array
    us: jax.Array
    cost: jax.Array
    feasible: jax.Array
    queries: jax.Array
    rounds: jax.Array
    thresholds: jax.Array
    window_cost: jax.Array
    window_min: jax.Array
    window_optimal: jax.Array
    improved: jax.Array
    fallback: jax.Array
    plans: jax.Array
    local: LocalResult | None
    status: jax.Array
    streamed: jax.Array
    window_states: jax.Array
    window_excess: jax.Array
    work: jax.Array | None = None
    seconds: jax.Array | None = None


def excess_costs(window_cost, window_min) -> jax.Array:
    """Each window's miss: ``window_cost − window_min`` where it was not optimal, exactly 0 where it
    was (``window_optimal``), ``+inf`` where the window had no finite optimum (every string
    infeasible), NaN where unchecked (``window_min`` NaN).  A soft search's expectation, which
    may round below the optimum by an ulp, is clipped at 0."""
    optimal = jnp.isfinite(window_cost) & (window_cost == window_min)
    excess = jnp.where(jnp.isfinite(window_min), jnp.maximum(window_cost - window_min, 0.0), jnp.inf)
    return jnp.where(jnp.isnan(window_min), jnp.nan, jnp.where(optimal, 0.0, excess))


def failed_windows(status, stop: str):
    """Which windows did not succeed: every code but ``successful``, except a spent budget
    under the ``"budget"`` stopping rule (there it is the rule)."""
    status = np.asarray(status)
    budget_rule = getattr(stop, "name", stop) == "budget"
    ok = (status == RESULTS.successful) | ((status == RESULTS.budget_spent) & budget_rule)
    return ~ok


def raise_on_failure(solution: Solution, stop: str) -> None:
    """``SolveError`` for the first window (of the first key) whose search did not succeed."""
    status = np.asarray(solution.status)
    bad = np.argwhere(failed_windows(status, stop))
    if bad.size:
        where = tuple(int(i) for i in bad[0])
        code = RESULTS(int(status[where]))
        raise SolveError(code, f"window {where[-1]}" + (f" of key {where[0]}" if status.ndim == 2 else "")
                         + f" ({int(bad.shape[0])} windows in all)")
