"""search.retiring: batch-level guards and a while loop whose batched form keeps finished members."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from quantgraph.search.retiring import batch_any, where_any, while_running


class Countdown(NamedTuple):
    left: jax.Array
    total: jax.Array
    trail: jax.Array   # one entry written per step, padding beyond
    done: jax.Array


def countdown_step(weights, s):
    """A step that leaves a finished state unchanged, as ``while_running`` asks."""
    live = ~s.done
    left = jnp.where(live, s.left - 1, s.left)
    at = jnp.where(live, weights.shape[0] - s.left, weights.shape[0])  # out of range once finished: dropped
    return Countdown(left, jnp.where(live, s.total + weights[at % weights.shape[0]] * s.left, s.total),
                     s.trail.at[at].set(s.total), left <= 0)


def start(n):
    return Countdown(jnp.asarray(n), jnp.float64(0.0), jnp.full(8, -1.0), jnp.asarray(n) <= 0)


def test_batch_any_is_one_flag_for_the_batch():
    flags = jnp.array([[False, False], [False, True], [False, False]])
    assert not bool(batch_any(flags[0])) and bool(batch_any(flags[1]))
    assert jax.vmap(batch_any)(flags).tolist() == [True, True, True]  # every member sees the batch's flag
    assert jax.vmap(batch_any)(jnp.zeros((3, 2), bool)).tolist() == [False, False, False]


def test_where_any_gives_each_member_its_own_value_and_skips_unneeded_work():
    calls = []

    def value(x):
        jax.debug.callback(lambda: calls.append(1))
        return 10 * x

    pick = jax.jit(jax.vmap(lambda flag, x: where_any(flag, lambda: value(x), x)))
    xs = jnp.arange(4.0)
    np.testing.assert_array_equal(pick(jnp.array([True, False, True, False]), xs), [0.0, 1.0, 20.0, 3.0])
    jax.effects_barrier()
    assert len(calls) > 0
    calls.clear()
    np.testing.assert_array_equal(pick(jnp.zeros(4, bool), xs), xs)
    jax.effects_barrier()
    assert calls == []  # no member needed it: the branch never ran


@pytest.mark.parametrize("weights_batched", [False, True])
def test_while_running_batched_equals_each_member_alone(weights_batched):
    counts = jnp.array([0, 3, 1, 7, 5])
    weights = jnp.arange(1.0, 9.0)
    batch_weights = jnp.stack([weights * (i + 1) for i in range(counts.shape[0])])
    loop = lambda w, n: while_running(countdown_step, start(n), w)
    if weights_batched:
        batched = jax.jit(jax.vmap(loop))(batch_weights, counts)
    else:
        batched = jax.jit(jax.vmap(loop, in_axes=(None, 0)))(weights, counts)
    for i, n in enumerate(counts):
        alone = jax.jit(loop)(batch_weights[i] if weights_batched else weights, n)
        for got, want in zip(batched, alone):
            np.testing.assert_array_equal(np.asarray(got)[i], np.asarray(want))
    assert np.asarray(batched.left).tolist() == [0, 0, 0, 0, 0]


def test_while_running_nests_under_two_vmaps():
    counts = jnp.array([[1, 4], [6, 0], [2, 2]])
    weights = jnp.arange(1.0, 9.0)
    loop = lambda n: while_running(countdown_step, start(n), weights)
    batched = jax.jit(jax.vmap(jax.vmap(loop)))(counts)
    for i in range(3):
        for j in range(2):
            alone = loop(counts[i, j])
            for got, want in zip(batched, alone):
                np.testing.assert_array_equal(np.asarray(got)[i, j], np.asarray(want))
