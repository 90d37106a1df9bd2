"""The tabulated engine: samples given distributions ``P[τ, r]`` (e.g. Aer under gate noise)."""

from __future__ import annotations

import dataclasses

from quantgraph.search import grover
from quantgraph.search.engines.base import Engine


@dataclasses.dataclass(frozen=True)
class Tabulated(Engine):
    """``extra`` is a ``grover.Tabulated`` (``circuits.tabulate``): one table per window, so it
    serves ``grover_min``, not the closed loop."""

    name = "tabulated"
    bytes_per_string = 16

    def prepare(self, costs, extra=None):
        if not isinstance(extra, grover.Tabulated):
            raise ValueError("the tabulated engine samples given distributions: pass tabulated= to grover_min "
                             "(a grover.Tabulated, e.g. from circuits.tabulate)")
        return extra

    def measure(self, data, key, threshold, rotations, marked_count, n_total):
        return grover.tabulated_sample(data, key, threshold, rotations)
