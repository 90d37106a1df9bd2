"""The window room: every string's cost in one receding-horizon window.

``spec`` (the ``Window``: start, control horizon, end, held tail, box and NaN
masking, defined once), ``qubo`` (the exact window QUBO of an LTI system with a
quadratic cost, and the blocked all-costs kernel), ``rollout`` (window costs of
any system by vmapped rollouts).
"""

from quantgraph.window.spec import Window, masked

__all__ = ["Window", "masked"]
