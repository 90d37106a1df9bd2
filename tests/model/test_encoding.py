import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from conftest import numpy_controls


@pytest.mark.parametrize("bits,n_u,steps", [(1, 1, 1), (3, 2, 2), (6, 1, 2), (2, 2, 3)])
def test_controls_from_index_matches_bitwise_decoding(bits, n_u, steps):
    u_min, u_max = np.array([-5.0, -1.0])[:n_u], np.array([5.0, 3.0])[:n_u]
    grid = qg.ControlGrid(tuple(u_min), tuple(u_max), bits)
    n = grid.window_bits(steps)
    idx = np.arange(2**n)
    got = np.stack([np.asarray(grid.controls_from_index(s, steps)) for s in idx[:: max(1, 2**n // 64)]])
    want = numpy_controls(idx[:: max(1, 2**n // 64)], bits, n_u, steps, u_min, u_max)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


def test_grid_endpoints_and_levels_roundtrip():
    grid = qg.ControlGrid(-5.0, 5.0, 6)
    assert grid.levels == 64
    np.testing.assert_allclose(grid.controls_from_levels(jnp.array([0, 63])), [-5.0, 5.0])
    levels = jnp.array([[3], [60]])
    s = grid.index_from_levels(levels)
    assert int(s) == 3 + (60 << 6)
    np.testing.assert_array_equal(grid.levels_from_index(s, 2), levels)


def test_encoding_matrix_is_the_affine_decoding():
    grid = qg.ControlGrid((-1.0, 0.0), (2.0, 4.0), 3)
    offset, E = grid.encoding_matrix(2)
    for s in [0, 5, 777, 2**12 - 1]:
        b = np.asarray(qg.bits_from_index(s, 12), float)
        np.testing.assert_allclose(offset + E @ b, np.asarray(grid.controls_from_index(s, 2)).ravel())


def test_bits_index_roundtrip():
    s = jnp.arange(1024)
    b = qg.bits_from_index(s, 10)
    np.testing.assert_array_equal(qg.index_from_bits(b), s)
    assert int(b[6, 1]) == 1 and int(b[6, 2]) == 1 and int(b[6, 0]) == 0


@pytest.mark.parametrize("kwargs,match", [
    (dict(u_min=-1.0, u_max=1.0, bits=0), "bits must be >= 1"),
    (dict(u_min=-1.0, u_max=1.0, bits=2.5), "bits must be an integer"),
    (dict(u_min=1.0, u_max=1.0, bits=2), "u_min must be < u_max"),
    (dict(u_min=(0.0, 2.0), u_max=(1.0, 1.0), bits=2), "input 1"),
    (dict(u_min=float("nan"), u_max=1.0, bits=2), "u_min must be finite"),
    (dict(u_min=(0.0, 0.0, 0.0), u_max=(1.0, 1.0), bits=2), "same length"),
])
def test_grid_bad_input(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        qg.ControlGrid(**kwargs)


def test_grid_broadcast_mismatch():
    with pytest.raises(ValueError, match="bounds for 2 inputs"):
        qg.ControlGrid((0.0, 0.0), (1.0, 1.0), 2).broadcast(3)


# ------------------------------------------------- the bounds as differentiable leaves
def _central_difference(f, value, h=1e-6):
    """``(f(v + h e_i) − f(v − h e_i)) / 2h`` for every entry ``i`` of ``value``."""
    value = np.asarray(value, dtype=np.float64)
    out = np.zeros(value.shape)
    for idx in np.ndindex(value.shape):
        step = np.zeros(value.shape)
        step[idx] = h
        out[idx] = (float(f(jnp.asarray(value + step))) - float(f(jnp.asarray(value - step)))) / (2 * h)
    return out


def test_grid_is_a_pytree_with_the_bounds_as_leaves_and_bits_static():
    grid = qg.ControlGrid((-1.0, 0.5), (2.0, 4.0), 3)
    leaves, treedef = jax.tree_util.tree_flatten(grid)
    assert len(leaves) == 2 and all(leaf.dtype == jnp.float64 and leaf.shape == (2,) for leaf in leaves)
    rebuilt = jax.tree_util.tree_unflatten(treedef, leaves)
    assert rebuilt.bits == 3 and rebuilt.n_inputs == 2
    assert treedef != jax.tree_util.tree_structure(qg.ControlGrid((-1.0, 0.5), (2.0, 4.0), 4))
    scalar = qg.ControlGrid(-5.0, 5.0, 2)  # a scalar is stored as (1,) and broadcast on demand
    assert scalar.u_min.shape == (1,) and scalar.n_inputs == 1
    wide = scalar.broadcast(3)
    np.testing.assert_array_equal(wide.u_min, [-5.0] * 3)
    np.testing.assert_array_equal(wide.u_max, [5.0] * 3)
    assert wide.window_bits(2) == 12


@pytest.mark.parametrize("u_min,u_max", [((-1.3, 0.2), (2.7, 4.4)), (-5.0, 5.0)],
                         ids=["per-input bounds", "scalar bounds"])
def test_controls_are_differentiable_in_the_bounds(u_min, u_max):
    """``d/du_min Σ_s u(s)`` and ``d/du_max`` by ``jax.grad`` match central differences
    (h = 1e-6, rtol 1e-6); the controls are affine in the bounds, so
    ``∂u_i/∂u_min,i = 1 − level/(2^M − 1)`` and ``∂u_i/∂u_max,i = level/(2^M − 1)``."""
    bits, steps, n_u = 3, 2, 2
    index = jnp.array([0, 5, 37, 1000, 4095])

    def total(lo, hi):
        grid = qg.ControlGrid(lo, hi, bits).broadcast(n_u)
        return jnp.sum(jax.vmap(lambda s: grid.controls_from_index(s, steps))(index))

    lo, hi = jnp.asarray(u_min), jnp.asarray(u_max)
    total = jax.jit(total)
    d_lo, d_hi = jax.grad(total, argnums=(0, 1))(lo, hi)
    np.testing.assert_allclose(d_lo, _central_difference(lambda v: total(v, hi), lo), rtol=1e-6)
    np.testing.assert_allclose(d_hi, _central_difference(lambda v: total(lo, v), hi), rtol=1e-6)
    levels = np.asarray(qg.ControlGrid(u_min, u_max, bits).broadcast(n_u).levels_from_index(index, steps))
    fraction = levels / (2**bits - 1)
    exact_hi = fraction.sum(axis=(0, 1)) if lo.ndim else fraction.sum()
    np.testing.assert_allclose(d_hi, exact_hi, rtol=1e-12)
    np.testing.assert_allclose(d_lo, levels.size / (lo.size or 1) - exact_hi, rtol=1e-12)


def test_a_grid_built_from_traced_bounds_decodes_like_one_built_outside():
    """Bit for bit: built under ``jit`` (or ``vmap``) from traced bounds, or built eagerly and
    passed in (or used eagerly), the grid gives the same controls, levels and encoding."""
    lo, hi = jnp.array([-1.3, 0.2]), jnp.array([2.7, 4.4])
    index = jnp.arange(0, 2**16, 997)

    def decode(grid):
        controls = jax.vmap(lambda s: grid.controls_from_index(s, 2))(index)
        return (controls, grid.nearest_levels(controls + 0.01)) + grid.encoding_matrix(2)

    def build_and_decode(lo, hi):
        return decode(qg.ControlGrid(lo, hi, 4))

    outside = qg.ControlGrid(lo, hi, 4)
    for got, want in [(jax.jit(build_and_decode)(lo, hi), jax.jit(decode)(outside)),
                      (jax.vmap(build_and_decode)(lo[None], hi[None]), decode(outside))]:
        for g, w in zip(got, want):
            np.testing.assert_array_equal(np.asarray(g).reshape(w.shape), w)


@pytest.mark.parametrize("bits", [2, 5, 11])
def test_compiled_steps_and_controls_equal_those_of_numpy_computed_steps(bits):
    """``Δ`` is divided once, as numpy divides, also under ``jit`` (where XLA would otherwise
    multiply by a rounded ``1/(2^M − 1)``): for 256 random boxes, the compiled ``Δ`` equals
    numpy's and the compiled controls equal those computed from numpy's ``Δ``."""
    rng = np.random.default_rng(bits)
    lo, hi = np.sort(rng.normal(size=(2, 256, 2)) * 10.0 ** rng.integers(-3, 4, size=(1, 256, 1)), axis=0)
    levels = jnp.asarray(rng.integers(0, 2**bits, size=(16, 2)))
    numpy_step = (hi - lo) / (2**bits - 1)

    @jax.jit
    def compiled(lo, hi):
        grids = jax.vmap(lambda a, b: qg.ControlGrid(a, b, bits))(lo, hi)
        return grids.step_size, jax.vmap(lambda grid: grid.controls_from_levels(levels))(grids)

    step, controls = compiled(lo, hi)
    np.testing.assert_array_equal(step, numpy_step)
    from_numpy_step = jax.jit(jax.vmap(lambda a, d: a + d * levels))(lo, numpy_step)
    np.testing.assert_array_equal(controls, from_numpy_step)


def test_traced_bounds_skip_the_value_checks_but_not_the_shape_checks():
    # values are only known at run time (no error, no host read-back) ...
    assert jax.jit(lambda lo: qg.ControlGrid(lo, 1.0, 2).u_min)(jnp.array([2.0])).shape == (1,)
    # ... while lengths are static, so a mismatch is refused while tracing
    with pytest.raises(ValueError, match="same length"):
        jax.jit(lambda lo: qg.ControlGrid(lo, jnp.ones(2), 2))(jnp.zeros(3))
    with pytest.raises(ValueError, match="u_min must be a scalar or a 1-D"):
        jax.jit(lambda lo: qg.ControlGrid(lo, 1.0, 2))(jnp.zeros((2, 2)))
    with pytest.raises(ValueError, match="u_min must be < u_max"):  # concrete again: checked
        qg.ControlGrid(jnp.array([2.0]), 1.0, 2)
    with pytest.raises(TypeError, match="u_min must be real"):
        jax.jit(lambda lo: qg.ControlGrid(lo, 1.0, 2))(jnp.zeros(2, jnp.complex64))
    # a sequence mixing numbers and tracers is a traced bound: ∂u_0/∂u_min,0 = 1 − level/(2^M − 1)
    slope = jax.grad(lambda a: qg.ControlGrid((a, -1.0), (1.0, 2.0), 3).controls_from_levels(jnp.array([2, 3]))[0])
    assert float(slope(0.5)) == pytest.approx(1 - 2 / 7, rel=1e-15)


def test_jit_on_a_grid_compiles_once_for_any_bounds_and_again_for_other_bits():
    traces = []

    @jax.jit
    def first_controls(grid):
        traces.append(grid.bits)
        return grid.controls_from_index(jnp.int64(5), 1)

    for lo, hi in [(-1.0, 1.0), (-3.0, 2.0), (0.0, 7.5)]:
        np.testing.assert_allclose(first_controls(qg.ControlGrid(lo, hi, 3)), [[lo + 5 * (hi - lo) / 7]])
    assert traces == [3]
    first_controls(qg.ControlGrid(-1.0, 1.0, 4))
    assert traces == [3, 4]


def test_grids_compare_and_hash_by_value_and_refuse_it_when_traced():
    a, b = qg.ControlGrid(-1.0, 1.0, 3), qg.ControlGrid(np.array([-1.0]), [1.0], 3)
    assert a == b and hash(a) == hash(b) and len({a: 1, b: 2}) == 1
    assert a != qg.ControlGrid(-1.0, 1.0, 4) and a != qg.ControlGrid(-2.0, 1.0, 3)
    f = jax.jit(lambda grid, x: x * grid.bits, static_argnums=0)
    f(qg.ControlGrid(-1.0, 1.0, 3), 1.0)
    f(qg.ControlGrid(-1.0, 1.0, 3), 1.0)
    assert f._cache_size() == 1  # an equal grid reuses the compiled code

    def traced(lo):
        with pytest.raises(TypeError, match="traced bounds"):
            hash(qg.ControlGrid(lo, 1.0, 3))
        return lo

    jax.jit(traced)(-1.0)


def test_index_from_levels_takes_a_plain_list_without_a_jax_deprecation():
    """``jnp.size`` of a Python list warns (JAX will make it an error); a list of levels is a normal input."""
    import warnings

    grid = qg.ControlGrid(-1.0, 1.0, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        assert int(grid.index_from_levels([[3], [1]])) == 3 + (1 << 2)
