"""The analytic engine: ``O(log N)`` exact measurements from a table of the costs (``search.grover``)."""

from __future__ import annotations

import dataclasses

from quantgraph.search import grover
from quantgraph.search.engines.base import Engine


@dataclasses.dataclass(frozen=True)
class Analytic(Engine):
    """Exact for the ideal device: count ``t`` by binary search, draw the set, draw a member."""

    name = "analytic"
    bytes_per_string = 48   # costs, sorted values and indices, sort temporaries (XLA measures 24–42)
    vmap_bits = grover.WHOLE_SORT_BITS  # above, the pivot table's branches would both run under vmap

    def prepare(self, costs, extra=None):
        super().prepare(costs, extra)
        return grover.analytic_table(costs)

    def count(self, data, threshold):
        return grover.count_marked(data, threshold)

    def sample(self, data, key, threshold, rotations, marked_count):
        return grover.analytic_sample(data, key, threshold, rotations, marked_count)
