"""The window room: every string's cost in one receding-horizon window.

``qubo`` (the exact window QUBO of an LTI system with a quadratic cost, and the
blocked all-costs kernel), ``rollout`` (window costs of any system by vmapped
rollouts; ``+inf`` for strings that leave the state box or are NaN).
"""
