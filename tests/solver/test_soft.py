"""The soft receding-horizon loop: its T → 0 limit, straight-through values and
gradients against central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg

CONFIG = qg.QuantGraphConfig()  # M = 6, N_c = 2: 12-bit windows
KEY = jax.random.key(0)
SMALL_POLE = qg.QuantGraphConfig(global_bits=3)  # 6-bit windows


def pole_problem(pole_mass=0.1, cart_mass=1.0, length=0.5, x0=(0.0, 3.0, 0.0, 0.0)):
    """A short cart-pole swing-up (T = 8) with the paper's costs and state box."""
    base = qg.cart_pole_problem(horizon=8, bits=3)
    system = qg.cart_pole(pole_mass=pole_mass, cart_mass=cart_mass, length=length)
    return qg.TrajectoryProblem(system, base.cost, base.grid, base.horizon, jnp.asarray(x0),
                                state_bounds=base.state_bounds)


def di_problem(q=(2000.0, 50.0), x_ref=(1.0, 0.0), dt=0.1, x0=(0.0, 0.0)):
    base = qg.double_integrator_problem()
    cost = qg.QuadraticCost(Q=jnp.diag(jnp.asarray(q)), R=jnp.array([[0.1]]), P=1e8 * jnp.eye(2),
                            x_ref=jnp.asarray(x_ref))
    return qg.TrajectoryProblem(qg.double_integrator(dt), cost, base.grid, base.horizon, jnp.asarray(x0))


@pytest.mark.parametrize("make, config", [(qg.double_integrator_problem, CONFIG), (pole_problem, SMALL_POLE)])
def test_soft_loop_tends_to_the_exhaustive_loop_as_T_goes_to_0(make, config):
    problem = make()
    exhaustive = qg.solve(problem, KEY, config, search="exhaustive")
    scale = float(exhaustive.cost)
    gaps = []
    for relative in (1e-1, 1e-3, 1e-5, 1e-9):
        soft = qg.solve(problem, KEY, config, search="soft", temperature=relative * scale)
        gaps.append(float(np.abs(np.asarray(soft.us) - np.asarray(exhaustive.us)).max()))
    assert gaps[0] > 1e-3, gaps  # a warm loop differs
    assert all(b <= a + 1e-12 for a, b in zip(gaps, gaps[1:])), gaps
    assert gaps[-1] < 1e-9, gaps
    np.testing.assert_allclose(soft.cost, exhaustive.cost, rtol=1e-9)


@pytest.mark.parametrize("make, config", [(qg.double_integrator_problem, CONFIG), (pole_problem, SMALL_POLE)])
def test_straight_through_values_are_the_exhaustive_loop(make, config):
    problem = make()
    exhaustive = qg.solve(problem, KEY, config, search="exhaustive")
    straight = qg.solve(problem, KEY, config, search="straight-through", temperature=10.0)
    np.testing.assert_array_equal(straight.us, exhaustive.us)
    np.testing.assert_array_equal(straight.xs, exhaustive.xs)
    np.testing.assert_array_equal(straight.window_cost, exhaustive.window_cost)
    assert float(straight.cost) == float(exhaustive.cost)


def test_soft_solution_records():
    problem = qg.double_integrator_problem()
    soft = qg.solve(problem, KEY, CONFIG, search="soft", temperature=1e3)
    W = problem.horizon - CONFIG.control_horizon + 1
    assert soft.plans.shape == (W, 2, 1) and soft.us.shape == (12, 1)
    np.testing.assert_array_equal(soft.queries, 0)
    np.testing.assert_array_equal(soft.status, int(qg.search.results.RESULTS.successful))
    # the expected window cost is at least the window's optimum
    assert np.all(np.asarray(soft.window_cost) >= np.asarray(soft.window_min) * (1 - 1e-12))
    # the closed loop is the true rollout of the soft inputs, and the last window's whole plan is applied
    np.testing.assert_allclose(soft.xs, qg.rollout(problem.system, problem.x0, soft.us), atol=1e-12)
    np.testing.assert_array_equal(soft.us[-2:], soft.plans[-1])


def central_difference(f, x, relative=1e-5):
    x = np.asarray(x, dtype=np.float64)
    out = np.zeros_like(x)
    for i in np.ndindex(x.shape):
        h = relative * max(abs(x[i]), 1.0)
        up, down = x.copy(), x.copy()
        up[i] += h
        down[i] -= h
        out[i] = (float(f(jnp.asarray(up))) - float(f(jnp.asarray(down)))) / (2 * h)
    return out


def di_loss(build, temperature=1e5):
    """A user loss on the soft loop: tracking error of the states plus the closed-loop cost."""
    def loss(theta):
        sol = qg.solve(build(theta), KEY, CONFIG, search="soft", temperature=temperature)
        return jnp.sum((sol.xs - jnp.array([1.0, 0.0])) ** 2) + 1e-4 * sol.cost
    return loss


DI_FAMILIES = {
    "cost weights": (lambda th: di_problem(q=th), [2000.0, 50.0]),
    "references": (lambda th: di_problem(x_ref=th), [1.0, 0.0]),
    "dt": (lambda th: di_problem(dt=th), 0.1),
    "A, B": (lambda th: qg.TrajectoryProblem(qg.LinearSystem(th[:4].reshape(2, 2), th[4:].reshape(2, 1)),
                                             di_problem().cost, di_problem().grid, 12, jnp.zeros(2)),
             [1.0, 0.1, 0.0, 1.0, 0.005, 0.1]),
    "x0": (lambda th: di_problem(x0=th), [0.1, -0.2]),
    "control bounds": (lambda th: qg.TrajectoryProblem(qg.double_integrator(0.1), di_problem().cost,
                                                       qg.ControlGrid(th[0], th[1], 6), 12, jnp.zeros(2)),
                       [-5.0, 5.0]),
}


@pytest.mark.parametrize("family", list(DI_FAMILIES))
def test_double_integrator_gradients_match_finite_differences(family):
    build, theta = DI_FAMILIES[family]
    loss = di_loss(build)
    theta = jnp.asarray(theta, dtype=jnp.float64)
    grad = np.asarray(jax.grad(loss)(theta))
    fd = central_difference(loss, theta, relative=1e-6)
    assert np.any(grad != 0)
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


POLE_FAMILIES = {
    "pole mass": (lambda th: pole_problem(pole_mass=th), 0.1),
    "cart mass and length": (lambda th: pole_problem(cart_mass=th[0], length=th[1]), [1.0, 0.5]),
    "x0": (lambda th: pole_problem(x0=th), [0.0, 3.0, 0.0, 0.0]),
    "control bounds": (lambda th: qg.TrajectoryProblem(pole_problem().system, pole_problem().cost,
                                                       qg.ControlGrid(th[0], th[1], 3), 8, jnp.array([0.0, 3.0, 0, 0]),
                                                       state_bounds=pole_problem().state_bounds), [-10.0, 10.0]),
}


@pytest.mark.parametrize("family", list(POLE_FAMILIES))
def test_cart_pole_gradients_match_finite_differences(family):
    build, theta = POLE_FAMILIES[family]

    def loss(th):
        sol = qg.solve(build(th), KEY, SMALL_POLE, search="soft", temperature=50.0)
        return sol.cost

    theta = jnp.asarray(theta, dtype=jnp.float64)
    grad = np.asarray(jax.grad(loss)(theta))
    fd = central_difference(loss, theta)
    assert np.any(grad != 0)
    np.testing.assert_allclose(grad, fd, rtol=1e-4, atol=1e-6 * np.abs(fd).max())


def test_temperature_gradient_and_vmap_over_initial_states():
    def cost(x0, temperature):
        return qg.solve(di_problem(x0=x0), KEY, CONFIG, search="soft", temperature=temperature).cost

    x0s = jnp.array([[0.0, 0.0], [0.2, 0.1], [-0.3, 0.5]])
    batched = jax.jit(jax.vmap(cost, in_axes=(0, None)))(x0s, 1e3)
    np.testing.assert_allclose(batched, [cost(x, 1e3) for x in x0s], rtol=1e-10)  # vmapped sums reorder
    g = float(jax.grad(cost, argnums=1)(x0s[1], 1e3))
    fd = float(central_difference(lambda T: cost(x0s[1], T), 1e3))
    np.testing.assert_allclose(g, fd, rtol=1e-4)


def test_reverse_mode_memory_does_not_grow_with_windows_times_strings():
    """Every window and every string's rollout is rematerialised in the backward pass, so at a
    fixed prediction horizon 4× the windows add only their carried states (a few bytes each),
    not a table of 2^n costs (let alone 2^n rollouts) per window."""
    def temp_bytes(horizon):
        base = qg.cart_pole_problem(horizon=horizon, bits=4)
        config = qg.QuantGraphConfig(global_bits=4, prediction_horizon=6)

        def loss(m):
            problem = qg.TrajectoryProblem(qg.cart_pole(pole_mass=m), base.cost, base.grid, horizon, base.x0,
                                           state_bounds=base.state_bounds)
            return qg.solve(problem, KEY, config, search="soft", temperature=10.0).cost

        compiled = jax.jit(jax.grad(loss)).lower(0.1).compile()
        return compiled.memory_analysis().temp_size_in_bytes

    small, large = temp_bytes(12), temp_bytes(48)
    per_window = (large - small) / (48 - 12)  # measured: about 70 bytes (state, plan, key)
    assert per_window < 2**8 * 8 / 8, (small, large)  # an eighth of one 8-bit window's cost table


@pytest.mark.parametrize("kwargs, match", [
    (dict(search="soft"), "needs a temperature"),
    (dict(search="soft", temperature=0.0), "temperature must be a finite number > 0"),
    (dict(search="soft", temperature=-1.0), "temperature must be a finite number > 0"),
    (dict(search="soft", temperature=float("nan")), "temperature must be a finite number > 0"),
    (dict(search="straight-through", temperature=[1.0, 2.0]), "temperature must be a scalar"),
    (dict(search="gas", temperature=1.0), "takes none"),
    (dict(search="soft", temperature=5e-324), "smallest normal"),
    (dict(search="soft", temperature=1.0, config=qg.QuantGraphConfig(local_bits=6)), "config.local_bits"),
    (dict(search="soft", temperature=1.0, config=qg.QuantGraphConfig(policy="cold")), "config.policy"),
    (dict(search="soft", temperature=1.0, config=qg.QuantGraphConfig(gas=qg.GasConfig(fidelity=0.9))),
     "config.gas"),
    (dict(search="annealed"), "search must be one of"),
])
def test_bad_soft_input(kwargs, match):
    kwargs.setdefault("config", CONFIG)
    with pytest.raises((ValueError, TypeError), match=match):
        qg.solve(qg.double_integrator_problem(), KEY, **kwargs)


def test_soft_solve_batch_over_states_and_pole_masses_equals_single_solves():
    x0s = jnp.array([[0.0, 0.0], [0.2, 0.1], [-0.3, 0.5], [0.5, -1.0]])
    batch = qg.solve_batch(qg.double_integrator_problem(), KEY, CONFIG, search="soft", temperature=1e3, x0=x0s)
    for i, x in enumerate(x0s):
        single = qg.solve(di_problem(x0=x), KEY, CONFIG, search="soft", temperature=1e3)
        # batched softmin sums may round differently (the hard searches agree bit for bit: test_batch.py)
        np.testing.assert_allclose(batch.us[i], single.us, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(batch.cost[i], single.cost, rtol=1e-10)

    masses = jnp.array([0.05, 0.1, 0.2])

    def batched_costs(masses):
        problems = jax.vmap(lambda m: pole_problem(pole_mass=m))(masses)
        return qg.solve_batch(problems, KEY, SMALL_POLE, search="soft", temperature=50.0).cost

    def single_cost(m):
        return qg.solve(pole_problem(pole_mass=m), KEY, SMALL_POLE, search="soft", temperature=50.0).cost

    np.testing.assert_allclose(batched_costs(masses), [single_cost(m) for m in masses], rtol=1e-10)
    np.testing.assert_allclose(jax.jacrev(lambda m: jnp.sum(batched_costs(m)))(masses),
                               [jax.grad(single_cost)(m) for m in masses], rtol=1e-9)


def test_a_window_without_a_feasible_string_applies_the_exhaustive_choice():
    """Every string of every window leaves the box (|q| ≤ 0.001, no grid force is 0): the soft
    loop then takes string 0 and keeps the shifted incumbent after, as the exhaustive search."""
    base = pole_problem()
    box = (jnp.array([-1e-3, -10.0, -10.0, -20.0]), jnp.array([1e-3, 10.0, 10.0, 20.0]))
    problem = qg.TrajectoryProblem(base.system, base.cost, base.grid, base.horizon, base.x0, state_bounds=box)
    exhaustive = qg.solve(problem, KEY, SMALL_POLE, search="exhaustive")
    soft = qg.solve(problem, KEY, SMALL_POLE, search="soft", temperature=1e-6)
    assert int(exhaustive.status[0]) == int(qg.search.results.RESULTS.infeasible)
    np.testing.assert_array_equal(soft.status, exhaustive.status)
    np.testing.assert_allclose(soft.us, exhaustive.us, atol=1e-9)


def test_soft_solve_batch_is_differentiable_in_x0_and_refuses_reversed_batched_grids():
    problem, config = qg.double_integrator_problem(horizon=3), qg.QuantGraphConfig(global_bits=2)

    def total(x0):
        return qg.solve_batch(problem, KEY, config, "soft", x0=x0, temperature=10.0).cost.sum()

    x0 = jnp.array([[0.0, 0.0], [0.3, -0.2]])
    grad = np.asarray(jax.grad(total)(x0))
    single = jax.grad(lambda x: qg.solve(qg.double_integrator_problem(horizon=3, x0=x), KEY, config,
                                         search="soft", temperature=10.0).cost)
    np.testing.assert_allclose(grad, [single(x) for x in x0], rtol=1e-9)
    build = lambda m: qg.TrajectoryProblem(problem.system, problem.cost, qg.ControlGrid(-m, m, 2), 3, jnp.zeros(2))
    with pytest.raises(ValueError, match="element 1 has u_min"):
        qg.solve_batch(jax.vmap(build)(jnp.array([1.0, -5.0])), KEY, config, "exhaustive")


def test_grover_outcome_weights_are_the_exact_distribution_and_its_tempered_limit(rng):
    from quantgraph.search import grover
    from quantgraph.solver.soft import grover_outcome_weights

    costs = rng.integers(0, 7, 64).astype(float)   # ties
    costs[[3, 9]] = np.inf                          # never marked
    for threshold in (-1.0, 0.5, 3.5, 6.5, np.inf):
        for r in range(7):
            exact = np.asarray(grover.outcome_probabilities(costs, threshold, r))
            np.testing.assert_allclose(grover_outcome_weights(costs, threshold, r), exact, rtol=0, atol=1e-15)
            tempered = np.asarray(grover_outcome_weights(costs, threshold, r, temperature=1e-3))
            np.testing.assert_allclose(tempered, exact, rtol=0, atol=1e-12)   # margins 0.5 = 500 T
            assert abs(tempered.sum() - 1.0) < 1e-12 and np.all(tempered[[3, 9]] <= exact[[3, 9]] + 1e-15)


def test_tempered_grover_outcome_weights_match_finite_differences(rng):
    from quantgraph.solver.soft import grover_outcome_weights

    costs, plans = rng.normal(size=32), rng.normal(size=32)
    expected_plan = lambda c, tau: grover_outcome_weights(c, tau, 2, temperature=0.3) @ plans
    grad_c, grad_tau = jax.grad(expected_plan, argnums=(0, 1))(jnp.asarray(costs), 0.1)
    h = 1e-6
    fd_tau = (expected_plan(costs, 0.1 + h) - expected_plan(costs, 0.1 - h)) / (2 * h)
    np.testing.assert_allclose(grad_tau, fd_tau, rtol=1e-6)
    for i in (0, 7, 31):
        e = np.zeros(32)
        e[i] = h
        fd = (expected_plan(costs + e, 0.1) - expected_plan(costs - e, 0.1)) / (2 * h)
        np.testing.assert_allclose(grad_c[i], fd, rtol=1e-6, atol=1e-10)
    # the exact distribution is piecewise constant in the costs: zero derivative
    exact = jax.grad(lambda c: grover_outcome_weights(c, 0.1, 2) @ plans)(jnp.asarray(costs))
    assert np.all(np.asarray(exact) == 0)


def test_temperature_gradient_is_finite_at_a_tiny_temperature():
    """At T = 1e-300 the weights are the argmin's indicator: the derivative in T is 0, not NaN
    (JAX's quotient rule would multiply 0 by 1/T² = inf)."""
    problem = qg.double_integrator_problem()
    cost = lambda T: qg.solve(problem, KEY, CONFIG, search="soft", temperature=T).cost
    for T in (1e-300, 1e-200):
        assert float(jax.grad(cost)(T)) == 0.0
    costs = jnp.array([0.0, 1e-299, 2.0, jnp.inf])  # a second string within 800 T: weighed
    from quantgraph.solver.soft import softmin_weights
    grad = jax.grad(lambda T: softmin_weights(costs, T) @ jnp.arange(4.0))(1e-300)
    assert np.isfinite(float(grad))
