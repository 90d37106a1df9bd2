"""Dynamics against closed forms and hand-written numpy integrators."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.linalg import expm

import quantgraph as qg
from conftest import NUMPY_STEPS, numpy_paper_step


def test_zero_order_hold_of_double_integrator_is_exact():
    dt = 0.1
    sys = qg.LinearSystem.from_continuous([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], dt)
    np.testing.assert_allclose(sys.A, [[1, dt], [0, 1]], atol=1e-14)
    np.testing.assert_allclose(sys.B, [[dt**2 / 2], [dt]], atol=1e-14)
    di = qg.double_integrator(dt)
    np.testing.assert_allclose(di.A, sys.A, atol=1e-14)
    np.testing.assert_allclose(di.B, sys.B, atol=1e-14)


def test_zero_order_hold_matches_scipy_on_a_random_system(rng):
    Ac, Bc = rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    sys = qg.LinearSystem.from_continuous(Ac, Bc, 0.3)
    block = np.zeros((5, 5))
    block[:3, :3], block[:3, 3:] = Ac, Bc
    phi = expm(block * 0.3)
    np.testing.assert_allclose(sys.A, phi[:3, :3], rtol=1e-10)
    np.testing.assert_allclose(sys.B, phi[:3, 3:], rtol=1e-10)


def test_rollout_equals_a_python_loop(rng):
    A, B = rng.normal(size=(3, 3)) / 2, rng.normal(size=(3, 2))
    us, x0 = rng.normal(size=(7, 2)), rng.normal(size=3)
    xs = [x0]
    for u in us:
        xs.append(A @ xs[-1] + B @ u)
    np.testing.assert_allclose(qg.rollout(qg.LinearSystem(A, B), x0, us), np.stack(xs), rtol=1e-12)


@pytest.mark.parametrize("model,numpy_step", NUMPY_STEPS.items())
def test_cart_pole_matches_hand_transcription(rng, model, numpy_step):
    sys = qg.cart_pole(model=model)
    us = rng.uniform(-10, 10, size=(30, 1))
    x = np.array([0.0, np.pi, 0.0, 0.0])
    xs = [x]
    for u in us:
        xs.append(numpy_step(xs[-1], u[0]))
    np.testing.assert_allclose(qg.rollout(sys, x, us), np.stack(xs), rtol=1e-10, atol=1e-12)


def _energy(model, x, m=0.1, M=1.0, l=0.5, g=9.81):
    """Lagrangian energy: the point mass at ``(q − l sin θ, l cos θ)``; the rod's centre of mass
    at ``(q + l sin θ, l cos θ)`` with inertia ``m l²/3`` about it."""
    q, th, qd, thd = x
    if model == "point-mass":
        return 0.5 * (M + m) * qd**2 - m * l * np.cos(th) * qd * thd + 0.5 * m * l**2 * thd**2 + m * g * l * np.cos(th)
    return (0.5 * (M + m) * qd**2 + m * l * np.cos(th) * qd * thd + 0.5 * (4 / 3) * m * l**2 * thd**2
            + m * g * l * np.cos(th))


def _rk4_energies(sys, x0, h=1e-3, steps=3000):
    def rk4(x, _):
        f = lambda y: sys.derivative(y, jnp.zeros(1))
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        nxt = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return nxt, nxt

    _, xs = jax.lax.scan(rk4, jnp.asarray(x0), None, length=steps)
    return np.asarray(xs)


@pytest.mark.parametrize("model", ["point-mass", "rod"])
def test_cart_pole_conserves_its_lagrangian_energy_without_force(model):
    """A fine RK4 integration of the model's ODE with F = 0 keeps the energy of the
    mechanical system it claims to be (derived independently, from its Lagrangian)."""
    x0 = np.array([0.0, 2.5, 0.7, -3.0])
    xs = _rk4_energies(qg.cart_pole(model=model), x0)
    energy = np.array([_energy(model, x) for x in xs])
    e0 = _energy(model, x0)
    assert np.max(np.abs(energy - e0)) < 1e-9 * abs(e0)
    assert np.ptp(xs[:, 1]) > 1.0  # the pole really swung


def test_paper_model_differs_from_the_point_mass_only_through_the_rate_term():
    """θ̈ agrees; q̈ differs by m l sin θ (θ̇² − θ̇)/μ; the printed θ̇ does not conserve energy."""
    paper, point = qg.cart_pole(model="paper"), qg.cart_pole(model="point-mass")
    for x in (np.array([0.3, 1.1, -0.4, 2.0]), np.array([0.0, -2.0, 1.0, -0.5])):
        (qa, ta), (qb, tb) = paper.accelerations(jnp.asarray(x), 1.5), point.accelerations(jnp.asarray(x), 1.5)
        mu = 1.0 + 0.1 * np.sin(x[1]) ** 2
        assert float(ta) == pytest.approx(float(tb), rel=1e-14)
        assert float(qb) - float(qa) == pytest.approx(-0.1 * 0.5 * np.sin(x[1]) * (x[3] ** 2 - x[3]) / mu, rel=1e-12)
    x0 = np.array([0.0, 2.5, 0.7, -3.0])
    drift = np.abs(np.array([_energy("point-mass", x) for x in _rk4_energies(paper, x0)]) - _energy("point-mass", x0))
    assert drift.max() > 1e-3


def test_cart_pole_upright_is_unstable_and_hanging_is_stable():
    sys = qg.cart_pole()
    up = qg.rollout(sys, jnp.array([0, 0.01, 0, 0.0]), jnp.zeros((40, 1)))
    down = qg.rollout(sys, jnp.array([0, np.pi - 0.01, 0, 0.0]), jnp.zeros((40, 1)))
    assert abs(float(up[-1, 1])) > 0.1
    assert abs(float(down[-1, 1]) - np.pi) < 0.05


def test_cart_pole_window_costs_with_angle_cost_match_numpy(rng):
    sys = qg.cart_pole()
    quad = qg.QuadraticCost(np.diag([10, 0.001, 1, 0.001]), 0.001, np.diag([3000, 0.01, 1, 0.01]))
    cost = quad + qg.AngleCost(100.0, 10000.0, index=1)
    bounds = (np.array([-2, -2 * np.pi, -10, -4 * np.pi]), np.array([2, 2 * np.pi, 10, 4 * np.pi]))
    problem = qg.TrajectoryProblem(sys, cost, qg.ControlGrid(-10, 10, 3), 6,
                                   np.array([0, np.pi, 0, 0.0]), state_bounds=bounds)
    x = np.array([0.1, 2.5, 0.5, 1.0])
    got = np.asarray(qg.window_costs(problem, x, 2, 2))
    Qd, Pd = np.diag([10, 0.001, 1, 0.001]), np.diag([3000, 0.01, 1, 0.01])
    ang = lambda th: (np.sin(0) - np.sin(th)) ** 2 + (np.cos(0) - np.cos(th)) ** 2
    for s in range(2**6):
        u = [-10 + 20 / 7 * ((s >> 3 * k) & 7) for k in range(2)]
        xs, J, ok = x.copy(), 0.0, True
        for k in range(2, 6):
            uk = u[min(k - 2, 1)]
            J += xs @ Qd @ xs + 0.001 * uk**2 + 100 * ang(xs[1])
            xs = numpy_paper_step(xs, uk)
            ok &= bool(np.all((xs >= bounds[0]) & (xs <= bounds[1])))
        J += xs @ Pd @ xs + 10000 * ang(xs[1])
        want = J if ok else np.inf
        assert (got[s] == want) if not ok else abs(got[s] - want) <= 1e-9 * abs(want), s


def test_function_cost_is_accepted():
    cost = qg.FunctionCost(lambda x, u, k: jnp.sum(x**4) + jnp.sum(u**2), lambda x: 5.0 * jnp.sum(x**2))
    problem = qg.TrajectoryProblem(qg.double_integrator(0.1), cost, qg.ControlGrid(-1, 1, 2), 3,
                                   np.array([1.0, 0.0]))
    costs = qg.window_costs(problem, problem.x0, 0, 1)
    x, J = np.array([1.0, 0.0]), 0.0
    A, B = np.array([[1, 0.1], [0, 1]]), np.array([0.005, 0.1])
    for _ in range(3):
        J += np.sum(x**4) + 1.0
        x = A @ x + B * 1.0
    J += 5 * np.sum(x**2)
    np.testing.assert_allclose(costs[3], J, rtol=1e-12)   # index 3 = level 3 = u = +1


@pytest.mark.parametrize("build,match", [
    (lambda: qg.cart_pole(dt=0.0), "dt must be > 0"),
    (lambda: qg.cart_pole(pole_mass=np.nan), "pole_mass must be finite"),
    (lambda: qg.double_integrator(-1.0), "dt must be > 0"),
    (lambda: qg.rollout(qg.double_integrator(), np.zeros(3), np.zeros((2, 1))), "x0 must have shape"),
    (lambda: qg.rollout(qg.double_integrator(), np.zeros(2), np.zeros((2, 2))), "us must have shape"),
    (lambda: qg.AngleCost(1.0, 1.0, index=5).check_dims(4, 1, 3), "index=5"),
    (lambda: qg.cart_pole(model="pendulum"), "model must be one of"),
    (lambda: qg.model.systems.cart_pole_accelerations("bogus", (0.1, 1.0, 0.5, 9.81), 0.0, 0.0, 0.0),
     "model must be one of"),
    (lambda: qg.cart_pole(length=-0.5), "length must be > 0"),
])
def test_bad_system_input(build, match):
    with pytest.raises((ValueError, TypeError), match=match):
        build()


def test_a_system_of_ones_own_and_the_refusals():
    """``@qg.system`` makes a class a system the solver compiles over (its fields differentiable
    leaves, ``static`` ones constants); anything else is refused at ``TrajectoryProblem`` with the
    reason, and the CasADi references trace a system written on ``ops`` but not one on jax.numpy."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    import pytest

    import quantgraph as qg
    from quantgraph.model.ops import JAX_OPS

    @qg.system(static=("label",))
    class Decay:
        rate: float = 0.5
        label: str = "decay"
        n_states = 1
        n_inputs = 1

        def step(self, x, u, ops=JAX_OPS):
            return ops.stack([x[0] - self.rate * x[0] + u[0]])

    cost = qg.QuadraticCost(Q=np.eye(1), R=np.eye(1), P=np.eye(1))
    grid = qg.ControlGrid(-1.0, 1.0, 3)
    problem = qg.TrajectoryProblem(Decay(), cost, grid, horizon=4, x0=jnp.array([1.0]))
    assert not Decay.is_linear
    us = jnp.full((4, 1), -0.25)
    xs = qg.rollout(problem.system, problem.x0, us)
    by_hand = [1.0]
    for _ in range(4):
        by_hand.append(by_hand[-1] * 0.5 - 0.25)
    np.testing.assert_allclose(np.asarray(xs[:, 0]), by_hand, rtol=1e-15)
    grad = jax.grad(lambda r: qg.rollout(Decay(rate=r), problem.x0, us)[-1, 0])(0.5)
    assert float(grad) == pytest.approx(-4 * 0.5**3 - 0.25 * (-1 - 2 * 0.5 - 3 * 0.5**2), rel=1e-12)
    exhaustive = qg.solve(problem, jax.random.key(0), qg.QuantGraphConfig(global_bits=3, control_horizon=1),
                          search="exhaustive")
    assert np.isfinite(float(exhaustive.cost))

    class Plain:
        n_states, n_inputs = 1, 1

        def step(self, x, u, ops=JAX_OPS):
            return x

    @qg.system
    class Labelled:
        label: str = "oops"
        n_states, n_inputs = 1, 1

        def step(self, x, u, ops=JAX_OPS):
            return x

    @qg.system
    class Holding:
        fn: object = len
        n_states, n_inputs = 1, 1

        def step(self, x, u, ops=JAX_OPS):
            return x

    for bad, match in ((Plain(), "decorate its class with @quantgraph.system"),
                       (Labelled(), "static="), (Holding(), "static="), (Decay, "an instance")):
        with pytest.raises(TypeError, match=match):
            qg.TrajectoryProblem(bad, cost, grid, horizon=4, x0=jnp.array([1.0]))

    with pytest.raises(TypeError, match="static must be a tuple"):
        qg.system(static="label")
    with pytest.raises(TypeError, match="not fields"):
        qg.system(static=("typo",))(type("T", (), {"__annotations__": {"rate": float}, "rate": 1.0}))
    with pytest.raises(TypeError, match="plain class attribute"):
        qg.system(type("T", (), {"__annotations__": {"n_states": int}, "n_states": 1}))
    with pytest.raises(TypeError, match="decorated twice"):
        qg.system(Decay)

    pytest.importorskip("casadi")
    from quantgraph.references.continuous import open_loop_optimum

    @qg.system
    class OnJaxNumpy:
        rate: float = 0.5
        n_states, n_inputs = 1, 1

        def step(self, x, u, ops=JAX_OPS):
            return jnp.stack([jnp.sin(x[0]) + u[0]])

    with pytest.raises(TypeError, match="write step on ops"):
        open_loop_optimum(qg.TrajectoryProblem(OnJaxNumpy(), cost, grid, horizon=4, x0=jnp.array([1.0])))
    reference = open_loop_optimum(problem)
    assert reference.cost <= float(exhaustive.cost) + 1e-9
