"""Window QUBOs against rollouts and an independent numpy brute force."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.interop import parse_lp
from quantgraph.window.qubo import window_qubo_traced, all_costs_traced
from quantgraph.window.rollout import window_costs_traced
from quantgraph.window.spec import Window
from conftest import numpy_window_costs, random_spd

PER_SHAPE = 16         # problems stacked and vmapped per shape (a compilation each shape)
N_SHAPES = 13          # 13 * 16 = 208 random LTI problems


def _shapes(rng):
    """Random (n_x, n_u, M, N_c, T, staged) with at most 12 window bits."""
    out = []
    while len(out) < N_SHAPES:
        n_x, n_u, M, n_c = rng.integers(1, 5), rng.integers(1, 3), rng.integers(1, 7), rng.integers(1, 4)
        if M * n_u * n_c > 12:
            continue
        T = int(n_c + rng.integers(0, 4))
        out.append((int(n_x), int(n_u), int(M), int(n_c), T, bool(rng.integers(0, 2))))
    return out


def _random_problem(rng, n_x, n_u, M, n_c, T, staged, grid):
    A = rng.normal(size=(n_x, n_x)) / np.sqrt(n_x)
    B = rng.normal(size=(n_x, n_u))
    if staged:
        Qs = np.stack([random_spd(rng, n_x) for _ in range(T)])
        Rs = np.stack([random_spd(rng, n_u, 0.1) for _ in range(T)])
        xrefs = rng.normal(size=(T + 1, n_x))
        urefs = rng.normal(size=(T, n_u))
        cost = qg.QuadraticCost(Qs, Rs, random_spd(rng, n_x, 10.0), xrefs, urefs)
    else:
        Q, R = random_spd(rng, n_x), random_spd(rng, n_u, 0.1)
        xr, ur = rng.normal(size=n_x), rng.normal(size=n_u)
        Qs, Rs = np.stack([Q] * T), np.stack([R] * T)
        xrefs, urefs = np.stack([xr] * (T + 1)), np.stack([ur] * T)
        cost = qg.QuadraticCost(Q, R, random_spd(rng, n_x, 10.0), xr, ur)
    P = np.asarray(cost.P)
    x = rng.normal(size=n_x)
    problem = qg.TrajectoryProblem(qg.LinearSystem(A, B), cost, grid, T, x)
    return problem, (A, B, Qs, Rs, P, xrefs, urefs, x)


@functools.partial(jax.jit, static_argnums=(2,))
def _both_paths(stacked, t, n_c):
    """Every string's window cost by the QUBO and by rollouts, for a stack of problems (``t`` traced)."""
    def one(p):
        return all_costs_traced(window_qubo_traced(p, p.x0, t, n_c)), window_costs_traced(p, p.x0, t, n_c)

    return jax.vmap(one)(stacked)


def test_window_qubo_equals_rollouts_and_numpy_brute_force(rng):
    checked = 0
    for n_x, n_u, M, n_c, T, staged in _shapes(rng):
        grid = qg.ControlGrid(tuple(-1.0 - rng.random(n_u)), tuple(1.0 + rng.random(n_u)), M)
        made = [_random_problem(rng, n_x, n_u, M, n_c, T, staged, grid) for _ in range(PER_SHAPE)]
        stacked = jax.tree.map(lambda *leaves: jnp.stack(leaves), *[p for p, _ in made])
        for t in range(T - n_c + 1):
            from_qubo, from_rollout = _both_paths(stacked, t, n_c)
            for i, (_, arrays) in enumerate(made):
                A, B, Qs, Rs, P, xrefs, urefs, x = arrays
                truth = numpy_window_costs(A, B, Qs, Rs, P, xrefs, urefs, x, t, T, n_c, M,
                                           np.array(grid.u_min), np.array(grid.u_max))
                scale = np.abs(truth).max()
                np.testing.assert_allclose(from_qubo[i], truth, rtol=1e-9, atol=1e-9 * scale)
                np.testing.assert_allclose(from_rollout[i], truth, rtol=1e-9, atol=1e-9 * scale)
        checked += PER_SHAPE
    assert checked >= 200


def test_public_window_functions_agree_on_paper_double_integrator():
    problem = qg.double_integrator_problem()
    x = jnp.array([0.3, 1.2])
    for t in (0, 5, 10):
        a = qg.all_costs(qg.window_qubo(problem, x, t, 2))
        b = qg.window_costs(problem, x, t, 2)
        np.testing.assert_allclose(a, b, rtol=1e-9)


def test_state_bounds_give_inf_and_match_numpy(rng):
    A, B = np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.005], [0.1]])
    cost = qg.QuadraticCost(np.eye(2), 0.1, np.eye(2))
    bounds = (np.array([-np.inf, -0.3]), np.array([np.inf, 0.3]))
    problem = qg.TrajectoryProblem(qg.LinearSystem(A, B), cost, qg.ControlGrid(-5, 5, 3), 4,
                                   np.zeros(2), state_bounds=bounds)
    got = qg.window_costs(problem, problem.x0, 1, 2)
    T = 4
    truth = numpy_window_costs(A, B, np.stack([np.eye(2)] * T), np.stack([[[0.1]]] * T), np.eye(2),
                               np.zeros((T + 1, 2)), np.zeros((T, 1)), np.zeros(2), 1, T, 2, 3,
                               np.array([-5.0]), np.array([5.0]), bounds)
    assert np.isinf(truth).any() and np.isfinite(truth).any()
    np.testing.assert_array_equal(np.isinf(got), np.isinf(truth))
    np.testing.assert_allclose(got[np.isfinite(truth)], truth[np.isfinite(truth)], rtol=1e-12)
    with pytest.raises(ValueError, match="state_bounds"):
        qg.window_qubo(problem, problem.x0, 0, 2)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 10, 13])
def test_all_costs_equals_string_by_string_evaluation(rng, n):
    Q, q, c = rng.normal(size=(n, n)), rng.normal(size=n), rng.normal()
    got = np.asarray(qg.all_costs(qg.make_qubo(Q, q, c)))
    want = np.empty(2**n)
    for s in range(2**n):
        b = np.array([(s >> j) & 1 for j in range(n)], float)
        want[s] = b @ Q @ b + q @ b + c
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    bits = qg.bits_from_index(jnp.arange(2**n), n)
    np.testing.assert_allclose(qg.evaluate(qg.make_qubo(Q, q, c), bits), want, rtol=1e-12, atol=1e-12)


def test_all_costs_float32_option(rng):
    Q, q = rng.normal(size=(8, 8)), rng.normal(size=8)
    lo = qg.all_costs(qg.make_qubo(Q, q, 0.0), dtype=jnp.float32)
    hi = qg.all_costs(qg.make_qubo(Q, q, 0.0))
    assert lo.dtype == jnp.float32 and hi.dtype == jnp.float64
    np.testing.assert_allclose(lo, hi, rtol=1e-5, atol=1e-5)


def test_window_qubo_is_symmetric_with_zero_diagonal():
    problem = qg.double_integrator_problem(bits=3)
    qubo = qg.window_qubo(problem, problem.x0, 0, 2)
    np.testing.assert_allclose(qubo.Q, qubo.Q.T)
    np.testing.assert_array_equal(np.diag(qubo.Q), 0.0)


# ---------------------------------------------------------------- bad input
def _lti(**overrides):
    kw = dict(system=qg.double_integrator(0.1), cost=qg.QuadraticCost(np.eye(2), 0.1, np.eye(2)),
              grid=qg.ControlGrid(-1.0, 1.0, 2), horizon=5, x0=np.zeros(2))
    kw.update(overrides)
    return qg.TrajectoryProblem(**kw)


@pytest.mark.parametrize("build,match", [
    (lambda: qg.LinearSystem([[np.nan, 0], [0, 1]], [[0], [1]]), "A must be finite"),
    (lambda: qg.LinearSystem([[1, 0], [0, 1]], [[np.inf], [1]]), "B must be finite"),
    (lambda: qg.LinearSystem([[1, 0, 0], [0, 1, 0]], [[0], [1]]), "A must be square"),
    (lambda: qg.LinearSystem(np.eye(2), np.ones((3, 1))), "B must have shape"),
    (lambda: qg.QuadraticCost(np.full((2, 2), np.nan), 0.1), "Q must be finite"),
    (lambda: qg.QuadraticCost(np.eye(2), 0.1, np.eye(3)), "P must have shape"),
    (lambda: _lti(x0=np.zeros(3)), "x0 must have shape"),
    (lambda: _lti(x0=[0.0, np.nan]), "x0 must be finite"),
    (lambda: _lti(horizon=0), "horizon must be >= 1"),
    (lambda: _lti(cost=qg.QuadraticCost(np.eye(3), 0.1)), "cost.Q"),
    (lambda: _lti(cost=qg.QuadraticCost(np.stack([np.eye(2)] * 4), 0.1)), "horizon 5 needs 5"),
    (lambda: _lti(state_bounds=([-1, -1], [1, 1]), x0=[2.0, 0.0]), "outside state_bounds"),
    (lambda: qg.window_qubo(_lti(), np.zeros(2), 0, 0), "control_horizon must be >= 1"),
    (lambda: qg.window_qubo(_lti(), np.zeros(2), 0, 6), "control_horizon must be >= 1 and <= 5"),
    (lambda: qg.window_costs(_lti(), np.zeros(2), 4, 2), r"t must be in \[0, T - control_horizon\]"),
    (lambda: qg.window_costs(_lti(), np.zeros(3), 0, 2), "x must have shape"),
    (lambda: qg.window_qubo(_lti(system=qg.cart_pole(), cost=qg.QuadraticCost(np.eye(4), 0.1),
                                 x0=np.zeros(4)), np.zeros(4), 0, 1), "LinearSystem"),
    (lambda: qg.make_qubo(np.eye(2), np.ones(3)), "Q must have shape"),
    (lambda: qg.make_qubo(np.eye(2), [1.0, np.nan]), "q must be finite"),
])
def test_bad_input_raises_with_the_argument_named(build, match):
    with pytest.raises((ValueError, TypeError), match=match):
        build()


def test_window_too_large_for_memory_is_refused_before_allocating(monkeypatch):
    problem = _lti(grid=qg.ControlGrid(-1.0, 1.0, 20))
    with pytest.raises(ValueError, match=r"2\*\*40 strings and needs 8.19e\+03 GiB"):
        qg.window_costs(problem, np.zeros(2), 0, 2)
    monkeypatch.setenv("QUANTGRAPH_MAX_BYTES", str(2**20))
    with pytest.raises(ValueError, match="at most 17 bits fit"):
        qg.all_costs(qg.make_qubo(np.zeros((18, 18)), np.zeros(18)))


@pytest.mark.parametrize("H", [2, 3, 5])
def test_prediction_horizon_truncates_the_window_in_both_paths(rng, H):
    T = 6
    problem, arrays = _random_problem(rng, 2, 1, 3, 2, T, True, qg.ControlGrid(-1.0, 1.0, 3))
    A, B, Qs, Rs, P, xrefs, urefs, x = arrays
    for t in range(T - 1):
        end = min(t + H, T)
        refs = xrefs.copy()
        refs[end] = xrefs[T]  # stages k < end use x_ref[k]; the terminal cost uses x_ref[T]
        truth = numpy_window_costs(A, B, Qs, Rs, P, refs, urefs, x, t, end, 2, 3,
                                   np.array([-1.0]), np.array([1.0]))
        from_qubo = all_costs_traced(window_qubo_traced(problem, jnp.asarray(x), t, Window(2, H)))
        from_rollout = window_costs_traced(problem, jnp.asarray(x), t, Window(2, H))
        np.testing.assert_allclose(from_qubo, truth, rtol=1e-9)
        np.testing.assert_allclose(from_rollout, truth, rtol=1e-9)


def test_float32_costs_stay_within_their_error_bound_and_warn_when_it_can_reorder(rng):
    """``float32_error_bound`` bounds the float32 kernel's error (checked on random QUBOs and
    double-integrator windows with the paper's 1e8 terminal weight); the warning fires exactly
    when the two cheapest strings lie within twice the bound, and never for float64."""
    import warnings

    from quantgraph.window.qubo import float32_error_bound

    problem = qg.double_integrator_problem()
    windows = [qg.window_qubo(problem, x, t, 2) for t, x in ((0, problem.x0), (9, np.array([0.98, 0.05])))]
    for n in (3, 8, 12):
        Q = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-3, 3)
        windows.append(qg.make_qubo((Q + Q.T) / 2, rng.normal(size=n) * 100, rng.normal() * 1e4))
    for qubo in windows:
        exact = np.asarray(qg.all_costs(qubo))
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            single = np.asarray(qg.all_costs(qubo, dtype="float32"), dtype=np.float64)
            qg.all_costs(qubo)
        bound = float32_error_bound(qubo)
        assert np.max(np.abs(single - exact)) <= bound
        lowest = np.sort(single)[:2]
        assert len(caught) == int(not lowest[1] - lowest[0] > 2 * bound)
        if caught:
            assert issubclass(caught[0].category, RuntimeWarning) and "float32" in str(caught[0].message)
    assert any(np.sort(np.asarray(qg.all_costs(w)))[1] - np.min(qg.all_costs(w)) < 2 * float32_error_bound(w)
               for w in windows[:2])  # the paper's last window is a case that warns
    with pytest.warns(RuntimeWarning, match="float32"):  # strings 00 and 10 tie at the minimum 0
        qg.all_costs(qg.make_qubo(np.zeros((2, 2)), np.array([1.0, 0.0]), 0.0), dtype="float32")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 01 and 10 tie at 1, but the minimum 00 stands alone
        qg.all_costs(qg.make_qubo(np.zeros((2, 2)), np.array([1.0, 1.0]), 0.0), dtype="float32")


# ------------------------------------------------- the grid's bounds as differentiable leaves
BOUNDS = (jnp.array([-1.5, -0.5]), jnp.array([1.0, 2.5]))
BOUNDED_INDEX = 173   # a fixed string of the 8-bit window (M = 2, n_u = 2, N_c = 2)


def _bounded_problem(u_min, u_max, bits=2):
    """A fixed LTI problem (n_x = 3, n_u = 2, T = 5) on the grid ``[u_min, u_max]``."""
    rng = np.random.default_rng(11)
    A, B = np.eye(3) + 0.1 * rng.normal(size=(3, 3)), rng.normal(size=(3, 2))
    cost = qg.QuadraticCost(random_spd(rng, 3), random_spd(rng, 2, 0.1), random_spd(rng, 3, 10.0),
                            rng.normal(size=3), rng.normal(size=2))
    return qg.TrajectoryProblem(qg.LinearSystem(A, B), cost, qg.ControlGrid(u_min, u_max, bits), 5,
                                rng.normal(size=3))


def _bounded_window_cost(u_min, u_max, via):
    """One string's cost of the window at ``t = 1`` (``N_c = 2``) through a public path."""
    problem = _bounded_problem(u_min, u_max)
    x = problem.x0
    if via == "window_qubo/all_costs":
        return qg.all_costs(qg.window_qubo(problem, x, 1, 2))[BOUNDED_INDEX]
    if via == "window_costs":
        return qg.window_costs(problem, x, 1, 2)[BOUNDED_INDEX]
    return qg.plan_cost(problem, x, 1, problem.grid.controls_from_index(BOUNDED_INDEX, 2))


@pytest.mark.parametrize("via", ["window_qubo/all_costs", "window_costs", "plan_cost"])
def test_window_costs_are_differentiable_in_the_grid_bounds(via):
    """``∂J/∂u_min`` and ``∂J/∂u_max`` of one string's window cost by ``jax.grad`` match
    central differences (h = 1e-6; J is quadratic in the bounds, so only rounding,
    ~1e-10 relative here, separates them: rtol 1e-6, atol 1e-6·max|∂J|)."""
    lo, hi = BOUNDS
    d_lo, d_hi = jax.grad(lambda a, b: _bounded_window_cost(a, b, via), argnums=(0, 1))(lo, hi)
    h = 1e-6
    for grad, wrt in ((d_lo, 0), (d_hi, 1)):
        fd = np.zeros(2)
        for i in range(2):
            e = jnp.zeros(2).at[i].set(h)
            plus = [lo, hi]
            minus = [lo, hi]
            plus[wrt], minus[wrt] = plus[wrt] + e, minus[wrt] - e
            fd[i] = (float(_bounded_window_cost(*plus, via)) - float(_bounded_window_cost(*minus, via))) / (2 * h)
        assert np.all(np.abs(fd) > 1e-3)  # the derivatives checked are not trivially zero
        np.testing.assert_allclose(grad, fd, rtol=1e-6, atol=1e-6 * np.abs(fd).max())


def test_the_qubo_and_rollout_gradients_in_the_bounds_agree():
    grads = [jax.grad(lambda a, b: _bounded_window_cost(a, b, via), argnums=(0, 1))(*BOUNDS)
             for via in ("window_qubo/all_costs", "window_costs", "plan_cost")]
    for other in grads[1:]:
        for g, w in zip(other, grads[0]):
            np.testing.assert_allclose(g, w, rtol=1e-9)


def test_a_problem_built_under_jit_from_traced_bounds_gives_the_same_window_costs():
    """Built inside ``jit`` from traced bounds (and re-gridded there by ``with_bits``), the
    problem gives the window costs of the same problem built outside (to 1e-13: the two
    compilations may fuse, and so round, the sums differently)."""
    lo, hi = BOUNDS

    @jax.jit
    def built_inside(lo, hi):
        problem = _bounded_problem(lo, hi)
        finer = problem.with_bits(3)
        return (all_costs_traced(window_qubo_traced(problem, problem.x0, 1, 2)),
                window_costs_traced(problem, problem.x0, 1, 2),
                window_costs_traced(finer, finer.x0, 1, 1), finer.grid.u_min, finer.grid.u_max)

    outside = _bounded_problem(lo, hi)
    finer = outside.with_bits(3)
    from_qubo, from_rollout, from_finer, finer_lo, finer_hi = built_inside(lo, hi)
    np.testing.assert_allclose(from_qubo, qg.all_costs(qg.window_qubo(outside, outside.x0, 1, 2)), rtol=1e-13)
    np.testing.assert_allclose(from_rollout, qg.window_costs(outside, outside.x0, 1, 2), rtol=1e-13)
    np.testing.assert_allclose(from_finer, qg.window_costs(finer, finer.x0, 1, 1), rtol=1e-13)
    assert from_finer.shape == (2**6,)
    np.testing.assert_array_equal(finer_lo, lo)
    np.testing.assert_array_equal(finer_hi, hi)


def test_jit_on_a_problem_does_not_recompile_when_only_the_bounds_change():
    """The bounds are leaves: new values reuse the compiled code (a Python side effect
    counts the traces); new bits (static) compile once more."""
    traces = []

    @jax.jit
    def cheapest(problem):
        traces.append(problem.grid.bits)
        return jnp.min(all_costs_traced(window_qubo_traced(problem, problem.x0, 1, 2)))

    boxes = [BOUNDS, (jnp.array([-3.0, -1.0]), jnp.array([0.5, 1.0])), (jnp.array([0.0, 0.0]), jnp.array([2.0, 4.0]))]
    minima = [float(cheapest(_bounded_problem(lo, hi))) for lo, hi in boxes]
    assert traces == [2]
    assert len(set(minima)) == 3  # the new bounds did reach the compiled code
    cheapest(_bounded_problem(*BOUNDS, bits=3))
    assert traces == [2, 3]

    from quantgraph.window import qubo as qubo_module, rollout as rollout_module
    qg.window_qubo(_bounded_problem(*BOUNDS), np.zeros(3), 1, 2)
    qg.window_costs(_bounded_problem(*BOUNDS), np.zeros(3), 1, 2)
    sizes = (qubo_module._window_qubo._cache_size(), rollout_module._window_costs._cache_size())
    for lo, hi in boxes[1:]:
        qg.window_qubo(_bounded_problem(lo, hi), np.zeros(3), 1, 2)
        qg.window_costs(_bounded_problem(lo, hi), np.zeros(3), 1, 2)
    assert (qubo_module._window_qubo._cache_size(), rollout_module._window_costs._cache_size()) == sizes


def test_all_costs_into_a_donated_buffer(rng):
    """``out=``: the same costs bit for bit, written into the donated buffer (consumed); a buffer
    of the wrong shape or dtype, a numpy array or a consumed one is refused."""
    Q = rng.normal(size=(10, 10))
    qubo = qg.make_qubo((Q + Q.T) / 2, rng.normal(size=10), 0.25)
    fresh = np.asarray(qg.all_costs(qubo))
    buffer = jnp.zeros(2**10)
    pointer = buffer.unsafe_buffer_pointer()
    costs = qg.all_costs(qubo, out=buffer)
    assert buffer.is_deleted() and costs.unsafe_buffer_pointer() == pointer
    np.testing.assert_array_equal(np.asarray(costs), fresh)
    again = qg.all_costs(qubo, out=costs)
    np.testing.assert_array_equal(np.asarray(again), fresh)
    for bad in (jnp.zeros(2**9), jnp.zeros(2**10, jnp.float32), np.zeros(2**10)):
        with pytest.raises(ValueError, match="out must be a JAX array of shape"):
            qg.all_costs(qubo, out=bad)
    with pytest.raises(ValueError, match="donated already"):
        qg.all_costs(qubo, out=buffer)
    with pytest.raises(ValueError, match="inside jit use all_costs_traced"):
        jax.jit(lambda b: qg.all_costs(qubo, out=b))(jnp.zeros(2**10))
    np.testing.assert_array_equal(np.asarray(qg.all_costs(qubo, "float32", out=jnp.zeros(2**10, jnp.float32))),
                                  np.asarray(qg.all_costs(qubo, "float32")))


@pytest.mark.parametrize("build, match", [
    (lambda: qg.make_qubo(np.zeros((1, 1)), [-1e-320]), r"q has a subnormal entry -1e-320 at index \(0,\)"),
    (lambda: qg.make_qubo([[0.0, 5e-324], [0.0, 0.0]], [1.0, 1.0]), r"Q has a subnormal entry 5e-324 at index \(0, 1\)"),
    (lambda: qg.make_qubo(np.zeros((1, 1)), [1.0], 1e-310), r"c has a subnormal entry 1e-310"),
    (lambda: parse_lp("Minimize\n obj: 1e-320 x + y\nBinary\n x y\nEnd"),
     r"the coefficient of x is 1e-320, subnormal"),
    (lambda: parse_lp("Minimize\n obj: x + [ 2e-320 x * y ] / 2\nBinary\n x y\nEnd"),
     r"the coefficient of x \* y is 1e-320, subnormal"),
    (lambda: qg.QuadraticCost(Q=np.diag([1.0, 1e-320]), R=1.0), r"Q has a subnormal entry 1e-320 at index \(1, 1\)"),
    (lambda: qg.LinearSystem(np.eye(2), [[1e-320], [1.0]]), r"B has a subnormal entry 1e-320"),
])
def test_subnormal_coefficients_are_refused_naming_the_argument(build, match):
    """XLA:CPU flushes subnormals to zero: before, a QUBO with q = -1e-320 on its one bit reported
    b = 0 as optimal (the flushed tie), and an LP's 1e-320 coefficient vanished from its QUBO."""
    with pytest.raises(ValueError, match=match):
        build()
    qubo = qg.make_qubo(np.zeros((1, 1)), [-2.0**-970])  # the smallest allowed coefficient stays, and orders them
    assert int(np.argmin(np.asarray(qg.all_costs(qubo)))) == 1
