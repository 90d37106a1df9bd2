"""The streaming kernel (window.stream) against brute-force evaluation and numpy counts."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import quantgraph as qg
from quantgraph.window import stream


count_rows = jax.jit(stream.count_rows)
count_rows_within = jax.jit(stream.count_rows_within)
row_costs = jax.jit(stream.row_costs)
costs_at = jax.jit(stream.costs_at)
stream_min = jax.jit(stream.stream_min)
stream_costs = jax.jit(stream.stream_costs)


def random_qubo(rng, n, integer):
    draw = (lambda *s: rng.integers(-4, 5, size=s).astype(float)) if integer else (lambda *s: rng.normal(size=s))
    Q = draw(n, n)
    return qg.make_qubo((Q + Q.T) / 2, draw(n), float(draw(1)[0]))


def brute_force(qubo):
    """``bᵀQb + qᵀb + c`` of every string, by numpy, string index = Σ b_j 2^j."""
    Q, q, c = (np.asarray(part) for part in qubo)
    n = q.size
    bits = (np.arange(2**n)[:, None] >> np.arange(n)) & 1
    return np.einsum("si,ij,sj->s", bits, Q, bits) + bits @ q + c


@pytest.mark.parametrize("n", [1, 2, 3, 7, 12, 17])
@pytest.mark.parametrize("integer", [False, True])
def test_stream_costs_counts_rows_and_min(rng, n, integer):
    qubo = random_qubo(rng, n, integer)
    tables = jax.jit(stream.stream_tables)(qubo)
    shape = tables.layout
    costs = np.asarray(stream_costs(tables))
    truth = brute_force(qubo)
    if integer:  # every partial sum exact: the same numbers as all_costs and as brute force
        np.testing.assert_array_equal(costs, truth)
        np.testing.assert_array_equal(costs, np.asarray(qg.all_costs(qubo)))
    else:
        np.testing.assert_allclose(costs, truth, rtol=0, atol=1e-12 * np.abs(truth).max())
        np.testing.assert_allclose(costs, np.asarray(qg.all_costs(qubo)), rtol=0, atol=1e-12 * np.abs(truth).max())
    # a string's cost is one number however it is computed: whole rows, single strings
    np.testing.assert_array_equal(np.asarray(row_costs(tables, jnp.arange(shape.n_rows))).reshape(-1), costs)
    picks = rng.integers(0, 2**n, size=64)
    np.testing.assert_array_equal(np.asarray(costs_at(tables, picks)), costs[picks])
    index, least = stream_min(tables)
    assert int(index) == int(np.argmin(costs)) and float(least) == costs.min()
    levels = np.unique(costs)
    taus = [-np.inf, np.inf, levels[0], levels[len(levels) // 2], levels[-1], np.median(costs) + 1e-9]
    for tau in taus:
        want = (costs < tau).reshape(shape.n_rows, shape.width).sum(axis=1)
        full = np.asarray(count_rows(tables, tau))
        np.testing.assert_array_equal(full, want)
        # restricted to the rows marked at a higher threshold, and to every row
        above = np.asarray(count_rows(tables, np.inf))
        np.testing.assert_array_equal(np.asarray(count_rows_within(tables, tau, jnp.asarray(above))), want)
        np.testing.assert_array_equal(np.asarray(count_rows_within(tables, tau, jnp.asarray(want))), want)


def test_layout_bounds_rows_and_memory():
    for n in range(1, 63):
        shape = stream.layout(n)
        assert shape.row_bits <= shape.n_lo and shape.n_rows * shape.width == 2**n
        assert shape.n_rows <= 2**stream.MAX_ROW_BITS or shape.row_bits == shape.n_lo
        assert shape.block_hi * 2**shape.n_lo <= max(2**stream.BLOCK_BITS, 2**shape.n_lo)
    # stated in engines.streaming's docstring
    assert stream.stream_bytes(32) < 0.3 * 2**30 and stream.stream_bytes(40) < 0.95 * 2**30
    assert stream.stream_bytes(44) < 8.6 * 2**30
    from quantgraph.search.chunked import CHUNK
    assert stream.DRAW_ROWS == CHUNK + 1   # the rows one chunk of rounds draws whole
