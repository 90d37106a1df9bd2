"""Search engines behind one protocol (``base.Engine``): one file per engine.

``analytic`` (exact, ``O(log N)`` per measurement), ``statevector`` (``O(N·r)``),
``tabulated`` (given distributions, or a host ``source`` that tabulates each
window, e.g. Aer under gate noise) and ``noise.Depolarized`` (global
depolarizing noise around any engine).  ``GasConfig(engine=...)`` takes a
name from ``ENGINES`` or any ``Engine`` instance.
"""

from quantgraph.search.engines.analytic import Analytic
from quantgraph.search.engines.base import Engine
from quantgraph.search.engines.noise import Depolarized
from quantgraph.search.engines.statevector import Statevector
from quantgraph.search.engines.tabulated import Tabulated

ENGINES = {"analytic": Analytic(), "statevector": Statevector(), "tabulated": Tabulated()}

__all__ = ["Engine", "Analytic", "Statevector", "Tabulated", "Depolarized", "ENGINES"]
