"""GroverMin's schedules: growth of the rotation bound ``m`` and stopping rules (one object each).

On a failed round ``m ← grow(m, √N)``; on an improvement ``m ← 1``.  A
schedule is a hashable object with ``grow(m, cap)`` (traced) and
``rounds_to_cap(cap)`` (static: rounds from ``m = 1`` to the cap, for the
round limit).  ``Geometric(λ)``: ``m ← min(λ m, √N)``, the paper's ``λ = 2``,
Boyer–Brassard–Høyer–Tapp's ``6/5``, Dürr–Høyer's ``8/7``.
"""

from __future__ import annotations

import dataclasses
import math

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
# (traced: queries since the last improvement, consecutive failures at the cap, √N, the patience)
# and ``patience_rounds(patience)`` (static: rounds it may wait per improvement, for the round limit).


@dataclasses.dataclass(frozen=True)
class Stagnation:
    """Stop once ``patience·√N`` queries have passed without improvement."""

    name = "stagnation"

    def converged(self, since, failures_at_cap, cap, patience):
        return since >= patience * cap

    def patience_rounds(self, patience: float) -> float:
        return 4 * patience


@dataclasses.dataclass(frozen=True)
class CapFailures:
    """Stop after ``patience`` consecutive failures with ``m`` at its cap (the paper's rule)."""

    name = "cap_failures"

    def converged(self, since, failures_at_cap, cap, patience):
        return failures_at_cap >= patience

    def patience_rounds(self, patience: float) -> float:
        return 4 * patience


@dataclasses.dataclass(frozen=True)
class Budget:
    """Never converge: run to the query budget."""

    name = "budget"

    def converged(self, since, failures_at_cap, cap, patience):
        return jnp.bool_(False)

    def patience_rounds(self, patience: float) -> float:
        return 4 * 22.5


STOP_OBJECTS = {rule.name: rule for rule in (Stagnation(), CapFailures(), Budget())}


def is_stop_rule(obj) -> bool:
    """Whether ``obj`` has the stopping-rule protocol (``converged`` and ``patience_rounds``)."""
    return callable(getattr(obj, "converged", None)) and callable(getattr(obj, "patience_rounds", None))
