"""Stage and terminal costs ``ℓ_k(x, u)`` and ``φ(x)``.

* ``QuadraticCost``: ``ℓ_k = (x − x_ref,k)ᵀ Q_k (x − x_ref,k) + (u − u_ref,k)ᵀ R_k (u − u_ref,k)``
  and ``φ = (x − x_ref,T)ᵀ P (x − x_ref,T)``; every weight and reference may
  be constant or given per stage (leading axis ``T``, or ``T + 1`` for
  ``x_ref`` whose last row is the terminal reference).
* ``AngleCost``: ``w ((sin θ_ref − sin θ)² + (cos θ_ref − cos θ)²)`` on one
  state component, the cart pole's wrap-free angle penalty.
* ``FunctionCost``: any JAX functions ``stage(x, u, k)`` and ``terminal(x)``.
* Costs add: ``QuadraticCost(...) + AngleCost(...)`` is a ``SumCost``.
* ``state_cost(x, k)``: the part of ``ℓ_k`` that depends on ``x`` only (the
  local stage's ``"next-stage"`` lookahead charges it on ``x_{k+1}``).

A cost is a pytree with ``stage(x, u, k)`` and ``terminal(x)``, written on
``model.ops`` (an optional ``ops`` argument) so CasADi reuses it; only a lone
``QuadraticCost`` on an LTI system yields an exact window QUBO (``is_quadratic``: the
QUBO reads its weights and references and never calls ``stage``).  ``check_cost`` is
what ``TrajectoryProblem`` asks of any cost, one's own included.
"""

from __future__ import annotations

import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import (QUBO_SMALLEST, as_float_array, check_int, check_normal, check_pytree, pytree_dataclass,
                                set_field)
from quantgraph.model.ops import JAX_OPS, MathOps, check_indexing, trace_user


class _Addable:
    def __add__(self, other):
        left = self.terms if isinstance(self, SumCost) else (self,)
        right = other.terms if isinstance(other, SumCost) else (other,)
        return SumCost(left + right)

    is_quadratic = False

    def check_dims(self, n_states: int, n_inputs: int, horizon: int) -> None:
        """Raise if the cost's shapes do not fit the problem (default: nothing to check)."""

    def state_cost(self, x, k, ops: MathOps = JAX_OPS):
        """The state part of ``ℓ_k`` (what ``ℓ_k`` charges on ``x`` alone)."""
        raise TypeError(f"{type(self).__name__} does not split its stage cost into a state part; "
                        "local_lookahead='next-stage' needs QuadraticCost, AngleCost or sums of them")

    def scale_products(self, scales: "Scales", name: str = "cost") -> list:
        """``(log10 p, text, bounded)`` of each weight's largest product ``p`` with the magnitudes it
        meets (``check_scales``; ``bounded``: ``p`` bounds what the weight adds, not only a lower
        estimate).  Here the weights are unknown (``FunctionCost``): one unbounded entry."""
        return [(-math.inf, f"{name} ({type(self).__name__}: weights unknown)", False)]


@pytree_dataclass
class QuadraticCost(_Addable):
    """Quadratic tracking cost. Shapes: ``Q`` ``(n_x, n_x)`` or ``(T, n_x, n_x)``;
    ``R`` ``(n_u, n_u)`` or ``(T, n_u, n_u)`` (a scalar for one input); ``P``
    ``(n_x, n_x)`` (default 0); ``x_ref`` ``(n_x,)`` or ``(T + 1, n_x)`` (default 0);
    ``u_ref`` ``(n_u,)`` or ``(T, n_u)`` (default 0).  ``Q``, ``R``, ``P`` are stored as
    their symmetric parts ``(W + Wᵀ)/2``: the cost is the same, and the window QUBO's
    linear terms ``2 Γᵀ W d`` hold only for a symmetric ``W``.

    Examples:
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> cost = qg.QuadraticCost(Q=jnp.eye(2), R=0.1, P=10 * jnp.eye(2), x_ref=[1.0, 0.0])
        >>> x, u = jnp.array([0.0, 0.0]), jnp.array([2.0])
        >>> print(f"{float(cost.stage(x, u, 0)):.6g}")   # |x − x_ref|² + 0.1·u² at stage k = 0
        1.4
        >>> float(cost.terminal(jnp.array([1.0, 1.0])))   # 10·|x − x_ref|²
        10.0
        >>> qg.QuadraticCost(Q=[[1.0, 2.0], [0.0, 1.0]], R=1.0).Q.tolist()   # stored as (Q + Qᵀ)/2
        [[1.0, 1.0], [1.0, 1.0]]
    """

    Q: jax.Array
    R: jax.Array
    P: jax.Array | None = None
    x_ref: jax.Array | None = None
    u_ref: jax.Array | None = None

    def __post_init__(self):
        Q = as_float_array("Q", self.Q, ndim=(0, 2, 3))
        R = as_float_array("R", self.R, ndim=(0, 2, 3))
        Q = Q.reshape(1, 1) if Q.ndim == 0 else Q
        R = R.reshape(1, 1) if R.ndim == 0 else R
        n_x, n_u = Q.shape[-1], R.shape[-1]
        for name, W in (("Q", Q), ("R", R)):
            if W.shape[-1] != W.shape[-2]:
                raise ValueError(f"{name} must be square (per stage), got shape {tuple(W.shape)}")
        P = jnp.zeros((n_x, n_x)) if self.P is None else as_float_array("P", self.P, ndim=(0, 2))
        P = P.reshape(1, 1) if P.ndim == 0 else P
        if P.shape != (n_x, n_x):
            raise ValueError(f"P must have shape {(n_x, n_x)} to match Q, got {tuple(P.shape)}")
        x_ref = jnp.zeros(n_x) if self.x_ref is None else as_float_array("x_ref", self.x_ref, ndim=(1, 2))
        u_ref = jnp.zeros(n_u) if self.u_ref is None else as_float_array("u_ref", self.u_ref, ndim=(0, 1, 2))
        u_ref = u_ref.reshape(1) if u_ref.ndim == 0 else u_ref
        if x_ref.shape[-1] != n_x:
            raise ValueError(f"x_ref must have {n_x} entries per row to match Q, got {tuple(x_ref.shape)}")
        if u_ref.shape[-1] != n_u:
            raise ValueError(f"u_ref must have {n_u} entries per row to match R, got {tuple(u_ref.shape)}")
        for name, W in (("Q", Q), ("R", R), ("P", P)):
            check_normal(name, W)   # a weight XLA flushes to 0 would tie strings the given one orders
        for name, value in (("Q", symmetric_part(Q)), ("R", symmetric_part(R)), ("P", symmetric_part(P)),
                            ("x_ref", x_ref), ("u_ref", u_ref)):
            set_field(self, name, value)

    is_quadratic = True

    def check_dims(self, n_states: int, n_inputs: int, horizon: int) -> None:
        want = {"Q": (n_states, horizon, 3), "R": (n_inputs, horizon, 3),
                "x_ref": (n_states, horizon + 1, 2), "u_ref": (n_inputs, horizon, 2)}
        for name, (n, rows, staged_ndim) in want.items():
            arr = getattr(self, name)
            if arr.shape[-1] != n:
                raise ValueError(f"cost.{name} has shape {tuple(arr.shape)}, which does not fit "
                                 f"a system with {n_states} states and {n_inputs} inputs")
            if arr.ndim == staged_ndim and arr.shape[0] != rows:
                raise ValueError(f"cost.{name} is given per stage with {arr.shape[0]} rows; "
                                 f"the horizon {horizon} needs {rows}")

    def scale_products(self, scales: "Scales", name: str = "cost") -> list:
        """``Q`` and ``P`` meet the states' reach plus ``|x_ref|``, ``R`` the inputs' plus ``|u_ref|``
        (``(x − x_ref)ᵀ W (x − x_ref)`` is at most ``Σ |W_ab| reach_a reach_b``)."""
        x_reach = scales.states + np.abs(np.asarray(self.x_ref)).reshape(-1, scales.states.shape[0]).max(0)
        u_reach = scales.inputs + np.abs(np.asarray(self.u_ref)).reshape(-1, scales.inputs.shape[0]).max(0)
        states, inputs = f"{scales.states_are} plus |x_ref|", f"{scales.inputs_are} plus |u_ref|"
        parts = (("Q", x_reach, states, scales.states_bounded), ("R", u_reach, inputs, True),
                 ("P", x_reach, states, scales.states_bounded))
        return [entry for field, reach, what, bounded in parts
                for entry in _largest_product(f"{name}.{field}", np.asarray(getattr(self, field)), reach, what, bounded)]

    def state_weight(self, k):
        return self.Q[k] if self.Q.ndim == 3 else self.Q

    def input_weight(self, k):
        return self.R[k] if self.R.ndim == 3 else self.R

    def state_ref(self, k):
        return self.x_ref[k] if self.x_ref.ndim == 2 else self.x_ref

    def input_ref(self, k):
        return self.u_ref[k] if self.u_ref.ndim == 2 else self.u_ref

    def terminal_ref(self):
        return self.x_ref[-1] if self.x_ref.ndim == 2 else self.x_ref

    def stage(self, x, u, k, ops: MathOps = JAX_OPS):
        return self.state_cost(x, k, ops) + ops.quad(u - self.input_ref(k), self.input_weight(k))

    def state_cost(self, x, k, ops: MathOps = JAX_OPS):
        return ops.quad(x - self.state_ref(k), self.state_weight(k))

    def terminal(self, x, ops: MathOps = JAX_OPS):
        return ops.quad(x - self.terminal_ref(), self.P)


def symmetric_part(W: jax.Array) -> jax.Array:
    """``(W + Wᵀ)/2`` per stage: the only part of ``W`` that ``dᵀ W d`` sees."""
    return 0.5 * (W + jnp.swapaxes(W, -1, -2))


@pytree_dataclass(meta=("index",))
class AngleCost(_Addable):
    """``w·((sin θ_ref − sin θ)² + (cos θ_ref − cos θ)²)`` on state component ``index``;
    ``weight`` per stage, ``terminal_weight`` on ``x_T``.

    Examples:
        The penalty is ``2 − 2 cos(θ − θ_ref)``: a full turn costs nothing.  Costs add into a ``SumCost``:

        >>> import numpy as np
        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> angle = qg.AngleCost(weight=1.0, terminal_weight=100.0, index=1)   # θ is x[1], θ_ref = 0
        >>> [round(float(angle.stage(jnp.array([0.0, theta]), jnp.zeros(1), 0)), 6)
        ...  for theta in (0.0, np.pi / 2, np.pi, 2 * np.pi)]
        [0.0, 2.0, 4.0, 0.0]
        >>> both = qg.QuadraticCost(Q=jnp.eye(2), R=0.1) + angle
        >>> type(both).__name__, len(both.terms)
        ('SumCost', 2)
    """

    weight: jax.Array
    terminal_weight: jax.Array
    index: int = 1
    reference: jax.Array = 0.0

    def __post_init__(self):
        for name in ("weight", "terminal_weight", "reference"):
            set_field(self, name, as_float_array(name, getattr(self, name), ndim=0))
        for name in ("weight", "terminal_weight"):
            check_normal(name, getattr(self, name))
        set_field(self, "index", check_int("index", self.index, 0))

    def check_dims(self, n_states: int, n_inputs: int, horizon: int) -> None:
        if self.index >= n_states:
            raise ValueError(f"AngleCost.index={self.index} but the system has {n_states} states")

    def scale_products(self, scales: "Scales", name: str = "cost") -> list:
        """Each weight meets the penalty's largest value, 4 (``(sin a − sin b)² + (cos a − cos b)² ≤ 4``)."""
        return [entry for field in ("weight", "terminal_weight")
                for entry in _largest_product(f"{name}.{field}", np.reshape(np.asarray(getattr(self, field)), (1, 1)),
                                              np.array([2.0]), "the square root of the angle penalty's largest value, 4")]

    def _penalty(self, x, ops):
        theta, ref = x[self.index], self.reference
        return (ops.sin(ref) - ops.sin(theta)) ** 2 + (ops.cos(ref) - ops.cos(theta)) ** 2

    def stage(self, x, u, k, ops: MathOps = JAX_OPS):
        return self.state_cost(x, k, ops)

    def state_cost(self, x, k, ops: MathOps = JAX_OPS):
        return self.weight * self._penalty(x, ops)

    def terminal(self, x, ops: MathOps = JAX_OPS):
        return self.terminal_weight * self._penalty(x, ops)


@pytree_dataclass(meta=("stage_fn", "terminal_fn"))
class FunctionCost(_Addable):
    """Any JAX cost: ``stage_fn(x, u, k) -> scalar``, ``terminal_fn(x) -> scalar``."""

    stage_fn: Callable
    terminal_fn: Callable

    def __post_init__(self):
        for name in ("stage_fn", "terminal_fn"):
            if not callable(getattr(self, name)):
                raise TypeError(f"{name} must be callable, got {getattr(self, name)!r}")

    def stage(self, x, u, k, ops: MathOps = JAX_OPS):
        _jax_only(ops)
        return _scalar_cost("stage_fn", self.stage_fn(x, u, k))

    def terminal(self, x, ops: MathOps = JAX_OPS):
        _jax_only(ops)
        return _scalar_cost("terminal_fn", self.terminal_fn(x))


def _jax_only(ops) -> None:
    if ops is not JAX_OPS:
        raise TypeError("a FunctionCost is a JAX function and has no CasADi twin; the reference optima need "
                        "QuadraticCost, AngleCost or sums of them")


def _scalar_cost(name: str, value) -> jax.Array:
    """A ``FunctionCost`` output checked when it is traced: a real scalar, as float64."""
    if value is None or isinstance(value, str):
        raise TypeError(f"FunctionCost {name} must return a real scalar, got {value!r}")
    value = jnp.asarray(value)
    if value.shape != ():
        raise ValueError(f"FunctionCost {name} must return a scalar, got an array of shape {tuple(value.shape)}")
    if jnp.iscomplexobj(value) or not (jnp.issubdtype(value.dtype, jnp.number) or value.dtype == jnp.bool_):
        raise TypeError(f"FunctionCost {name} must return a real number, got dtype {value.dtype}")
    return value.astype(jnp.float64)


@pytree_dataclass
class SumCost(_Addable):
    """Sum of costs, term by term."""

    terms: tuple

    def __post_init__(self):
        set_field(self, "terms", tuple(self.terms))
        for t in self.terms:
            if not (hasattr(t, "stage") and hasattr(t, "terminal")):
                raise TypeError(f"every term must have stage() and terminal(), got {t!r}")

    def check_dims(self, n_states: int, n_inputs: int, horizon: int) -> None:
        for t in self.terms:
            t.check_dims(n_states, n_inputs, horizon)

    def scale_products(self, scales: "Scales", name: str = "cost") -> list:
        """The terms' products."""
        return [entry for i, term in enumerate(self.terms) for entry in scale_products(term, scales, f"{name}.terms[{i}]")]

    def stage(self, x, u, k, ops: MathOps = JAX_OPS):
        return sum(_on(t.stage, ops, x, u, k) for t in self.terms)

    def state_cost(self, x, k, ops: MathOps = JAX_OPS):
        return sum(_on(t.state_cost, ops, x, k) for t in self.terms)

    def terminal(self, x, ops: MathOps = JAX_OPS):
        return sum(_on(t.terminal, ops, x) for t in self.terms)


def _on(method, ops, *args):
    """``method(*args)`` on ``ops``: a user's JAX-only term is called without it."""
    return method(*args) if ops is JAX_OPS else method(*args, ops)


QUADRATIC_METHODS = ("stage", "state_cost", "terminal", "state_weight", "input_weight", "state_ref", "input_ref",
                     "terminal_ref")


def _call_stage(cost, x, u, k):
    return cost.stage(x, u, k)


def _call_terminal(cost, x):
    return cost.terminal(x)


def check_cost(cost, x: jax.Array, u: jax.Array) -> None:
    """Refuse, with the reason, a cost the solver cannot use: one without ``stage``/``terminal``,
    one that is no JAX pytree (the solver compiles over it), a non-boolean ``is_quadratic``, an
    ``is_quadratic`` cost that is not a ``QuadraticCost`` (or overrides what the window QUBO reads
    instead of calling ``stage``), and a ``stage(x, u, k)`` or ``terminal(x)`` that, traced once on
    abstract values (``ops.trace_user``), does not give a real scalar, or (a cost of one's own, run
    once: ``ops.check_indexing``) indexes past the end of ``x`` or ``u``.  Works on tracers."""
    name = type(cost).__name__
    if isinstance(cost, type):
        raise TypeError(f"cost must be an instance ({cost.__name__}(...)), not the class {cost.__name__}")
    if not (callable(getattr(cost, "stage", None)) and callable(getattr(cost, "terminal", None))):
        raise TypeError(f"cost must have stage(x, u, k) and terminal(x); got {name}")
    check_pytree("cost", cost, "use FunctionCost(stage_fn, terminal_fn) for cost functions of your own, or register "
                 "the class with jax.tree_util (a subclass of a quantgraph cost must be registered too)")
    quadratic = getattr(cost, "is_quadratic", False)
    if not isinstance(quadratic, (bool, np.bool_)):
        raise TypeError(f"{name}.is_quadratic must be True or False, got {quadratic!r}")
    if quadratic:
        overridden = [m for m in QUADRATIC_METHODS
                      if isinstance(cost, QuadraticCost) and getattr(type(cost), m) is not getattr(QuadraticCost, m)]
        if not isinstance(cost, QuadraticCost) or overridden:
            what = (f"overrides {', '.join(overridden)}" if isinstance(cost, QuadraticCost)
                    else "is not a QuadraticCost")
            raise TypeError(f"{name}.is_quadratic is True, which makes the windows of a linear system an exact QUBO "
                            "built from QuadraticCost's Q, R, P, x_ref and u_ref, without calling stage or terminal; "
                            f"{name} {what}: set is_quadratic = False (the windows then evaluate stage and terminal), "
                            "or use QuadraticCost itself")
    k = jax.ShapeDtypeStruct((), jnp.asarray(0).dtype)
    shapes = f"x of shape {tuple(jnp.shape(x))}, u of shape {tuple(jnp.shape(u))}"
    for what, fn, args, inputs in (("stage", _call_stage, (cost, x, u, k), f"{shapes} and an integer k"),
                                   ("terminal", _call_terminal, (cost, x), f"x of shape {tuple(jnp.shape(x))}")):
        out = trace_user(f"{name}.{what}", fn, args, inputs)
        if not isinstance(out, jax.ShapeDtypeStruct) or out.shape != ():
            got = (f"shape {tuple(out.shape)}" if isinstance(out, jax.ShapeDtypeStruct)
                   else "None" if out is None else f"a {type(out).__name__}")
            raise ValueError(f"{name}.{what} must return a real scalar (shape ()), got {got}; sum the terms "
                             "(e.g. jnp.sum, or x @ Q @ x rather than x * Q * x)")
        if not (jnp.issubdtype(out.dtype, jnp.floating) or jnp.issubdtype(out.dtype, jnp.integer)):
            raise TypeError(f"{name}.{what} must return a real scalar, got dtype {out.dtype}")
        if not _shipped(cost):
            check_indexing(f"{name}.{what}", fn, args[:-1] + (jnp.zeros((), k.dtype),) if what == "stage" else args,
                           f"x has {jnp.shape(x)[0]} entries (n_states) and u has {jnp.shape(u)[0]} (n_inputs): "
                           f"make them match what {name}.{what} reads")


def _shipped(cost) -> bool:
    """Whether ``cost`` is built only of the shipped ``QuadraticCost`` and ``AngleCost`` (their
    indices are checked by ``check_dims``)."""
    terms = cost.terms if type(cost) is SumCost else (cost,)
    return all(type(t) in (QuadraticCost, AngleCost) for t in terms)


class Scales(NamedTuple):
    """The magnitudes a cost's weights meet, per component: ``inputs`` ``(n_u,)`` the grid's largest
    ``|u|``; ``states`` ``(n_x,)`` the states' reach, ``|x0|`` plus, for a linear system
    (``states_bounded``), ``|B|·inputs`` (one step of the largest controls; for any other system
    ``|x0|`` is only a lower estimate); ``*_are`` say what they are, for the messages."""

    inputs: np.ndarray
    states: np.ndarray
    inputs_are: str
    states_are: str
    states_bounded: bool


def scale_products(cost, scales: Scales, name: str = "cost") -> list:
    """``cost.scale_products(scales, name)``; a cost of one's own without it: one unbounded entry."""
    method = getattr(cost, "scale_products", None)
    if not callable(method):
        return [(-math.inf, f"{name} ({type(cost).__name__}: weights unknown)", False)]
    return method(scales, name)


def _largest_product(name: str, weight: np.ndarray, reach: np.ndarray, what: str, bounded: bool = True) -> list:
    """``[(log10 p, text, bounded)]`` of the largest ``p = |W_ab|·reach_a·reach_b`` over the entries (and
    stages) of ``W``, in logarithms (no factor under- or overflows); ``[]`` if every ``p`` is 0."""
    magnitude = np.abs(weight).reshape(-1, *weight.shape[-2:]).max(0)
    with np.errstate(divide="ignore"):
        logs = np.log10(magnitude) + np.log10(reach)[:, None] + np.log10(reach)[None, :]
    a, b = np.unravel_index(int(np.argmax(logs)), logs.shape)
    if logs[a, b] == -np.inf:   # (+inf, a reach past float64's range, is kept: far above the floor)
        return []
    staged = " (its largest over the stages)" if weight.ndim == 3 else ""
    entry = f"[{a}, {b}]" if magnitude.shape != (1, 1) else ""
    return [(float(logs[a, b]), f"{name}{entry} = {magnitude[a, b]:.3g}{staged} times {reach[a]:.3g} and "
                                f"{reach[b]:.3g} ({what})", bounded)]


def _power(log10: float) -> str:
    """``10**log10`` written out, also past float64's range."""
    exponent = math.floor(log10)
    return f"{10 ** (log10 - exponent):.3g}e{exponent:+d}"


def check_scales(cost, scales: Scales) -> None:
    """Refuse a cost whose weights are too small for the problem's concrete magnitudes (``Scales``):
    one whose every product ``|W_ab|·reach_a·reach_b`` bounds what its weight adds and lies below
    ``2**-970`` (``QUBO_SMALLEST``, the floor ``make_qubo`` enforces).  Every window cost and
    window-QUBO coefficient then lies at that scale, where sums can be subnormal, which XLA:CPU
    flushes to 0, so the window costs would silently be 0.  A small weight beside larger ones is
    accepted (its share is below their rounding in float64 too), and so is a cost with a weight
    of unknown reach (a state weight of a nonlinear system, a ``FunctionCost``).  A scale check,
    not a bound: states that ``A`` amplifies over the horizon are not followed.  (Costs that
    overflow are not refused here: an infinite cost makes the closed loop infeasible, loudly.)"""
    entries = scale_products(cost, scales)
    if entries and all(bounded for *_, bounded in entries) and max(e[0] for e in entries) < math.log10(QUBO_SMALLEST):
        log10, text, _ = max(entries)
        raise ValueError(f"the cost's weights are too small for the problem's magnitudes: its largest product, "
                         f"{text}, is {_power(log10)}, below 2**-970 ≈ {QUBO_SMALLEST:.3g}, so every window cost and "
                         "window-QUBO coefficient would lie at that scale, where sums can be subnormal, which XLA "
                         "flushes to 0 on CPU (the window costs would silently be 0). Rescale the problem: multiply "
                         "every cost weight by one factor (the optimal controls stay the same), or measure the states "
                         "and controls in smaller units")
