"""``TrajectoryProblem``: a system, a cost, a control grid, a horizon ``T`` and ``x0``.

The problem is minimise ``Σ_{k<T} ℓ_k(x_k, u_k) + φ(x_T)`` over controls on
the grid, subject to ``x_{k+1} = f(x_k, u_k)`` and, optionally, the state box
``lower ≤ x_k ≤ upper`` (strings that leave it are never marked).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import (as_float_array, check_int, check_shape, is_concrete, pytree_dataclass,
                               real_values, set_field)
from quantgraph.model.costs import Scales, check_cost, check_scales
from quantgraph.model.encoding import ControlGrid
from quantgraph.model.systems import check_linearity, check_step, check_system, linearity_points


@pytree_dataclass(meta=("horizon",))
class TrajectoryProblem:
    """A system, a cost, a control grid, a horizon ``T``, an initial state ``x0`` and an optional state box.

    The problem: minimise ``Σ_{k<T} ℓ_k(x_k, u_k) + φ(x_T)`` over controls on the grid.

    Attributes:
      system: ``LinearSystem``, ``CartPole`` or your own class decorated with
        ``@quantgraph.system`` (``n_states``, ``n_inputs``, ``step(x, u, ops)``; ``systems.system``);
        its ``step`` is traced once here (``check_step``), and an ``is_linear`` one, whose windows
        are the QUBO of ``A``, ``B``, must have ``step(x, u) = A x + B u`` (``check_linearity`` at
        a few points here; ``solve`` checks the closed loop's points, ``check_linear_loop``).
      cost: a cost (``costs.py``) with ``stage(x, u, k)`` and ``terminal(x)``.
      grid: ``ControlGrid`` (broadcast to the system's inputs); a pytree child, so its
        bounds are differentiable leaves and only its ``bits`` is static.
      horizon: ``T >= 1``.
      x0: ``(n_x,)`` initial state.
      state_bounds: ``None`` or ``(lower, upper)``, each ``(n_x,)``; use
        ``±inf`` for unbounded components.

    Examples:
        The double integrator from rest towards ``x = (1, 0)`` in four steps, on a 2-bit grid:

        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> problem = qg.TrajectoryProblem(
        ...     system=qg.double_integrator(dt=0.1),
        ...     cost=qg.QuadraticCost(Q=jnp.eye(2), R=0.1, P=10 * jnp.eye(2), x_ref=[1.0, 0.0]),
        ...     grid=qg.ControlGrid(-1.0, 1.0, bits=2), horizon=4, x0=[0.0, 0.0])
        >>> problem.n_states, problem.n_inputs, problem.window_bits(control_horizon=2)   # n = M·n_u·N_c
        (2, 1, 4)
        >>> problem.is_lti_quadratic   # so its windows are exact QUBOs (window_qubo)
        True
        >>> boxed = qg.TrajectoryProblem(problem.system, problem.cost, problem.grid, 4, [0.0, 0.0],
        ...                              state_bounds=([-jnp.inf, -0.5], [jnp.inf, 0.5]))   # |v| ≤ 0.5
        >>> bool(boxed.inside(jnp.array([2.0, 0.4]))), bool(boxed.inside(jnp.array([2.0, 0.6])))
        (True, False)
    """

    system: object
    cost: object
    grid: ControlGrid
    horizon: int
    x0: jax.Array
    state_bounds: tuple[jax.Array, jax.Array] | None = None

    def __post_init__(self):
        """Check the parts against each other: the system (``check_system``; ``step`` traced once,
        ``check_step``; an ``is_linear`` one's ``step`` against ``A x + B u``, ``check_linearity``),
        the cost (``check_cost``, ``check_dims``; its weights against the grid's and states' magnitudes,
        ``check_scales``: no window costs all below ``2**-970``), grid, horizon, ``x0`` and the state
        box.  Under ``jit``/``vmap``/``grad`` (traced leaves) only shapes and types are checked: the checks on
        values (positive masses, finite bounds, linearity) need the values, which ``check_elements``
        checks for a problem batched under ``vmap`` once they exist (``solve_batch`` calls it); a
        problem built inside a traced function is otherwise trusted for its values."""
        system, cost = self.system, self.cost
        check_system(system)
        if not isinstance(self.grid, ControlGrid):
            raise TypeError(f"grid must be a ControlGrid, got {type(self.grid).__name__}")
        n_x, n_u = system.n_states, system.n_inputs
        set_field(self, "grid", self.grid.broadcast(n_u))
        horizon = check_int("horizon", self.horizon, 1)
        set_field(self, "horizon", horizon)
        x0 = as_float_array("x0", self.x0, ndim=1)
        check_shape("x0", x0, ((n_x,),))
        set_field(self, "x0", x0)
        check_step(system, x0, self.grid.u_min)
        if not (hasattr(cost, "stage") and hasattr(cost, "terminal")):
            raise TypeError(f"cost must have stage() and terminal(); got {type(cost).__name__}")
        if hasattr(cost, "check_dims"):
            cost.check_dims(n_x, n_u, horizon)
        check_cost(cost, x0, self.grid.u_min)
        if all(is_concrete(leaf) for leaf in jax.tree.leaves((system, cost, self.grid, x0))):
            check_scales(cost, cost_scales(system, self.grid, x0))
        if self.state_bounds is not None:
            set_field(self, "state_bounds", _bounds(self.state_bounds, n_x, x0))
        if system.is_linear and all(is_concrete(b) for b in (self.grid.u_min, self.grid.u_max)):
            known = all(is_concrete(v) for v in (x0, *(self.state_bounds or ())))
            check_linearity(system, *linearity_points(n_x, self.grid.u_min, self.grid.u_max, x0 if known else None,
                                                      self.state_bounds if known else None))

    def check_elements(self) -> None:
        """Every constructor check on every element of a problem batched under ``jax.vmap`` (every
        leaf leading with ``B``), whose values went unchecked when it was built from tracers: each
        element ``i`` (every leaf's ``[i]``) is rebuilt through the constructors of its parts
        (system, cost terms, grid, problem: their ``__post_init__`` checks, linearity included) and
        a refusal is re-raised naming the element.  Traced leaves (under ``jit``) are not checked;
        a single (unbatched) problem was checked when built, and passes."""
        if jnp.ndim(self.x0) != 2:
            return
        leaves = jax.tree.leaves(self)
        if not all(is_concrete(leaf) for leaf in leaves):
            return
        n = int(jnp.shape(self.x0)[0])
        short = [np.shape(leaf) for leaf in leaves if np.shape(leaf)[:1] != (n,)]
        if short:
            raise ValueError(f"a batched problem needs every array leaf to lead with the batch axis B={n} (that of "
                             f"x0); one has shape {short[0]}")
        host = jax.tree.map(np.asarray, self)
        for i in range(n):
            element = jax.tree.map(lambda a: a[i], host)
            try:
                _rebuild(element)
            except (TypeError, ValueError) as err:
                kind = ValueError if isinstance(err, ValueError) else TypeError
                raise kind(f"element {i} of the batched problem: {err}") from err

    def with_bits(self, bits: int) -> "TrajectoryProblem":
        """The same problem on a grid of ``bits`` per input and the same bounds (works inside
        ``jit``: traced bounds are carried, not checked)."""
        return self._replaced(grid=ControlGrid(self.grid.u_min, self.grid.u_max, bits))

    def with_initial_state(self, x0: jax.Array) -> "TrajectoryProblem":
        """The same problem starting from ``x0`` (unchecked: works on tracers; ``solve_batch``
        checks a batch of initial states itself)."""
        return self._replaced(x0=x0)

    def _replaced(self, **fields) -> "TrajectoryProblem":
        """A copy with ``fields`` replaced, bypassing ``__post_init__`` (no checks on tracers)."""
        clone = object.__new__(TrajectoryProblem)
        for field in dataclasses.fields(self):
            object.__setattr__(clone, field.name, fields.get(field.name, getattr(self, field.name)))
        return clone

    @property
    def n_states(self) -> int:
        return self.system.n_states

    @property
    def n_inputs(self) -> int:
        return self.system.n_inputs

    @property
    def is_lti_quadratic(self) -> bool:
        """True when window costs are an exact QUBO (LTI system, one quadratic cost)."""
        return bool(getattr(self.system, "is_linear", False)) and bool(
            getattr(self.cost, "is_quadratic", False))

    def window_bits(self, control_horizon: int) -> int:
        """``n = M · n_u · N_c``."""
        return self.grid.window_bits(control_horizon)

    def inside(self, x: jax.Array) -> jax.Array:
        """Whether ``x`` lies in the state box (always true without one)."""
        if self.state_bounds is None:
            return jnp.bool_(True)
        lower, upper = self.state_bounds
        return jnp.all((x >= lower) & (x <= upper))


def cost_scales(system, grid: ControlGrid, x0) -> Scales:
    """The magnitudes the cost's weights meet (concrete values): the grid's largest ``|u|`` per
    input, and the states' reach ``|x0| + |B|·|u|max`` (a linear system; any other: ``|x0|``, a
    lower estimate)."""
    lo, hi = np.asarray(grid.u_min, np.float64), np.asarray(grid.u_max, np.float64)
    inputs = np.maximum(np.abs(lo), np.abs(hi))
    states = np.abs(np.asarray(x0, np.float64))
    linear = bool(getattr(system, "is_linear", False))
    if linear:
        with np.errstate(over="ignore"):   # an inf reach: its products are no longer below the floor
            states = states + np.abs(np.asarray(system.B, np.float64)) @ inputs
    return Scales(inputs, states, "the grid's largest |u| per input",
                  "the states' reach, |x0| + |B|·(largest |u|)" if linear else "|x0|", linear)


def trajectory_cost(problem: TrajectoryProblem, xs: jax.Array, us: jax.Array) -> jax.Array:
    """``Σ_k ℓ_k(x_k, u_k) + φ(x_T)`` of a trajectory: ``xs`` ``(T+1, n_x)``, ``us`` ``(T, n_u)``."""
    xs, us = as_float_array("xs", xs, ndim=2), as_float_array("us", us, ndim=2)
    if xs.shape[0] != us.shape[0] + 1:
        raise ValueError(f"xs must have one row more than us (x_0 … x_T for u_0 … u_{{T-1}}), got "
                         f"{tuple(xs.shape)} and {tuple(us.shape)}")
    ks = jnp.arange(us.shape[0])
    stages = jax.vmap(problem.cost.stage)(xs[:-1], us, ks)
    return jnp.sum(stages) + problem.cost.terminal(xs[-1])


def trajectory_feasible(problem: TrajectoryProblem, xs: jax.Array) -> jax.Array:
    """Whether every state of ``xs`` ``(T+1, n_x)`` lies in the problem's state box (true without one)."""
    return jnp.all(jax.vmap(problem.inside)(xs))


def _bounds(bounds, n_x: int, x0: jax.Array):
    try:
        lower, upper = bounds
    except (TypeError, ValueError) as err:
        raise ValueError(f"state_bounds must be a pair (lower, upper), got {bounds!r}") from err
    if not (is_concrete(lower) and is_concrete(upper)):  # traced (jit/vmap): shapes only
        out = tuple(jnp.broadcast_to(jnp.asarray(b, dtype=jnp.float64), (n_x,)) for b in (lower, upper))
        return out
    out = []
    for name, b in (("lower", lower), ("upper", upper)):
        arr = real_values(f"state_bounds {name}", b)
        arr = np.broadcast_to(arr, (n_x,)) if arr.ndim == 0 else arr
        if arr.shape != (n_x,) or np.any(np.isnan(arr)):
            raise ValueError(f"state_bounds {name} must be {n_x} numbers (inf allowed, not NaN), got {b!r}")
        out.append(arr)
    lower, upper = out  # numpy: inside jit, a jnp constant would be a tracer
    if np.any(lower > upper):
        raise ValueError(f"state_bounds must have lower <= upper, got {lower} and {upper}")
    if is_concrete(x0) and not np.all((np.asarray(x0) >= lower) & (np.asarray(x0) <= upper)):
        raise ValueError(f"x0={np.asarray(x0)} lies outside state_bounds [{lower}, {upper}]")
    return (jnp.asarray(lower), jnp.asarray(upper))


def _rebuild(obj):
    """``obj`` built again through its constructors, bottom up (dataclasses by their ``__init__``
    fields, tuples and lists item by item; anything else as it is), so that every ``__post_init__``
    check runs on its values."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = [f for f in dataclasses.fields(obj) if f.init]
        return type(obj)(**{f.name: _rebuild(getattr(obj, f.name)) for f in fields})
    if isinstance(obj, (tuple, list)) and not hasattr(obj, "_fields"):
        return type(obj)(_rebuild(item) for item in obj)
    return obj
