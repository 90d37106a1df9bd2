"""The model room: what is optimised.

``encoding`` (the fixed-point control grid: bits ↔ controls), ``systems``
(LTI with zero-order hold; the cart poles: paper / point-mass / rod), ``costs``
(quadratic, angle, any function; they add), ``problem`` (``TrajectoryProblem``
and a trajectory's cost), ``examples`` (the paper's double integrator and cart pole).
"""
