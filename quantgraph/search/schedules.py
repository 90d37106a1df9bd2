"""GroverMin's schedules: growth of the rotation bound ``m`` and stopping rules (one object each).

On a failed round ``m ← grow(m, √N)``; on an improvement ``m ← 1``.  A
schedule is a hashable object with ``grow(m, cap)`` (traced, a pure function of ``m``:
the chunked loop tabulates ``m`` after ``k`` failures once) and
``rounds_to_cap(cap)`` (static: rounds from ``m = 1`` to the cap, for the
round limit).  ``Geometric(λ)``: ``m ← min(λ m, √N)``, the paper's ``λ = 2``,
Boyer–Brassard–Høyer–Tapp's ``6/5``, Dürr–Høyer's ``8/7``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import jax.numpy as jnp

NAMED = {"paper": 2.0, "bbht": 6.0 / 5.0, "durr_hoyer": 8.0 / 7.0}


@dataclasses.dataclass(frozen=True)
class Geometric:
    """``m ← min(λ m, cap)``."""

    factor: float

    def grow(self, m, cap):
        return jnp.minimum(self.factor * m, cap)

    def rounds_to_cap(self, cap: float) -> float:
        return math.log(max(cap, 2.0)) / math.log(self.factor)


def is_schedule(obj) -> bool:
    """Whether ``obj`` has the schedule protocol (``grow`` and ``rounds_to_cap``)."""
    return callable(getattr(obj, "grow", None)) and callable(getattr(obj, "rounds_to_cap", None))


# ------------------------------------------------------------------ stopping rules
# A stopping rule is a hashable object with ``converged(since, failures_at_cap, cap, patience)``
# (traced: queries since the last improvement, consecutive failures at the cap, √N, the patience;
# a pure function of one round's scalars: the chunked loop maps it over a chunk of rounds)
# and ``patience_rounds(patience)`` (static: rounds it may wait per improvement, for the round limit).


@dataclasses.dataclass(frozen=True)
class StopRule:
    """A stopping rule from its parts: ``test(since, failures_at_cap, √N, patience) -> bool`` and
    ``rounds(patience)``, the rounds it may wait per improvement."""

    name: str
    test: Callable
    rounds: Callable

    def converged(self, since, failures_at_cap, cap, patience):
        return self.test(since, failures_at_cap, cap, patience)

    def patience_rounds(self, patience: float) -> float:
        return self.rounds(patience)


def stagnated(since, failures_at_cap, cap, patience):
    """``patience·√N`` queries since the last improvement."""
    return since >= patience * cap


def failed_at_cap(since, failures_at_cap, cap, patience):
    """``patience`` consecutive failures with ``m`` at its cap ``√N`` (the paper's rule)."""
    return failures_at_cap >= patience


def never(since, failures_at_cap, cap, patience):
    """Never converge: run to the query budget."""
    return jnp.bool_(False)


def four_times(patience):
    """The round limit of a stopping rule: four times its patience."""
    return 4 * patience


def default_budget_rounds(patience):
    """The round limit under ``stop='budget'``: ``4·22.5`` (the budget, not the rounds, ends the search)."""
    return 4 * 22.5


STAGNATION = StopRule("stagnation", stagnated, four_times)
CAP_FAILURES = StopRule("cap_failures", failed_at_cap, four_times)
BUDGET = StopRule("budget", never, default_budget_rounds)

STOP_OBJECTS = {rule.name: rule for rule in (STAGNATION, CAP_FAILURES, BUDGET)}


def is_stop_rule(obj) -> bool:
    """Whether ``obj`` has the stopping-rule protocol (``converged`` and ``patience_rounds``)."""
    return callable(getattr(obj, "converged", None)) and callable(getattr(obj, "patience_rounds", None))
