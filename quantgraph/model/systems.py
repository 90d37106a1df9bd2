"""Discrete-time dynamics ``x_{k+1} = f(x_k, u_k)`` and rollouts.

* ``LinearSystem``: ``x_{k+1} = A x_k + B u_k``; ``from_continuous`` is the
  exact zero-order hold ``[[A, B], [0, I]] = expm([[A_c, B_c], [0, 0]]·dt)``.
* ``double_integrator(dt)``: ``A = [[1, dt], [0, 1]]``, ``B = [dt²/2, dt]``.
* ``CartPole``: state ``(q, θ, q̇, θ̇)``, ``θ = 0`` upright, force ``u`` on the
  cart; three models (``cart_pole_accelerations``): ``"paper"``, the paper's
  eq. cart_pole as printed (``θ̇`` in the last term of ``q̈``, the default);
  ``"point-mass"``, its Lagrangian form (``θ̇²`` there); ``"rod"``, the
  Barto–Sutton–Anderson rod (``4/3``, ``l`` the half length).  Integrated as
  in the authors' script: ``v ← v + a·dt``, ``p ← p + v_old·dt + a·dt²``.
  The equations are written once, on ``model.ops.MathOps``, and CasADi reuses them.

Every system has ``n_states``, ``n_inputs``, ``is_linear`` and a pure
``step(x, u, ops=JAX_OPS)``; systems are pytrees, so ``jax.grad`` reaches their parameters.
A system with ``is_linear = True`` also has fields ``A``, ``B``: its windows are solved as
the QUBO of ``x⁺ = A x + B u`` and ``step`` is never called there, so ``TrajectoryProblem``
verifies ``step(x, u) = A x + B u`` at a few points (``check_linearity``: a sample, no proof)
and traces ``step`` once (``check_step``) before it trusts either, and ``solve`` verifies it
again along the closed loop it ran (``check_linear_loop``), refusing the result on a mismatch.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import jax.scipy.linalg
import numpy as np

from quantgraph._checks import (SMALLEST_NORMAL, as_real_array, check_int, check_normal, check_pytree, check_shape,
                                is_concrete, pytree_dataclass, set_field)
from quantgraph.model.ops import JAX_OPS, MathOps, check_indexing, trace_user


def system(cls=None, *, static: tuple[str, ...] = ()):
    """Make a class a quantgraph system: a frozen dataclass registered as a JAX pytree, so that
    ``solve`` and ``solve_batch`` can compile over it and ``jax.grad`` reaches its fields (the
    parameters); names in ``static`` are compile-time constants (strings, flags: hashable).  The
    class defines ``n_states``, ``n_inputs`` (class attributes) and ``step(self, x, u, ops=JAX_OPS)``,
    written on ``ops`` (``quantgraph.MathOps``: ``sin``, ``cos``, ``exp``, ``tanh``, ``sqrt``, ``abs``,
    ``atan2``, ``clip``, ``stack``, ``matvec``, ``quad``)
    so that the CasADi references trace the same equations.  ``is_linear`` defaults to ``False``;
    ``is_linear = True`` needs fields (or attributes) ``A`` and ``B``, the discrete-time matrices of
    ``step`` (``x⁺ = A x + B u``), which the windows use instead of ``step``.

    Examples:
        A pendulum ``(θ, ω)`` under a torque, its length a parameter that ``jax.grad`` reaches:

        >>> import jax
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> @qg.system
        ... class Pendulum:
        ...     dt: float
        ...     length: float
        ...     n_states = 2   # plain class attributes, not fields
        ...     n_inputs = 1
        ...     def step(self, x, u, ops=qg.JAX_OPS):
        ...         acc = -9.81 / self.length * ops.sin(x[0]) + u[0]
        ...         return ops.stack([x[0] + self.dt * x[1], x[1] + self.dt * acc])
        >>> pendulum = Pendulum(dt=0.1, length=1.0)
        >>> pendulum.is_linear   # the default: its windows are rolled out
        False
        >>> xs = qg.rollout(pendulum, jnp.array([0.5, 0.0]), jnp.zeros((3, 1)))   # (T + 1, n_x)
        >>> [round(float(theta), 4) for theta in xs[:, 0]]
        [0.5, 0.5, 0.453, 0.3589]
        >>> def final_angle(length):
        ...     return qg.rollout(Pendulum(0.1, length), jnp.array([0.5, 0.0]), jnp.zeros((3, 1)))[-1, 0]
        >>> print(f"{float(jax.grad(final_angle)(1.0)):.6f}")   # a longer pendulum falls more slowly
        0.141095
    """
    if isinstance(static, str) or not all(isinstance(v, str) for v in static):
        raise TypeError(f"static must be a tuple of field names, got {static!r}")

    def wrap(klass):
        if not isinstance(klass, type):
            raise TypeError(f"@quantgraph.system decorates a class, got {type(klass).__name__}")
        if dataclasses.is_dataclass(klass):
            raise TypeError(f"{klass.__name__} is a dataclass already (decorated twice?); @quantgraph.system makes "
                            "it one")
        fields = set(getattr(klass, "__annotations__", {}))
        for attr in ("n_states", "n_inputs", "is_linear"):
            if attr in fields:
                raise TypeError(f"{klass.__name__}.{attr} has a type annotation, which makes it a field (a traced "
                                f"parameter); write it as a plain class attribute: {attr} = …")
        unknown = [v for v in static if v not in fields]
        if unknown:
            raise TypeError(f"static names {unknown} are not fields of {klass.__name__} (its fields: "
                            f"{sorted(fields)})")
        if not callable(getattr(klass, "step", None)):
            raise TypeError(f"{klass.__name__} must define step(self, x, u, ops=JAX_OPS), the next state "
                            f"x_{{k+1}} = f(x_k, u_k); got {getattr(klass, 'step', None)!r}")
        if not hasattr(klass, "is_linear"):
            klass.is_linear = False
        linear = klass.is_linear
        if not isinstance(linear, property):  # a property is checked on the instance (check_system)
            _check_is_linear(klass.__name__, linear)
            missing = [m for m in ("A", "B") if m not in fields and not hasattr(klass, m)]
            if linear and missing:
                raise TypeError(_missing_matrices(klass.__name__, missing))
        klass.__quantgraph_static__ = tuple(static)
        return pytree_dataclass(klass, meta=tuple(static))

    return wrap if cls is None else wrap(cls)


def _check_is_linear(name: str, value) -> None:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}.is_linear must be True or False, got {value!r}")


def _missing_matrices(name: str, missing: list[str]) -> str:
    return (f"{name}.is_linear is True, so its windows are solved as x⁺ = A x + B u from its A and B (step is "
            f"never called there), but it has no {' and no '.join(missing)}: add fields A (n_states × n_states) "
            "and B (n_states × n_inputs) holding the discrete-time matrices of step, or set is_linear = False "
            "(the windows then roll step out)")


def check_system(system) -> None:
    """Refuse, with the reason, an object that is not a quantgraph system (see ``system``):
    ``n_states``/``n_inputs`` positive ints, a pytree of numeric leaves, hashable static fields,
    a boolean ``is_linear`` and, when it is true, ``A`` ``(n_x, n_x)`` and ``B`` ``(n_x, n_u)``
    real arrays (finite where concrete).  Shapes only: ``check_step`` and ``check_linearity``
    look at what ``step`` computes."""
    name = type(system).__name__
    if isinstance(system, type):
        raise TypeError(f"system must be an instance ({system.__name__}()), not the class {system.__name__}")
    for attr in ("n_states", "n_inputs", "step"):
        if not hasattr(system, attr):
            raise TypeError(f"system must have {attr!r}; got {name}")
    if not callable(system.step):
        raise TypeError(f"{name}.step must be a method step(x, u, ops=JAX_OPS), got {system.step!r}")
    for attr in ("n_states", "n_inputs"):
        check_int(f"{name}.{attr}", getattr(system, attr), 1)
    leaves = check_pytree("system", system, "decorate its class with @quantgraph.system (a frozen dataclass whose "
                          "fields are its parameters), or register it with jax.tree_util")
    for leaf in leaves:
        try:
            numeric = not isinstance(leaf, (str, bytes)) and jnp.issubdtype(jnp.result_type(leaf), jnp.number)
        except (TypeError, ValueError):
            numeric = False
        if not numeric:
            raise TypeError(f"system {name} has a field of value {leaf!r}, which is not a number or an array: "
                            "list such fields in @quantgraph.system(static=(...)) to make them compile-time "
                            "constants")
    for field in getattr(type(system), "__quantgraph_static__", ()):
        value = getattr(system, field)
        try:
            hash(value)
        except TypeError:
            raise TypeError(f"{name}.{field} is a static field (a compile-time constant, compared and hashed by jit), "
                            f"so it must be hashable; got {type(value).__name__} {value!r}: use a tuple, a string or "
                            "a number, or make it a (non-static) array field") from None
    _check_is_linear(name, getattr(system, "is_linear", False))
    if getattr(system, "is_linear", False):
        _check_matrices(system)


def _check_matrices(system) -> None:
    """``A`` ``(n_x, n_x)`` and ``B`` ``(n_x, n_u)`` of an ``is_linear`` system: real, finite
    where concrete (the window QUBO reads their shapes)."""
    name, n_x, n_u = type(system).__name__, system.n_states, system.n_inputs
    missing = [m for m in ("A", "B") if not hasattr(system, m)]
    if missing:
        raise TypeError(_missing_matrices(name, missing))
    for field, shape in (("A", (n_x, n_x)), ("B", (n_x, n_u))):
        value = getattr(system, field)
        try:
            dtype = jnp.result_type(value)
        except (TypeError, ValueError):
            dtype = None
        if (dtype is None or not isinstance(value, (np.ndarray, jax.Array))
                or not (jnp.issubdtype(dtype, jnp.floating) or jnp.issubdtype(dtype, jnp.integer))):
            raise TypeError(f"{name}.{field} must be a real array of shape {shape} (is_linear is True: the window "
                            f"QUBO multiplies by it), got {type(value).__name__} {value!r}; pass a numpy or JAX "
                            "array, e.g. jnp.asarray(...)")
        if tuple(jnp.shape(value)) != shape:
            raise ValueError(f"{name}.{field} must have shape {shape} (n_states = {n_x}, n_inputs = {n_u}: "
                             f"x⁺ = A x + B u), got shape {tuple(jnp.shape(value))}")
        if is_concrete(value) and not np.all(np.isfinite(np.asarray(value))):
            raise ValueError(f"{name}.{field} must be finite (no NaN or inf), got {np.asarray(value)!r}")
        check_normal(f"{name}.{field}", value)


def _call_step(system, x, u):
    return system.step(x, u)


def check_step(system, x: jax.Array, u: jax.Array) -> None:
    """Trace ``system.step(x, u)`` once on abstract values (``ops.trace_user``, as the solver
    compiles it): it must return one array of shape ``(n_states,)`` and ``x``'s float dtype (the
    solver's scans carry the state in it).  Refused otherwise, naming the class's ``step``, what it
    returned and what is required; a Python ``if`` on a traced value is refused with advice.  A
    system of one's own is then run once (``ops.check_indexing``): an index past the end of ``x`` or
    ``u`` (more components than ``n_states``/``n_inputs`` declare), which JAX clamps silently, is
    refused.  Works on tracers (only shapes are used; traced values are replaced by zeros)."""
    where = f"{type(system).__name__}.step"
    n_x = system.n_states
    x_dtype = jnp.result_type(x)
    inputs = (f"x of shape {tuple(jnp.shape(x))} ({x_dtype}) and u of shape {tuple(jnp.shape(u))} "
              f"({jnp.result_type(u)})")
    out = trace_user(where, _call_step, (system, x, u), inputs)
    required = f"one array of shape ({n_x},) (n_states = {n_x}) and dtype {x_dtype}"
    if not isinstance(out, jax.ShapeDtypeStruct):
        got = "None" if out is None else f"a {type(out).__name__} ({jax.tree.structure(out)})"
        raise TypeError(f"{where}(x, u) must return {required}; it returned {got} (stack the components into "
                        "one vector with ops.stack)")
    if tuple(out.shape) != (n_x,):
        hint = " (a column vector: return a flat vector, e.g. ops.stack([...]) of scalars)" if (
            tuple(out.shape) == (n_x, 1)) else ""
        raise ValueError(f"{where}(x, u) must return {required}; it returned shape {tuple(out.shape)}{hint}")
    if out.dtype != x_dtype:
        what = ("integers" if jnp.issubdtype(out.dtype, jnp.integer) else "booleans" if out.dtype == jnp.bool_
                else "complex numbers" if jnp.issubdtype(out.dtype, jnp.complexfloating) else str(out.dtype))
        raise TypeError(f"{where}(x, u) must return {required}; it returned dtype {out.dtype} ({what}): compute "
                        f"the next state in floats (e.g. x + dt * v, not integer arithmetic or a cast), in {x_dtype}")
    if type(system) not in (LinearSystem, CartPole):  # the shipped ones index within n_states, n_inputs
        check_indexing(where, _call_step, (system, x, u),
                       f"x has n_states = {n_x} entries and u has n_inputs = {system.n_inputs}: make them match "
                       f"what {where} reads")


LINEARITY_RTOL = 1e-9  # step(x, u) against A x + B u, relative to the size of their terms


@jax.jit
def _linear_parts(system, xs, us):
    """``step(x, u)``, ``A x + B u`` and ``|A||x| + |B||u|`` at each point (rows of ``xs``, ``us``)."""
    def one(x, u):
        A, B = jnp.asarray(system.A, jnp.float64), jnp.asarray(system.B, jnp.float64)
        return system.step(x, u), A @ x + B @ u, jnp.abs(A) @ jnp.abs(x) + jnp.abs(B) @ jnp.abs(u)

    return jax.vmap(one)(xs, us)


def linearity_points(n_x: int, u_min, u_max, x0=None, state_bounds=None, n_random: int = 4):
    """Where ``check_linearity`` compares: ``(0, 0)``, ``(x0, u_min)``, ``(x0, u_max)`` and
    ``n_random`` fixed pseudo-random points, ``u`` uniform on the grid's box, ``x`` uniform on the
    state box where it is finite and normal with scale ``max(1, |x0|)`` elsewhere."""
    rng = np.random.default_rng(20240527)
    lo, hi = np.asarray(u_min, np.float64), np.asarray(u_max, np.float64)
    start = np.zeros(n_x) if x0 is None else np.asarray(x0, np.float64)
    scale = np.maximum(1.0, np.abs(start))
    xs = rng.normal(size=(n_random, n_x)) * scale
    if state_bounds is not None:
        lower, upper = (np.broadcast_to(np.asarray(b, np.float64), (n_x,)) for b in state_bounds)
        box = np.isfinite(lower) & np.isfinite(upper)
        xs[:, box] = rng.uniform(lower[box], upper[box], size=(n_random, int(box.sum())))
    us = rng.uniform(lo, hi, size=(n_random, lo.shape[0]))
    xs = np.concatenate([np.zeros((1, n_x)), start[None], start[None], xs])
    us = np.concatenate([np.zeros((1, lo.shape[0])), lo[None], hi[None], us])
    return xs, us


def check_linearity(system, xs, us, rtol: float = LINEARITY_RTOL) -> None:
    """Refuse an ``is_linear`` system whose ``step`` is not ``x⁺ = A x + B u`` (what its windows
    are solved as): ``|step(x, u) − (A x + B u)| ≤ rtol·(|A||x| + |B||u| + |step(x, u)|)`` at every
    point (rows of ``xs``, ``us``; see ``linearity_points``), so an offset at ``(0, 0)`` is refused
    too.  A sample of points cannot prove linearity (a saturation outside them passes):
    ``check_linear_loop`` checks the points a solve visits.
    Needs concrete values: a system with traced leaves is not checked here (``solve_batch``
    checks a batched problem's elements once their values exist, ``problem.check_elements``).
    The shipped ``LinearSystem`` is ``A x + B u`` by definition and passes without a call."""
    if not getattr(system, "is_linear", False) or type(system) is LinearSystem:
        return
    if not all(is_concrete(leaf) for leaf in jax.tree.leaves(system)):
        return
    f, lin, size = (np.asarray(a) for a in _linear_parts(system, jnp.asarray(xs), jnp.asarray(us)))
    gap, bad = _mismatch(f, lin, size, rtol)
    if not bad.any():
        return
    i = int(np.argwhere(bad)[0, 0])
    name = type(system).__name__
    with np.printoptions(precision=6):
        raise ValueError(
            f"{name}.is_linear is True, so its windows are solved as x⁺ = A x + B u and {name}.step is never "
            f"called there, but the two disagree: at x = {np.asarray(xs)[i]}, u = {np.asarray(us)[i]}, step gives "
            f"{f[i]} and A x + B u gives {lin[i]} (off by up to {_largest(gap[i]):.3g}). "
            "Either set is_linear = False (the windows then roll step out), or make A and B the discrete-time "
            "matrices of step (for ẋ = A_c x + B_c u, LinearSystem.from_continuous gives the exact zero-order "
            "hold; an Euler step x + dt·(A_c x + B_c u) has A = I + dt·A_c, B = dt·B_c)")


def _mismatch(f, lin, size, rtol):
    """``|f − lin|`` and, per point (last axis reduced), whether it passes ``rtol·(size + |f|)``
    (NaN counts as a mismatch; equal infinities do not)."""
    gap = np.abs(f - lin)
    return gap, (~(gap <= rtol * (size + np.abs(f))) & (f != lin)).any(axis=-1)


_batched_linear_parts = jax.jit(jax.vmap(_linear_parts))   # one system per batch element


def check_linear_loop(system, xs, us, plans, batched: bool = False, rtol: float = LINEARITY_RTOL) -> None:
    """Refuse a closed loop whose windows were the QUBO of ``x⁺ = A x + B u`` (an ``is_linear``
    system) where ``step`` is not: ``check_linearity``'s test, with the real ``step``, at every
    applied transition ``(x_k, u_k)``, ``k < T``, and along each window ``t``'s chosen plan as the
    windows predicted it, ``z_0 = x_t``, ``z_{j+1} = A z_j + B p_j`` (``j < N_c``).  ``xs``
    ``(…, T+1, n_x)``, ``us`` ``(…, T, n_u)``, ``plans`` ``(…, W, N_c, n_u)``, leading axes a batch
    (``batched``: the system's leaves carry it too).  One vectorised ``step`` over all points;
    points with a non-finite ``x`` or ``u`` (a diverged loop) are not compared.  The shipped
    ``LinearSystem``, ``A x + B u`` by definition, and traced values are not checked."""
    if type(system) is LinearSystem or not all(is_concrete(leaf) for leaf in (*jax.tree.leaves(system), xs)):
        return
    xs, us, plans = (np.asarray(a, np.float64) for a in (xs, us, plans))
    lead = xs.shape[:-2]  # () for one solve, (B,) for a batch
    xs, us, plans = (a.reshape((-1,) + a.shape[len(lead):]) for a in (xs, us, plans))
    A, B = (np.asarray(m, np.float64) for m in (system.A, system.B))
    A, B = (np.broadcast_to(m.reshape((-1,) + m.shape[-2:]), (xs.shape[0],) + m.shape[-2:]) for m in (A, B))
    n_t, (n_w, n_c) = us.shape[1], plans.shape[1:3]
    z, predicted = xs[:, :n_w], []
    for j in range(n_c):  # the window's linear prediction: N_c small steps, all windows at once
        predicted.append(z)
        z = np.einsum("bij,bwj->bwi", A, z) + np.einsum("bij,bwj->bwi", B, plans[:, :, j])
    points_x = np.concatenate([xs[:, :-1], np.stack(predicted, 2).reshape(xs.shape[0], -1, xs.shape[-1])], 1)
    points_u = np.concatenate([us, plans.reshape(xs.shape[0], -1, us.shape[-1])], 1)
    if batched:
        parts = _batched_linear_parts(system, jnp.asarray(points_x), jnp.asarray(points_u))
    else:
        flat = _linear_parts(system, jnp.asarray(points_x.reshape(-1, xs.shape[-1])),
                             jnp.asarray(points_u.reshape(-1, us.shape[-1])))
        parts = [a.reshape(points_x.shape) for a in flat]
    f, lin, size = (np.asarray(a) for a in parts)
    gap, bad = _mismatch(f, lin, size, rtol)
    bad &= np.isfinite(points_x).all(-1) & np.isfinite(points_u).all(-1)
    if not bad.any():
        return
    b, i = (int(v) for v in np.argwhere(bad)[0])
    where = (f"the applied transition at time step k = {i}" if i < n_t else
             f"window t = {(i - n_t) // n_c}'s predicted step k = {(i - n_t) // n_c + (i - n_t) % n_c} "
             f"(its plan's row {(i - n_t) % n_c})")
    element = f" (element {b} of the batch)" if lead else ""
    name = type(system).__name__
    with np.printoptions(precision=6):
        raise ValueError(
            f"{name}.is_linear is True, so this solve's windows were the QUBO of x⁺ = A x + B u, but {name}.step "
            f"is not A x + B u along the closed loop{element}: at {where}, x = {points_x[b, i]}, "
            f"u = {points_u[b, i]}, step gives {f[b, i]} and A x + B u gives {lin[b, i]} (off by up to "
            f"{_largest(gap[b, i]):.3g}). The construction's check samples a few points and cannot prove "
            f"linearity; this solve is refused. Set is_linear = False on {name} (the windows then roll step "
            "out), or make step exactly A x + B u")


@pytree_dataclass
class LinearSystem:
    """``x_{k+1} = A x + B u``. ``A``: ``(n_x, n_x)``; ``B``: ``(n_x, n_u)`` (or ``(n_x,)``).

    Examples:
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> plant = qg.LinearSystem(A=[[0.9]], B=[0.5])   # x⁺ = 0.9 x + 0.5 u; B of shape (n_x,) is one input
        >>> plant.n_states, plant.n_inputs, plant.B.shape
        (1, 1, (1, 1))
        >>> print(f"{float(plant.step(jnp.array([1.0]), jnp.array([2.0]))[0]):.6g}")
        1.9
    """

    A: jax.Array
    B: jax.Array

    def __post_init__(self):
        A = as_real_array("A", self.A, ndim=2)
        if A.shape[0] != A.shape[1] or A.shape[0] == 0:
            raise ValueError(f"A must be square and non-empty, got shape {tuple(A.shape)}")
        B = as_real_array("B", self.B, ndim=(1, 2))
        if B.ndim == 1:
            B = B[:, None]
        if B.shape[0] != A.shape[0] or B.shape[1] == 0:
            raise ValueError(f"B must have shape ({A.shape[0]}, n_u) with n_u >= 1 to match "
                             f"A of shape {tuple(A.shape)}, got {tuple(B.shape)}")
        check_normal("A", A)
        check_normal("B", B)
        set_field(self, "A", A)
        set_field(self, "B", B)

    is_linear = True

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    def step(self, x: jax.Array, u: jax.Array, ops: MathOps = JAX_OPS) -> jax.Array:
        return ops.matvec(self.A, x) + ops.matvec(self.B, u)

    @classmethod
    def from_continuous(cls, Ac, Bc, dt) -> "LinearSystem":
        """Exact zero-order-hold discretisation of ``ẋ = A_c x + B_c u`` with step ``dt``.

        Examples:
            The double integrator ``ẋ = (v, u)`` held for ``dt = 0.1``, which is
            ``double_integrator(0.1)``:

            >>> import quantgraph as qg
            >>> plant = qg.LinearSystem.from_continuous([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], dt=0.1)
            >>> [[round(float(a), 6) for a in row] for row in plant.A]
            [[1.0, 0.1], [0.0, 1.0]]
            >>> [round(float(b), 6) for b in plant.B[:, 0]]   # dt²/2 and dt
            [0.005, 0.1]
        """
        Ac = as_real_array("Ac", Ac, ndim=2)
        Bc = as_real_array("Bc", Bc, ndim=(1, 2))
        if Bc.ndim == 1:
            Bc = Bc[:, None]
        n, m = Ac.shape[0], Bc.shape[1]
        check_shape("Ac", Ac, ((n, n),))
        check_shape("Bc", Bc, ((n, m),))
        dt = _positive("dt", dt)
        if is_concrete(dt) and is_concrete(Ac) and is_concrete(Bc):
            given = np.concatenate([np.asarray(Ac), np.asarray(Bc)], axis=1)
            if ((given != 0) & (np.abs(given) * float(dt) < SMALLEST_NORMAL)).any():
                raise ValueError(f"dt = {float(dt)!r} makes a nonzero entry of [Ac, Bc]·dt fall below float64's "
                                 f"smallest normal {SMALLEST_NORMAL:.3g}, which XLA flushes to 0 on CPU: use a "
                                 "larger dt or rescale time")
        block = jnp.zeros((n + m, n + m)).at[:n, :n].set(Ac).at[:n, n:].set(Bc)
        phi = jax.scipy.linalg.expm(block * dt)
        if all(is_concrete(v) for v in (phi, dt, Ac, Bc)) and not np.all(np.isfinite(np.asarray(phi))):
            _refuse_overflowing_hold(np.asarray(Ac), np.asarray(Bc), float(dt))
        return cls(phi[:n, :n], phi[:n, n:])


def double_integrator(dt: float = 0.1) -> LinearSystem:
    """Position/velocity under a force: the paper's double integrator (exact ZOH)."""
    dt = _positive("dt", dt)
    _check_step_normal(dt, 2, "B[0, 0] = dt²/2", 0.5)
    return LinearSystem(jnp.array([[1.0, dt], [0.0, 1.0]]), jnp.array([[dt**2 / 2], [dt]]))


CART_POLE_MODELS = ("paper", "point-mass", "rod")


def cart_pole_accelerations(model: str, params, theta, theta_dot, force, ops: MathOps = JAX_OPS):
    """``(q̈, θ̈)`` of a cart-pole ``model``, the one transcription of its equations.

    ``params = (m, M, l, g)``: pole mass, cart mass, length, gravity; ``θ = 0``
    upright, ``F`` the force on the cart, ``μ(θ) = M + m sin²θ``.

    * ``"paper"``: the paper's eq. cart_pole exactly as printed (and as the
      authors' script codes it), with ``θ̇`` (not ``θ̇²``) in the last term of ``q̈``::

          θ̈ = ((cos θ / l) F + ((m + M) g / l) sin θ − m cos θ sin θ θ̇²) / μ(θ)
          q̈ = (F + m cos θ sin θ g − m l sin θ θ̇) / μ(θ)

    * ``"point-mass"``: the same point mass ``m`` at distance ``l`` from the pivot
      (at ``(q − l sin θ, l cos θ)``), from its Lagrangian: the paper's equations
      with ``θ̇²`` in the last term of ``q̈`` (``m l sin θ θ̇²``).
    * ``"rod"``: the Barto–Sutton–Anderson uniform rod, ``l`` its *half* length::

          θ̈ = (g sin θ − cos θ (F + m l θ̇² sin θ)/(m + M)) / (l (4/3 − m cos²θ/(m + M)))
          q̈ = (F + m l (θ̇² sin θ − θ̈ cos θ)) / (m + M)
    """
    if model not in CART_POLE_MODELS:
        raise ValueError(f"model must be one of {CART_POLE_MODELS}, got {model!r}")
    m, M, l, g = params
    sin, cos = ops.sin(theta), ops.cos(theta)
    if model == "rod":
        total = m + M
        push = (force + m * l * theta_dot**2 * sin) / total
        theta_acc = (g * sin - cos * push) / (l * (4.0 / 3.0 - m * cos**2 / total))
        return push - m * l * theta_acc * cos / total, theta_acc
    mu = M + m * sin**2
    rate = theta_dot if model == "paper" else theta_dot**2
    theta_acc = ((cos / l) * force + ((m + M) * g / l) * sin - m * cos * sin * theta_dot**2) / mu
    cart_acc = (force + m * cos * sin * g - m * l * sin * rate) / mu
    return cart_acc, theta_acc


@pytree_dataclass(meta=("model",))
class CartPole:
    """Nonlinear cart pole; parameters are pytree leaves (differentiable), ``model`` static.

    ``length``: pivot to the pole's centre of mass (the point mass of ``"paper"``
    and ``"point-mass"``; the half length of the ``"rod"``).
    """

    dt: jax.Array
    pole_mass: jax.Array
    cart_mass: jax.Array
    length: jax.Array
    gravity: jax.Array
    model: str = "paper"

    def __post_init__(self):
        if self.model not in CART_POLE_MODELS:
            raise ValueError(f"model must be one of {CART_POLE_MODELS}, got {self.model!r}")
        for name in ("dt", "pole_mass", "cart_mass", "length", "gravity"):
            set_field(self, name, _positive(name, getattr(self, name)))
        _check_step_normal(self.dt, 2, "the step's dt² terms", 1.0)

    is_linear = False
    n_states = 4
    n_inputs = 1

    @property
    def params(self):
        """``(m, M, l, g)``."""
        return self.pole_mass, self.cart_mass, self.length, self.gravity

    def accelerations(self, x, force, ops: MathOps = JAX_OPS):
        """``(q̈, θ̈)`` at state ``x`` under the cart force."""
        return cart_pole_accelerations(self.model, self.params, x[1], x[3], force, ops)

    def derivative(self, x, u, ops: MathOps = JAX_OPS):
        """``ẋ = (q̇, θ̇, q̈, θ̈)``: the ODE the step integrates."""
        cart_acc, theta_acc = self.accelerations(x, u[0], ops)
        return ops.stack([x[2], x[3], cart_acc, theta_acc])

    def step(self, x, u, ops: MathOps = JAX_OPS):
        """The script's integrator: ``v ← v + a·dt``, ``p ← p + v_old·dt + a·dt²``."""
        dt = self.dt
        cart_acc, theta_acc = self.accelerations(x, u[0], ops)
        return ops.stack([x[0] + x[2] * dt + cart_acc * dt**2, x[1] + x[3] * dt + theta_acc * dt**2,
                          x[2] + cart_acc * dt, x[3] + theta_acc * dt])


def cart_pole(dt: float = 0.05, pole_mass: float = 0.1, cart_mass: float = 1.0,
              length: float = 0.5, gravity: float = 9.81, model: str = "paper") -> CartPole:
    """The paper's cart pole (docs/paper.md): ``m = 0.1``, ``M = 1``, ``l = 0.5``, ``g = 9.81``;
    ``model`` ``"paper"`` (eq. cart_pole as printed), ``"point-mass"`` or ``"rod"``
    (see ``cart_pole_accelerations``).

    Examples:
        The state is ``(q, θ, q̇, θ̇)`` with ``θ = 0`` upright; one step of 1 N on the cart at rest:

        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> pole = qg.cart_pole()   # dt = 0.05
        >>> pole.n_states, pole.n_inputs, pole.model
        (4, 1, 'paper')
        >>> [round(float(v), 6) for v in pole.step(jnp.zeros(4), jnp.array([1.0]))]   # q̈ = 1, θ̈ = 2
        [0.0025, 0.005, 0.05, 0.1]
    """
    return CartPole(dt, pole_mass, cart_mass, length, gravity, model)


def rollout(system, x0: jax.Array, us: jax.Array) -> jax.Array:
    """States ``x_0 … x_T`` under controls ``us`` of shape ``(T, n_u)``; returns ``(T+1, n_x)``."""
    x0 = as_real_array("x0", x0, ndim=1)
    us = as_real_array("us", us, ndim=(1, 2))
    if us.ndim == 1:
        us = us[:, None]
    check_shape("x0", x0, ((system.n_states,),))
    if us.shape[1] != system.n_inputs:
        raise ValueError(f"us must have shape (T, {system.n_inputs}), got {tuple(us.shape)}")
    return _rollout(system, x0, us)


@jax.jit
def _rollout(system, x0, us):
    """``rollout`` compiled once per system type and shape (the system is a pytree)."""

    def advance(x, u):
        nxt = system.step(x, u)
        return nxt, nxt

    _, xs = jax.lax.scan(advance, x0, us)
    return jnp.concatenate([x0[None], xs])


def _largest(gap: np.ndarray) -> float:
    """The largest entry of ``gap``, NaN counting as the largest."""
    return float("nan") if np.isnan(gap).any() else float(gap.max())


def _check_step_normal(dt, power: int, what: str, factor: float) -> None:
    """Refuse a concrete ``dt`` whose ``factor·dt**power`` (``what``) overflows, underflows or is subnormal:
    computed in JAX, XLA on CPU flushes it to 0, so the model would drop the term silently."""
    if not is_concrete(dt):
        return
    try:
        value = factor * float(dt) ** power
    except OverflowError:
        value = np.inf
    if not np.isfinite(value):
        largest = float(np.finfo(np.float64).max) ** (1 / power)   # dt**power is formed first
        raise ValueError(f"dt = {float(dt)!r} makes {what} overflow float64 (past about 1.8e308), "
                         f"so the model would step to inf or NaN: use a smaller dt (below {largest:.2g}) or rescale "
                         "time")
    if value < SMALLEST_NORMAL:
        raise ValueError(f"dt = {float(dt)!r} makes {what} = {value!r}, below float64's smallest normal "
                         f"{SMALLEST_NORMAL:.3g}, which XLA flushes to 0 on CPU: use a larger dt "
                         f"(at least {(SMALLEST_NORMAL / factor) ** (1 / power):.2g}) or rescale time")


def _refuse_overflowing_hold(Ac: np.ndarray, Bc: np.ndarray, dt: float) -> None:
    """``from_continuous``'s refusal of a zero-order hold ``exp([[Ac, Bc], [0, 0]]·dt)`` that overflows."""
    with np.errstate(over="ignore", invalid="ignore"):
        growth = float(np.max(np.linalg.eigvals(Ac).real)) * dt if np.all(np.isfinite(Ac * dt)) else np.inf
        scale = float(np.max(np.abs(np.concatenate([Ac, Bc], axis=1)))) * dt
    raise ValueError(
        f"LinearSystem.from_continuous: the zero-order hold exp([[Ac, Bc], [0, 0]]·dt) overflows float64 at "
        f"dt = {dt!r} (the largest |entry| of [Ac, Bc]·dt is {scale:.3g}; max Re λ(Ac)·dt = {growth:.3g}, and "
        "exp(x) overflows past x ≈ 709, a polynomial term such as dt²/2 past dt ≈ 1e154): the discrete matrices "
        "A, B would hold inf or NaN. Use a smaller dt, or rescale time (and the state) so that ‖Ac‖·dt stays "
        "moderate")


def _positive(name: str, value) -> jax.Array:
    arr = as_real_array(name, value, ndim=0)
    if is_concrete(arr) and not float(arr) > 0:
        raise ValueError(f"{name} must be > 0, got {float(arr)}")
    return arr
