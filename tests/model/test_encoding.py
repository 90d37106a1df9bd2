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
