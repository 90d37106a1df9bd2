"""Result codes: why a search, a window or a reference solve ended (optimistix's ``RESULTS`` is the model).

``GasResult.status`` and ``Solution.status`` hold these codes as integers;
``RESULTS(code).message`` says what happened.  ``SolveError`` carries a code
and is what ``throw=True`` raises; the classical baselines (DP's state limit,
a failed CasADi solve) raise it with their own codes.  ``TimeBudgetExceeded``
is what a search stopped past its time budget raises (``search.budgets``).
"""

from __future__ import annotations

import enum


class RESULTS(enum.IntEnum):
    """Why a search, a window or a reference solve ended; ``RESULTS(code).message`` says it in words.

    Examples:
        ``GasResult.status`` and ``Solution.status`` hold these codes as integers:

        >>> from quantgraph.search.results import RESULTS
        >>> RESULTS(1).name
        'budget_spent'
        >>> print(RESULTS(1).message)
        the query budget ran out before the stopping rule fired (raise GasConfig.max_queries, or use stop='budget' if a fixed budget is meant)
        >>> int(RESULTS.infeasible), RESULTS(0) == RESULTS.successful
        (3, True)
    """
    successful = 0
    budget_spent = 1
    rounds_spent = 2
    infeasible = 3
    too_many_states = 4
    reference_failed = 5
    nan_costs = 6
    time_limit = 7
    search_failed = 8

    @property
    def message(self) -> str:
        return _MESSAGES[self]


_MESSAGES = {
    RESULTS.successful: "the stopping rule ended the search",
    RESULTS.budget_spent: "the query budget ran out before the stopping rule fired (raise GasConfig.max_queries, "
                          "or use stop='budget' if a fixed budget is meant)",
    RESULTS.rounds_spent: "the round limit ran out before the stopping rule fired (raise GasConfig.max_rounds)",
    RESULTS.infeasible: "every string of the window costs +inf (its predictions leave the state box, or the cost "
                        "is NaN)",
    RESULTS.too_many_states: "dynamic programming would hold more states than its limit",
    RESULTS.reference_failed: "the CasADi/IPOPT reference solve did not succeed",
    RESULTS.nan_costs: "the cost table holds NaN: those strings were never marked (give +inf to strings that "
                       "must never be marked)",
    RESULTS.time_limit: "the MIQP's time limit ran out before SCIP proved the window's optimum (raise "
                        "MiqpConfig.time_limit, or accept its best string)",
    RESULTS.search_failed: "the window's classical search ended on no feasible string, though the window has one "
                           "(give annealing more reads or sweeps: AnnealConfig)",
}


class TimeBudgetExceeded(ValueError):
    """A search stopped while it ran because it passed its engine's ``time_budget``
    (``search.budgets``: its estimate, checked before it started, was low)."""


class SolveError(RuntimeError):
    """A search or solve that did not succeed; ``result`` is its ``RESULTS`` code."""

    def __init__(self, result: RESULTS, detail: str = ""):
        self.result = RESULTS(result)
        super().__init__(f"{self.result.name}: {self.result.message}" + (f"; {detail}" if detail else ""))
