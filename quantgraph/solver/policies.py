"""Threshold policies of the global stage: where each window's GroverMin starts (one object each).

A policy is a hashable object with ``start(τ, incumbent_cost) -> τ_start``
(traced; ``τ`` is the carried threshold, ``incumbent_cost`` the previous
plan's shifted cost in this window, ``+inf`` without one) and
``keeps_incumbent`` (static: a window where nothing beats ``τ_start`` keeps
the incumbent instead of the best string measured).

* ``"paper"``: Alg. 1 as written, ``τ`` carried across windows (``τ ← min(τ, ℓ_min)``).
* ``"shifted"`` (default): the previous plan shifted by one step is the incumbent.
* ``"cold"``: ``τ = +∞`` every window.

``Policy`` builds one from its two parts; any object with the protocol will do.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax.numpy as jnp


@dataclasses.dataclass(frozen=True)
class Policy:
    """A threshold policy from its parts: ``choose(τ, incumbent_cost) -> τ_start`` and ``keeps_incumbent``."""

    name: str
    choose: Callable
    keeps_incumbent: bool

    def start(self, tau, incumbent_cost):
        return self.choose(tau, incumbent_cost)


def carried(tau, incumbent_cost):
    """Alg. 1's start threshold: the ``τ`` carried from earlier windows."""
    return tau


def incumbent(tau, incumbent_cost):
    """The shifted policy's start threshold: the incumbent plan's cost in this window."""
    return incumbent_cost


def infinite(tau, incumbent_cost):
    """The cold policy's start threshold: ``+∞`` (every string is marked at first)."""
    return jnp.float64(jnp.inf)


POLICY_OBJECTS = {policy.name: policy for policy in (
    Policy("paper", carried, keeps_incumbent=False),
    Policy("shifted", incumbent, keeps_incumbent=True),
    Policy("cold", infinite, keeps_incumbent=False))}


def is_policy(obj) -> bool:
    """Whether ``obj`` has the policy protocol (``start`` and ``keeps_incumbent``)."""
    return callable(getattr(obj, "start", None)) and isinstance(getattr(obj, "keeps_incumbent", None), bool)
