"""Feedback under imperfection (``solver.feedback``): a plant apart from the model, process and
sensor noise drawn apart from the searches' keys, and the per-window miss record ``window_excess``."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.solver.feedback import Noise, check_noise, noise_streams

DI = qg.double_integrator_problem(bits=3, horizon=5)
DI_CONFIG = qg.QuantGraphConfig(global_bits=3)        # 4 windows of 6 bits
W = 4
CP_CONFIG = qg.QuantGraphConfig(global_bits=3)


def _cart_pole():
    return qg.cart_pole_problem(horizon=8, bits=3)


def assert_identical(a: qg.Solution, b: qg.Solution) -> None:
    for field in a._fields:
        want, got = getattr(a, field), getattr(b, field)
        assert (want is None) == (got is None), field
        for w, g in zip(jax.tree.leaves(want), jax.tree.leaves(got)):
            np.testing.assert_array_equal(np.asarray(g), np.asarray(w), err_msg=field)


@pytest.mark.parametrize("search", ["gas", "straight-through"])
def test_the_model_as_plant_and_zero_noise_give_the_solution_without_them(search):
    """The feedback path (true states carried by the loop, noise added) with nothing departing from
    the model is bit for bit the loop without it, every field: the searches' keys are untouched."""
    temperature = 1.0 if search != "gas" else None
    key = jax.random.key(3)
    plain = qg.solve(DI, key, DI_CONFIG, search=search, temperature=temperature)
    zero = np.zeros((2, 2))
    fed = qg.solve(DI, key, DI_CONFIG, search=search, temperature=temperature, plant=qg.double_integrator(0.1),
                   process_noise=zero, measurement_noise=zero)
    assert_identical(plain, fed)
    np.testing.assert_array_equal(np.asarray(plain.window_states), np.asarray(plain.xs[:W]))


def test_another_plant_drives_every_recorded_step_while_the_windows_plan_on_the_model():
    """Planned on the nominal cart pole, run on one with a 20 % heavier pole: every recorded
    transition is the plant's step (to 2 ulps: XLA's vectorised sin/cos in the compiled loop may
    round a last bit apart from one jitted step, as eager and jitted steps do), and every window's
    cost is its plan's cost on the model from the state it started from (so its prediction, the
    model's rollout, is not the plant's)."""
    model, plant = _cart_pole(), qg.cart_pole(pole_mass=0.12)
    sol = qg.solve(model, jax.random.key(0), CP_CONFIG, search="exhaustive", plant=plant)
    xs, us = np.asarray(sol.xs), np.asarray(sol.us)
    step = jax.jit(plant.step)
    for k in range(model.horizon):
        np.testing.assert_array_max_ulp(np.asarray(step(xs[k], us[k])), xs[k + 1], maxulp=2)
    nominal = np.asarray(jax.vmap(model.system.step)(xs[:-1], us))
    assert np.all(np.abs(nominal - xs[1:])[1:].max(1) > 1e-6)  # from rest at θ = π the mass acts after step 0
    np.testing.assert_array_equal(np.asarray(sol.window_states), xs[:len(sol.plans)])
    for t, plan in enumerate(np.asarray(sol.plans)):
        on_model = float(qg.plan_cost(model, xs[t], t, plan))
        np.testing.assert_allclose(on_model, float(sol.window_cost[t]), rtol=1e-12, err_msg=f"window {t}")
    assert float(sol.cost) == pytest.approx(float(qg.trajectory_cost(model, sol.xs, sol.us)), rel=1e-12)


def test_process_noise_is_the_gap_between_each_step_and_the_plant_and_sensor_noise_offsets_each_window():
    """``x_{k+1} − plant.step(x_k, u_k)`` is the process stream's draw ``k``; each window planned from
    the true state plus the measurement stream's draw ``t``; the same key gives the same run, another
    key other noise."""
    plant = qg.double_integrator(0.12)
    process, sensor = np.diag([1e-4, 4e-4]), np.array([[1e-4, 5e-5], [5e-5, 1e-4]])
    key = jax.random.key(5)
    sol = qg.solve(DI, key, DI_CONFIG, "exhaustive", plant=plant, process_noise=process, measurement_noise=sensor)
    stream_w, stream_v = noise_streams(key)
    w = np.asarray(check_noise("p", process, 2).draws(stream_w, DI.horizon))
    v = np.asarray(check_noise("m", sensor, 2).draws(stream_v, len(sol.plans)))
    xs, us = np.asarray(sol.xs), np.asarray(sol.us)
    gaps = xs[1:] - np.asarray(jax.vmap(plant.step)(xs[:-1], us))
    np.testing.assert_allclose(gaps, w, rtol=0, atol=1e-13)
    assert np.all(np.abs(w) > 1e-6)
    np.testing.assert_allclose(np.asarray(sol.window_states) - xs[:W], v, rtol=0, atol=1e-13)
    again = qg.solve(DI, key, DI_CONFIG, "exhaustive", plant=plant, process_noise=process, measurement_noise=sensor)
    assert_identical(sol, again)
    other = qg.solve(DI, jax.random.key(6), DI_CONFIG, "exhaustive", plant=plant, process_noise=process,
                     measurement_noise=sensor)
    assert not np.array_equal(np.asarray(other.window_states[1:]), np.asarray(sol.window_states[1:]))


def test_noise_draws_have_the_asked_mean_and_covariance_singular_or_not():
    """20 000 draws of a rank-2 covariance in 3-D: every entry of the sample mean within 4 standard
    errors of 0 (``√(Σ_ii/n)``) and of the sample covariance within 4 standard errors of ``Σ_ij``
    (``√((Σ_ii Σ_jj + Σ_ij²)/n)``, Gaussian); the null direction gets no noise at all."""
    n = 20_000
    root = np.array([[1.0, 0.0], [0.5, 2.0], [-1.0, 0.3]])
    sigma = root @ root.T                                  # rank 2
    draws = np.asarray(check_noise("process_noise", sigma, 3).draws(jax.random.key(11), n))
    assert draws.shape == (n, 3)
    mean_se = np.sqrt(np.diag(sigma) / n)
    assert np.all(np.abs(draws.mean(0)) < 4 * mean_se), (draws.mean(0), mean_se)
    sample = np.cov(draws.T, bias=True)
    cov_se = np.sqrt((np.outer(np.diag(sigma), np.diag(sigma)) + sigma**2) / n)
    assert np.all(np.abs(sample - sigma) < 4 * cov_se), (sample - sigma) / cov_se
    null = np.cross(root[:, 0], root[:, 1])
    assert np.max(np.abs(draws @ null)) < 1e-9 * np.abs(draws).max()


def test_a_noise_function_is_called_with_each_steps_key_and_index():
    """``(key, t) -> (n_x,)``: here a deterministic ``(t, −t)``, so the gaps are exactly known."""
    sol = qg.solve(DI, jax.random.key(1), DI_CONFIG, "exhaustive",
                   process_noise=lambda key, t: 1e-3 * jnp.stack([t, -t]))
    xs, us = np.asarray(sol.xs), np.asarray(sol.us)
    gaps = xs[1:] - np.asarray(jax.vmap(DI.system.step)(xs[:-1], us))
    ts = np.arange(DI.horizon)
    np.testing.assert_allclose(gaps, 1e-3 * np.stack([ts, -ts], 1), rtol=0, atol=1e-13)


def test_window_excess_is_nonnegative_and_zero_exactly_where_the_window_was_optimal():
    """A starved GroverMin (2 queries a window, cold threshold) misses windows; the excess is their
    cost over the window optimum, > 0 there and exactly 0 elsewhere; unchecked (``window_min`` NaN)
    it is NaN, and +inf for a window with no feasible string."""
    config = qg.QuantGraphConfig(global_bits=3, policy="cold", gas=qg.GasConfig(max_queries=2))
    batch = qg.solve_batch(DI, jax.random.split(jax.random.key(2), 8), config)
    excess, optimal = np.asarray(batch.window_excess), np.asarray(batch.window_optimal)
    np.testing.assert_array_equal(excess == 0, optimal)
    assert np.all(excess >= 0)
    assert 0 < optimal.mean() < 1, optimal.mean()
    np.testing.assert_allclose(excess, np.asarray(batch.window_cost - batch.window_min), rtol=0, atol=0)
    from quantgraph.solver.results import excess_costs
    got = np.asarray(excess_costs(jnp.array([1.0, 2.0, jnp.inf, jnp.inf]), jnp.array([jnp.nan, 1.0, 1.0, jnp.inf])))
    np.testing.assert_array_equal(got, [np.nan, 1.0, np.inf, np.inf])


def test_solve_batch_with_a_plant_and_noise_equals_a_loop_of_solves():
    plant = qg.double_integrator(0.08)
    noise = dict(process_noise=1e-4 * np.eye(2), measurement_noise=4e-4 * np.eye(2))
    keys = jax.random.split(jax.random.key(9), 3)
    batch = qg.solve_batch(DI, keys, DI_CONFIG, "exhaustive", plant=plant, **noise)
    for i in range(3):
        single = qg.solve(DI, keys[i], DI_CONFIG, "exhaustive", plant=plant, **noise)
        for field in single._fields:
            for w, g in zip(jax.tree.leaves(getattr(single, field)), jax.tree.leaves(getattr(batch, field))):
                np.testing.assert_array_equal(np.asarray(g)[i], np.asarray(w), err_msg=f"{field} of {i}")


def test_the_host_loop_applies_the_plant_and_the_same_noise():
    """``search="miqp"`` (exact, deterministic): the same true states and window states as the
    compiled exhaustive loop under the same plant and noise, and each step the plant's plus its draw."""
    pytest.importorskip("pyscipopt")
    plant, noise = qg.double_integrator(0.12), dict(process_noise=1e-4 * np.eye(2), measurement_noise=1e-4 * np.eye(2))
    key = jax.random.key(4)
    host = qg.solve(DI, key, DI_CONFIG, search="miqp", plant=plant, **noise)
    compiled = qg.solve(DI, key, DI_CONFIG, search="exhaustive", plant=plant, **noise)
    np.testing.assert_array_equal(np.asarray(host.us), np.asarray(compiled.us))
    np.testing.assert_allclose(np.asarray(host.xs), np.asarray(compiled.xs), rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.asarray(host.window_states), np.asarray(compiled.window_states), rtol=0, atol=1e-14)
    assert np.all(np.asarray(host.window_excess) == 0)


def test_gradients_pass_through_a_noisy_soft_closed_loop():
    from quantgraph.solver.receding import solve_traced
    noise = check_noise("measurement_noise", 1e-3 * np.eye(2), 2)

    @jax.jit
    def cost(x0):
        return solve_traced(DI.with_initial_state(x0), jax.random.key(0), DI_CONFIG, "soft", True, 1.0,
                            measurement_noise=noise).cost

    grad = jax.jit(jax.grad(cost))(jnp.zeros(2))
    assert np.all(np.isfinite(np.asarray(grad))) and np.any(np.asarray(grad) != 0)
    step = 1e-6
    numeric = (cost(jnp.array([step, 0.0])) - cost(jnp.array([-step, 0.0]))) / (2 * step)
    assert float(grad[0]) == pytest.approx(float(numeric), rel=1e-4)


@pytest.mark.parametrize("kwargs, match", [
    (dict(plant=qg.cart_pole()), r"n_states = 2, n_inputs = 1.*n_states = 4, n_inputs = 1"),
    (dict(process_noise=np.eye(3)), r"process_noise must be a covariance matrix of shape \(2, 2\).*\(3, 3\)"),
    (dict(measurement_noise=np.array([[1.0, 0.5], [0.4, 1.0]])), r"measurement_noise must be a symmetric"),
    (dict(process_noise=np.array([[1.0, 2.0], [2.0, 1.0]])), r"smallest eigenvalue is -1 < 0"),
    (dict(process_noise=np.diag([1.0, -0.1])), r"process_noise\[1, 1\] = -0.1 is a variance and cannot be negative"),
    (dict(process_noise=np.array([[np.nan, 0], [0, 1.0]])), r"process_noise must be finite"),
    (dict(measurement_noise=lambda key, t: jnp.zeros(3)),
     r"measurement_noise: the noise function.*shape \(2,\).*\(3,\)"),
    (dict(process_noise=lambda key: jnp.zeros(2)), r"process_noise: calling the noise function as function\(key, t\)"),
])
def test_bad_plants_and_noises_are_refused_naming_the_argument(kwargs, match):
    for solver in (qg.solve, qg.solve_batch):
        keys = jax.random.key(0) if solver is qg.solve else jax.random.split(jax.random.key(0), 2)
        with pytest.raises((ValueError, TypeError), match=match):
            solver(DI, keys, DI_CONFIG, **kwargs)


def test_a_noise_is_a_noise_object_or_checked_once():
    given = check_noise("process_noise", np.eye(2), 2)
    assert isinstance(given, Noise) and check_noise("process_noise", given, 2) is given
    assert check_noise("process_noise", None, 2) is None
