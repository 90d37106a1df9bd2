"""The statevector engine: applies ``O_τ`` and ``D`` ``r`` times to a real state (``O(N·r)``)."""

from __future__ import annotations

import dataclasses

from quantgraph.search import grover
from quantgraph.search.engines.base import Engine


@dataclasses.dataclass(frozen=True)
class Statevector(Engine):
    """The general engine and the analytic one's cross-check: inverse-CDF draw from ``|ψ_r|²``."""

    name = "statevector"
    bytes_per_string = 40   # costs, the oracle's signs, the state, its squares and their cumulative sum

    def sample(self, data, key, threshold, rotations, marked_count):
        return grover.statevector_sample(data, key, threshold, rotations)
