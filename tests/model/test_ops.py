"""The ops namespace: every operation agrees between JAX and CasADi, and a system written on the new
elementwise operations gets the same CasADi reference trace as its JAX step."""

import numpy as np
import pytest

import quantgraph as qg

ca = pytest.importorskip("casadi")


def test_every_operation_agrees_between_jax_and_casadi():
    from quantgraph.references.continuous import _casadi_ops

    jax_ops, casadi_ops = qg.JAX_OPS, _casadi_ops()
    assert jax_ops._fields == casadi_ops._fields
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.1, 3.0, 5), rng.normal(size=5)
    M, W = rng.normal(size=(5, 5)), rng.normal(size=(5, 5))
    calls = {"sin": (y,), "cos": (y,), "exp": (y,), "tanh": (y,), "sqrt": (x,), "abs": (y,), "atan2": (y, x),
             "clip": (y, -0.5, 0.5), "matvec": (M, y), "quad": (y, W), "where": ((y > 0).astype(float), y, x)}
    for name, args in calls.items():
        want = np.asarray(getattr(jax_ops, name)(*args))
        got = np.asarray(ca.DM(getattr(casadi_ops, name)(*(ca.DM(a) if isinstance(a, np.ndarray) else a
                                                            for a in args)))).reshape(want.shape)
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15, err_msg=name)
    np.testing.assert_array_equal(np.asarray(casadi_ops.stack([1.0, 2.0])).ravel(), [1.0, 2.0])


@qg.system
class Saturated:
    """A damped pendulum with a saturating, smoothly limited torque (uses every new operation)."""

    dt: float = 0.1
    n_states, n_inputs = 2, 1

    def step(self, x, u, ops=qg.JAX_OPS):
        torque = ops.clip(ops.tanh(u[0]) * ops.sqrt(1.0 + ops.abs(x[0])), -1.0, 1.0)
        damping = ops.exp(-0.1 * ops.abs(x[1]))
        angle = ops.atan2(ops.sin(x[0]), ops.cos(x[0]))
        damping = ops.where(x[1] > 0, damping, 0.5 * damping)     # a choice on the state, not an if
        return ops.stack([x[0] + self.dt * x[1], x[1] + self.dt * (-ops.sin(angle) * damping + torque)])


def test_a_system_on_the_new_operations_traces_in_casadi_as_in_jax():
    from quantgraph.model.ops import numeric_twin
    from quantgraph.references.continuous import _casadi_ops

    system = Saturated()
    rng = np.random.default_rng(1)
    for _ in range(5):
        x, u = rng.normal(size=2) * 2, rng.normal(size=1) * 3
        want = np.asarray(system.step(x, u))
        got = np.asarray(ca.DM(numeric_twin(system).step(ca.DM(x), ca.DM(u), _casadi_ops()))).ravel()
        np.testing.assert_allclose(got, want, rtol=1e-13)


def test_jax_ops_is_exported():
    assert qg.JAX_OPS is qg.model.ops.JAX_OPS and isinstance(qg.JAX_OPS, qg.MathOps)
