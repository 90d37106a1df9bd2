"""Threshold policies of the global stage: where each window's GroverMin starts (one object each).

A policy is a hashable object with ``start(τ, incumbent_cost) -> τ_start``
(traced; ``τ`` is the carried threshold, ``incumbent_cost`` the previous
plan's shifted cost in this window, ``+inf`` without one) and
``keeps_incumbent`` (static: a window where nothing beats ``τ_start`` keeps
the incumbent instead of the best string measured).

* ``Paper``: Alg. 1 as written, ``τ`` carried across windows (``τ ← min(τ, ℓ_min)``).
* ``Shifted`` (default): the previous plan shifted by one step is the incumbent.
* ``Cold``: ``τ = +∞`` every window.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class Paper:
    name = "paper"
    keeps_incumbent = False

    def start(self, tau, incumbent_cost):
        return tau


@dataclasses.dataclass(frozen=True)
class Shifted:
    name = "shifted"
    keeps_incumbent = True

    def start(self, tau, incumbent_cost):
        return incumbent_cost


@dataclasses.dataclass(frozen=True)
class Cold:
    name = "cold"
    keeps_incumbent = False

    def start(self, tau, incumbent_cost):
        return jnp.float64(jnp.inf)


POLICY_OBJECTS = {policy.name: policy for policy in (Paper(), Shifted(), Cold())}


def is_policy(obj) -> bool:
    """Whether ``obj`` has the policy protocol (``start`` and ``keeps_incumbent``)."""
    return callable(getattr(obj, "start", None)) and isinstance(getattr(obj, "keeps_incumbent", None), bool)
