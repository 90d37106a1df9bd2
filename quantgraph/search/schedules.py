"""Growth schedules of GroverMin's rotation bound ``m`` (one object per schedule).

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
