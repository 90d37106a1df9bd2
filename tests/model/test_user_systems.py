"""User-defined systems and costs (issue 27): what ``TrajectoryProblem`` verifies before it trusts
a user's declarations (``is_linear`` with ``A``/``B``, ``step``'s output, ``is_quadratic``, static
fields), and that a problem batched under ``vmap`` has its elements' values checked."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.model.ops import JAX_OPS
from conftest import numpy_window_costs

DT = 0.1
AC = np.array([[0.0, 1.0], [0.0, 0.0]])   # the continuous-time double integrator ẋ = A_c x + B_c u
BC = np.array([[0.0], [1.0]])
COST2 = qg.QuadraticCost(Q=np.diag([2.0, 0.5]), R=np.array([[0.1]]), P=np.eye(2), x_ref=np.array([1.0, 0.0]))
GRID = qg.ControlGrid(-5.0, 5.0, 2)
COST1 = qg.QuadraticCost(Q=np.eye(1), R=np.eye(1), P=np.eye(1))
GRID1 = qg.ControlGrid(-1.0, 1.0, 2)


@qg.system
class EulerLinear:
    """``x⁺ = x + dt·(A x + B u)``: Euler on ``ẋ = A x + B u``, so its ``A``, ``B`` are the
    *continuous-time* matrices unless ``discrete``-ised by the caller."""
    A: jax.Array
    B: jax.Array
    dt: float = DT
    offset: float = 0.0
    curvature: float = 0.0
    n_states, n_inputs, is_linear = 2, 1, True

    def step(self, x, u, ops=JAX_OPS):
        return (x + self.dt * (ops.matvec(self.A, x) + ops.matvec(self.B, u)) + self.offset
                + self.curvature * x * x)


@qg.system
class EulerDiscrete:
    """The same Euler step with ``A = I + dt·A_c``, ``B = dt·B_c`` (its exact discrete matrices)."""
    Ac: jax.Array
    Bc: jax.Array
    dt: float = DT
    n_states, n_inputs, is_linear = 2, 1, True

    @property
    def A(self):
        return jnp.eye(2) + self.dt * self.Ac

    @property
    def B(self):
        return self.dt * self.Bc

    def step(self, x, u, ops=JAX_OPS):
        return x + self.dt * (ops.matvec(self.Ac, x) + ops.matvec(self.Bc, u))


def _problem(system, cost=COST2, grid=GRID, x0=(0.0, 0.0), **kw):
    return qg.TrajectoryProblem(system, cost, grid, 4, jnp.asarray(x0, dtype=jnp.float64), **kw)


# ------------------------------------------------------------------ 1. is_linear is verified

@qg.system
class Direct:
    """``x⁺ = A_d x + B_d u + offset + curvature·x²`` with the Euler matrices ``A_d = I + dt·A_c``,
    ``B_d = dt·B_c`` written into ``step``; the fields ``A``, ``B`` are what it declares."""
    A: jax.Array
    B: jax.Array
    offset: float = 0.0
    curvature: float = 0.0
    n_states, n_inputs, is_linear = 2, 1, True

    def step(self, x, u, ops=JAX_OPS):
        return (ops.matvec(np.eye(2) + DT * AC, x) + ops.matvec(DT * BC, u) + self.offset
                + self.curvature * x * x)


AD, BD = np.eye(2) + DT * AC, DT * BC


@pytest.mark.parametrize("system, off", [
    # the case: continuous-time A, B with an Euler step. (0, 0) agrees; at x0 = (0.5, 1),
    # u = u_min = −5 the step gives (0.5 + 0.1·1, 1 + 0.1·(−5)) = (0.6, 0.5) and A x + B u = (1, −5):
    # off by 5.5.
    (EulerLinear(AC, BC), 5.5),
    # the right matrices, but an affine offset: refused already at x = 0, u = 0 (off by the offset).
    (Direct(AD, BD, offset=0.25), 0.25),
    # A transposed: the x = 0 points agree, x0 = (0.5, 1) does not.
    (Direct(AD.T, BD), None),
    # a nonlinear term of 1e-6·x²: small, yet far above round-off.
    (Direct(AD, BD, curvature=1e-6), None),
])
def test_an_is_linear_step_that_is_not_a_x_plus_b_u_is_refused(system, off):
    """Its windows would be solved as ``x⁺ = A x + B u``, never calling ``step`` (issue 27, item 7:
    before, the closed loop cost 155.9 against 92.8 on the rollout path, every window "optimal")."""
    with pytest.raises(ValueError, match=r"is_linear is True.*step is never called.*disagree") as err:
        _problem(system, x0=(0.5, 1.0))
    text = str(err.value)
    assert "set is_linear = False" in text and "discrete-time matrices" in text
    if off is not None:
        assert re.search(rf"off by up to {off:g}\b", text), text
    _problem(Direct(AD, BD), x0=(0.5, 1.0))  # the declared matrices of that very step pass


def test_a_verified_linear_system_passes_and_its_qubo_windows_are_the_brute_force_costs():
    """``A = I + dt·A_c``, ``B = dt·B_c`` makes the Euler step exactly ``A x + B u``: accepted, and
    its window QUBO's costs are those of numpy rollouts of that step (independent truth)."""
    problem = _problem(EulerDiscrete(AC, BC), x0=(0.3, -0.2))
    assert problem.is_lti_quadratic
    A, B = np.eye(2) + DT * AC, DT * BC
    T, x, t, n_c = 4, np.array([0.3, -0.2]), 1, 2
    qubo = qg.window_qubo(problem, jnp.asarray(x), t, n_c)
    truth = numpy_window_costs(A, B, np.stack([np.diag([2.0, 0.5])] * T), np.stack([[[0.1]]] * T), np.eye(2),
                               np.tile([1.0, 0.0], (T + 1, 1)), np.zeros((T, 1)), x, t, T, n_c, 2,
                               np.array([-5.0]), np.array([5.0]))
    np.testing.assert_allclose(np.asarray(qg.all_costs(qubo)), truth, rtol=1e-10)
    # the step and A x + B u also agree by hand at a point
    np.testing.assert_allclose(np.asarray(problem.system.step(jnp.array([1.0, 2.0]), jnp.array([3.0]))),
                               [1.0 + DT * 2.0, 2.0 + DT * 3.0], rtol=1e-15)


def test_round_off_between_step_and_a_x_plus_b_u_is_accepted_and_linear_system_passes():
    """A step that sums the same products in another order differs from ``A x + B u`` by round-off
    only; the shipped ``LinearSystem`` (``A x + B u`` by definition) is never called."""
    rng = np.random.default_rng(3)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))

    @qg.system
    class ColumnSums:
        A: jax.Array
        B: jax.Array
        n_states, n_inputs, is_linear = 3, 2, True

        def step(self, x, u, ops=JAX_OPS):
            return sum(self.A[:, j] * x[j] for j in (2, 0, 1)) + sum(self.B[:, j] * u[j] for j in (1, 0))

    cost = qg.QuadraticCost(Q=np.eye(3), R=np.eye(2))
    qg.TrajectoryProblem(ColumnSums(A, B), cost, qg.ControlGrid(-3.0, 7.0, 2), 3, jnp.array([1e3, -2.0, 5.0]))
    qg.TrajectoryProblem(qg.LinearSystem(A, B), cost, qg.ControlGrid(-3.0, 7.0, 2), 3, jnp.zeros(3))


@qg.system
class SpeedLimited:
    """``Direct``'s matrices with the speed clipped to ``|v| ≤ vmax``: ``A x + B u`` near the origin
    only, so it passes the construction's sampled check (issue 27's review: its closed loop cost
    336.49 solved as the linear model against 241.99 on the real step)."""
    A: jax.Array
    B: jax.Array
    vmax: float = 6.0
    n_states, n_inputs, is_linear = 2, 1, True

    def step(self, x, u, ops=JAX_OPS):
        nxt = ops.matvec(self.A, x) + ops.matvec(self.B, u)
        return jnp.stack([nxt[0], jnp.clip(nxt[1], -self.vmax, self.vmax)])


SAT_A, SAT_B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.05], [1.0]])


def test_a_step_linear_only_near_the_origin_is_refused_along_the_closed_loop():
    """It passes ``TrajectoryProblem``'s sampled check, and before the solve returned the linear
    model's loop as if it were the real one (every window "optimal")."""
    cost = qg.QuadraticCost(Q=np.diag([1.0, 0.0]), R=np.array([[0.0]]), P=np.diag([10.0, 0.0]),
                            x_ref=np.array([40.0, 0.0]))
    problem = qg.TrajectoryProblem(SpeedLimited(SAT_A, SAT_B), cost, qg.ControlGrid(-2.0, 2.0, 2), 8, jnp.zeros(2))
    config = qg.QuantGraphConfig(global_bits=2, control_horizon=2)
    with pytest.raises(ValueError, match=r"SpeedLimited.step is not A x \+ B u along the closed loop: at the applied "
                                         r"transition at time step k = 3, x = \[0.9 6. \], u = \[2.\], step gives "
                                         r"\[1.6 6. \] and A x \+ B u gives \[1.6 8. \] \(off by up to 2\).*"
                                         r"Set is_linear = False on SpeedLimited"):
        qg.solve(problem, jax.random.key(0), config, search="exhaustive", check=False)


def test_check_linear_loop_compares_every_transition_and_every_predicted_plan_at_once():
    """``check_linear_loop`` on the arrays ``solve``/``solve_batch`` return: a plan row that no
    transition applied is compared along the window's linear prediction; a batch names its element;
    a diverged (non-finite) point and the shipped ``LinearSystem`` are not compared."""
    from quantgraph.model.systems import check_linear_loop

    system, zeros = SpeedLimited(SAT_A, SAT_B, 1.0), np.zeros((4, 2))
    us, plans = np.zeros((3, 1)), np.zeros((2, 2, 1))
    check_linear_loop(system, zeros, us, plans)  # the origin: linear
    ahead = plans.copy()
    ahead[0, 1] = 2.0  # window 0's second row, never applied: from z_1 = 0, v = 2 is clipped to 1
    with pytest.raises(ValueError, match=r"at window t = 0's predicted step k = 1 \(its plan's row 1\), "
                                         r"x = \[0. 0.\], u = \[2.\], step gives \[0.1 1. \] and A x \+ B u "
                                         r"gives \[0.1 2. \]"):
        check_linear_loop(system, zeros, us, ahead)
    batch = SpeedLimited(np.stack([SAT_A] * 2), np.stack([SAT_B] * 2), np.array([1.0, 10.0]))  # as under vmap
    check_linear_loop(batch, np.stack([zeros] * 2), np.stack([us] * 2), np.stack([plans, ahead]), batched=True)
    with pytest.raises(ValueError, match=r"along the closed loop \(element 0 of the batch\)"):
        check_linear_loop(batch, np.stack([zeros] * 2), np.stack([us] * 2), np.stack([ahead, plans]), batched=True)
    diverged = np.full((4, 2), np.inf)
    check_linear_loop(Direct(AD, BD), diverged, us, plans)
    check_linear_loop(qg.LinearSystem(AD, BD), zeros, us, ahead)


# ------------------------------------------------------------------ 2. is_linear needs A and B

def test_is_linear_without_a_and_b_is_refused_when_declared():
    with pytest.raises(TypeError, match=r"is_linear is True.*no A and no B.*set is_linear = False"):
        @qg.system
        class NoMatrices:
            n_states, n_inputs, is_linear = 1, 1, True

            def step(self, x, u, ops=JAX_OPS):
                return x + u

    with pytest.raises(TypeError, match=r"has no B:"):
        @qg.system
        class OnlyA:
            A: jax.Array
            n_states, n_inputs, is_linear = 1, 1, True

            def step(self, x, u, ops=JAX_OPS):
                return self.A @ x + u


class _Registered:
    """A system registered with ``jax.tree_util`` by hand (no decorator): checked at the problem."""
    n_states, n_inputs = 1, 1

    def __init__(self, is_linear, **matrices):
        self.is_linear, self.names = is_linear, tuple(matrices)
        for name, value in matrices.items():
            setattr(self, name, value)

    def step(self, x, u, ops=JAX_OPS):
        return x + u


jax.tree_util.register_pytree_node(_Registered, lambda s: (tuple(getattr(s, n) for n in s.names), (s.is_linear, s.names)),
                                   lambda aux, ch: _Registered(aux[0], **dict(zip(aux[1], ch))))


@pytest.mark.parametrize("system, error, match", [
    (_Registered(True), TypeError, r"no A and no B"),
    (_Registered(True, A=np.eye(1)), TypeError, r"no B"),
    (_Registered(True, A=np.eye(2), B=np.eye(1)), ValueError, r"_Registered.A must have shape \(1, 1\)"),
    (_Registered(True, A=np.eye(1), B=np.ones(1)), ValueError, r"_Registered.B must have shape \(1, 1\)"),
    (_Registered(True, A=np.eye(1), B=np.array([[np.nan]])), ValueError, r"B must be finite"),
    (_Registered(True, A=np.eye(1), B="one"), TypeError, r"field of value 'one', which is not a number"),
    (_Registered(True, A=[[1.0]], B=np.eye(1)), TypeError, r"_Registered.A must be a real array .*got list"),
    (_Registered("yes", A=np.eye(1), B=np.eye(1)), TypeError, r"is_linear must be True or False, got 'yes'"),
    # XLA flushes a subnormal to 0 on CPU: the QUBO would use another B than the one given
    (_Registered(True, A=np.eye(1), B=np.array([[1e-320]])), ValueError, r"_Registered.B has a subnormal entry 1e-320"),
])
def test_is_linear_matrices_are_checked_at_the_problem(system, error, match):
    """Before: ``AttributeError`` (or a shape error) from inside the QUBO builder."""
    with pytest.raises(error, match=match):
        _problem(system, cost=COST1, grid=GRID1, x0=(1.0,))


@pytest.mark.parametrize("body, match", [
    ({"__annotations__": {"is_linear": bool}, "is_linear": False}, r"is_linear has a type annotation"),
    ({"is_linear": "no"}, r"is_linear must be True or False, got 'no'"),
    ({"step": None}, r"Declared must define step\(self, x, u"),
])
def test_declarations_of_a_system_class_are_checked_at_the_decorator(body, match):
    attrs = {"n_states": 1, "n_inputs": 1, "step": lambda self, x, u, ops=JAX_OPS: x, **body}
    with pytest.raises(TypeError, match=match):
        qg.system(type("Declared", (), attrs))


@pytest.mark.parametrize("n_states, error, match", [
    (np.int64(1), None, None),                      # a numpy integer is a count (before: refused)
    (np.array(1), None, None),
    (True, TypeError, r"Counted.n_states must be an integer, got True"),
    (1.0, TypeError, r"Counted.n_states must be an integer, got 1.0"),
    (0, ValueError, r"Counted.n_states must be >= 1, got 0"),
])
def test_the_counts_of_a_system_are_integers_numpy_ones_included(n_states, error, match):
    system = qg.system(type("Counted", (), {"n_states": n_states, "n_inputs": np.int32(1),
                                            "step": lambda self, x, u, ops=JAX_OPS: x + u}))()
    if error is None:
        assert _problem(system, cost=COST1, grid=GRID1, x0=(1.0,)).n_states == 1
    else:
        with pytest.raises(error, match=match):
            _problem(system, cost=COST1, grid=GRID1, x0=(1.0,))


def test_a_system_that_is_no_pytree_is_refused_naming_the_decorator():
    class Plain:
        n_states, n_inputs = 1, 1

        def step(self, x, u, ops=JAX_OPS):
            return x + u

    with pytest.raises(TypeError, match=r"system must be a JAX pytree.*Plain is not: decorate its class"):
        _problem(Plain(), cost=COST1, grid=GRID1, x0=(1.0,))


@pytest.mark.parametrize("value", [[1, 2], {"a": 1}, np.array([1.0, 2.0])])
def test_an_unhashable_static_field_is_refused(value):
    """jit hashes and compares static fields; an array there failed on the second solve."""
    @qg.system(static=("tags",))
    class Tagged:
        tags: object = None
        n_states, n_inputs = 1, 1

        def step(self, x, u, ops=JAX_OPS):
            return x + u

    with pytest.raises(TypeError, match=r"Tagged.tags is a static field .* must be hashable"):
        _problem(Tagged(tags=value), cost=COST1, grid=GRID1, x0=(1.0,))
    _problem(Tagged(tags=(1, 2)), cost=COST1, grid=GRID1, x0=(1.0,))  # a tuple is fine


# ------------------------------------------------------------------ 4. step traced once, checked

def _one_state(step):
    """A one-state, one-input system class whose ``step`` is ``step(self, x, u)``."""
    return qg.system(type("Bad", (), {"__annotations__": {"rate": float}, "rate": 0.5, "n_states": 1,
                                      "n_inputs": 1, "step": step}))


@pytest.mark.parametrize("step, error, match", [
    (lambda self, x, u, ops=JAX_OPS: (x + u)[:, None], ValueError, r"returned shape \(1, 1\) \(a column vector"),
    (lambda self, x, u, ops=JAX_OPS: jnp.concatenate([x, u]), ValueError, r"returned shape \(2,\)"),
    (lambda self, x, u, ops=JAX_OPS: (x + u)[0], ValueError, r"returned shape \(\)"),
    (lambda self, x, u, ops=JAX_OPS: jnp.round(x + u).astype(int), TypeError, r"returned dtype int64 \(integers\)"),
    (lambda self, x, u, ops=JAX_OPS: x > u, TypeError, r"dtype bool \(booleans\)"),
    (lambda self, x, u, ops=JAX_OPS: x + 1j * u, TypeError, r"complex"),
    (lambda self, x, u, ops=JAX_OPS: (x + u).astype(jnp.float32), TypeError, r"returned dtype float32"),
    (lambda self, x, u, ops=JAX_OPS: (x, u), TypeError, r"returned a tuple .*ops.stack"),
    (lambda self, x, u, ops=JAX_OPS: None, TypeError, r"returned None"),
    (lambda self, x, u, ops=JAX_OPS: jnp.ones((3, 3)) @ x + u, TypeError,
     r"failed when traced on x of shape \(1,\) \(float64\) and u of shape \(1,\).*TypeError: dot_general"),
    # JAX clamps an index past the end: u[1] of a one-input u would silently be u[0]
    (lambda self, x, u, ops=JAX_OPS: x + u[1], ValueError, r"indexes past the end of an array.*index 1 is out of "
                                                          r"bounds.*n_inputs = 1"),
    (lambda self, x, u, ops=JAX_OPS: x.at[1].add(u[0]), ValueError, r"indexes past the end.*n_states = 1"),
])
def test_a_step_with_the_wrong_output_is_refused_naming_it(step, error, match):
    """Before: a raw ``while_loop``/``scan`` type error from inside the solver."""
    with pytest.raises(error, match=r"Bad\.step") as err:
        _problem(_one_state(step)(), cost=COST1, grid=GRID1, x0=(1.0,))
    assert re.search(match, str(err.value)), str(err.value)
    if "returned" in str(err.value):
        assert "must return one array of shape (1,) (n_states = 1) and dtype float64" in str(err.value)


def _if_on_x(self, x, u, ops=JAX_OPS):
    if x[0] > 0:
        return x - u
    return x + u


def _if_on_field(self, x, u, ops=JAX_OPS):
    return x + u if self.rate > 0 else x - u


def _float_of_x(self, x, u, ops=JAX_OPS):
    return x * float(x[0]) + u


def _numpy_on_x(self, x, u, ops=JAX_OPS):
    return np.sin(x) + u


@pytest.mark.parametrize("step, original", [
    (_if_on_x, jax.errors.TracerBoolConversionError),
    (_if_on_field, jax.errors.TracerBoolConversionError),
    (_float_of_x, jax.errors.ConcretizationTypeError),
    (_numpy_on_x, jax.errors.TracerArrayConversionError),
])
def test_a_python_if_on_a_traced_value_in_step_is_refused_with_advice(step, original):
    with pytest.raises(TypeError, match=r"Bad\.step uses the value of a traced array.*jnp\.where") as err:
        _problem(_one_state(step)(), cost=COST1, grid=GRID1, x0=(1.0,))
    assert isinstance(err.value.__cause__, original)


def test_steps_are_checked_on_traced_problems_too():
    """Shapes need no values: a problem built under ``vmap`` is refused the same way."""
    column = _one_state(lambda self, x, u, ops=JAX_OPS: (x + u)[:, None])
    with pytest.raises(ValueError, match=r"Bad\.step.*column vector"):
        jax.vmap(lambda x: _problem(column(), cost=COST1, grid=GRID1, x0=x))(jnp.ones((2, 1)))
    good = _one_state(lambda self, x, u, ops=JAX_OPS: self.rate * x + u)
    batch = jax.vmap(lambda r: _problem(good(rate=r), cost=COST1, grid=GRID1, x0=(1.0,)))(jnp.array([0.1, 0.2]))
    assert batch.x0.shape == (2, 1)


# ------------------------------------------------------------------ costs of one's own

class _PlainCost:
    def stage(self, x, u, k):
        return jnp.sum(x**2) + jnp.sum(u**2)

    def terminal(self, x):
        return jnp.sum(x**2)


class _VectorCost(_PlainCost):
    def stage(self, x, u, k):
        return x**2 + u**2


class _IfCost(_PlainCost):
    def stage(self, x, u, k):
        return jnp.sum(x**2) if x[0] > 0 else 0.0


class _ClaimsQuadratic(_PlainCost):
    is_quadratic = True


class _WordyQuadratic(_PlainCost):
    is_quadratic = "yes"


class _ZeroStage(qg.QuadraticCost):
    def stage(self, x, u, k, ops=JAX_OPS):
        return 0.0 * super().stage(x, u, k, ops)


for _cls in (_VectorCost, _IfCost, _ClaimsQuadratic, _WordyQuadratic):
    jax.tree_util.register_pytree_node(_cls, lambda c: ((), None), lambda _, __, cls=_cls: cls())
jax.tree_util.register_pytree_node(_ZeroStage, lambda c: ((c.Q, c.R, c.P, c.x_ref, c.u_ref), None),
                                   lambda _, ch: _ZeroStage(*ch))


@pytest.mark.parametrize("cost, error, match", [
    (_PlainCost(), TypeError, r"cost must be a JAX pytree.*_PlainCost is not.*FunctionCost"),
    (_VectorCost(), ValueError, r"_VectorCost.stage must return a real scalar \(shape \(\)\), got shape \(1,\)"),
    (_IfCost(), TypeError, r"_IfCost.stage uses the value of a traced array.*jnp.where"),
    (_ClaimsQuadratic(), TypeError, r"_ClaimsQuadratic.is_quadratic is True.*is not a QuadraticCost"),
    (_WordyQuadratic(), TypeError, r"is_quadratic must be True or False, got 'yes'"),
    (_ZeroStage(Q=np.eye(1), R=np.eye(1)), TypeError, r"_ZeroStage.is_quadratic is True.*overrides stage"),
    (qg.FunctionCost(lambda x, u, k: x + u, lambda x: jnp.sum(x)), ValueError,
     r"FunctionCost.stage failed when traced.*stage_fn must return a scalar"),
    (qg.FunctionCost(lambda x, u, k: jnp.sum(x), lambda x: "far"), TypeError, r"FunctionCost.terminal.*real scalar"),
    (qg.FunctionCost(lambda x, u, k: x[0] ** 2 + u[0] ** 2, lambda x: x[1] ** 2), ValueError,
     r"FunctionCost.terminal indexes past the end.*x has 1 entries"),
    (qg.QuadraticCost(Q=np.eye(1), R=np.eye(1)) + qg.FunctionCost(lambda x, u, k: u[2], lambda x: 0.0), ValueError,
     r"SumCost.stage indexes past the end.*u has 1 \(n_inputs\)"),
])
def test_a_cost_of_ones_own_is_checked_at_the_problem(cost, error, match):
    """Before: opaque errors from inside ``jit`` (not a pytree, carry types), or, for
    ``is_quadratic``, a QUBO built from weights that are not the cost ``stage`` computes."""
    system = qg.LinearSystem([[1.0]], [[1.0]])
    with pytest.raises(error, match=match):
        _problem(system, cost=cost, grid=GRID1, x0=(1.0,))


# ------------------------------------------------------------------ 3. batched problems are checked

def _cart_pole(pole_mass, dt=0.05, u_max=10.0):
    return qg.TrajectoryProblem(qg.cart_pole(dt=dt, pole_mass=pole_mass),
                                qg.QuadraticCost(Q=np.eye(4), R=np.eye(1)), qg.ControlGrid(-10.0, u_max, 2), 2,
                                jnp.array([0.0, np.pi, 0.0, 0.0]))


def test_a_batched_negative_pole_mass_is_refused_by_solve_batch():
    """Built under ``vmap`` its values are tracers and go unchecked; ``solve_batch`` checks every
    element (``TrajectoryProblem.check_elements``) before it compiles anything."""
    problems = jax.vmap(_cart_pole)(jnp.array([0.1, -0.2]))
    with pytest.raises(ValueError, match=r"element 1 of the batched problem: pole_mass must be > 0, got -0.2"):
        qg.solve_batch(problems, jax.random.key(0), qg.QuantGraphConfig(global_bits=2, control_horizon=1))


@pytest.mark.parametrize("build, match", [
    (lambda: jax.vmap(_cart_pole)(jnp.array([0.1, 0.2, 0.3]), jnp.array([0.05, 0.05, -0.01])),
     r"element 2 of the batched problem: dt must be > 0, got -0.01"),
    (lambda: jax.vmap(lambda m, u: _cart_pole(m, u_max=u))(jnp.array([0.1, 0.2]), jnp.array([5.0, -20.0])),
     r"element 1 of the batched problem: u_min must be < u_max"),
    (lambda: jax.vmap(lambda q: _problem(qg.LinearSystem([[1.0]], [[1.0]]), grid=GRID1, x0=(1.0,),
                                         cost=qg.QuadraticCost(Q=q * np.eye(1), R=np.eye(1))))(
        jnp.array([1.0, jnp.inf])),
     r"element 1 of the batched problem: Q must be finite"),
    (lambda: jax.vmap(lambda dt: _problem(EulerDiscrete(AC, BC, dt=dt)))(jnp.array([0.1, 0.2])), None),
    (lambda: jax.vmap(lambda c: _problem(Direct(AD, BD, offset=c)))(jnp.array([0.0, 0.0, 1e-3])),
     r"element 2 of the batched problem: Direct.is_linear is True.*disagree"),
])
def test_check_elements_runs_every_constructor_check_on_every_element(build, match):
    problems = build()
    if match is None:
        problems.check_elements()  # a good batch passes
        return
    with pytest.raises(ValueError, match=match):
        problems.check_elements()
