"""The unrolled Threefry-2x32 against Random123's known answers and jax.random's own."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.extend.random import threefry_2x32

from quantgraph.search.threefry import CounterWords, threefry2x32

# Random123's kat_vectors, threefry2x32 with 20 rounds: key, counter, output
KNOWN_ANSWERS = [((0x00000000, 0x00000000), (0x00000000, 0x00000000), (0x6B200159, 0x99BA4EFE)),
                 ((0xFFFFFFFF, 0xFFFFFFFF), (0xFFFFFFFF, 0xFFFFFFFF), (0x1CB996FC, 0xBB002BE7)),
                 ((0x13198A2E, 0x03707344), (0x243F6A88, 0x85A308D3), (0xC4923A9C, 0x483DF7A0))]


@pytest.mark.parametrize("key, counter, expected", KNOWN_ANSWERS)
def test_threefry_matches_random123(key, counter, expected):
    got = threefry2x32(jnp.asarray(key, jnp.uint32), jnp.uint32(counter[0]), jnp.uint32(counter[1]))
    assert tuple(int(v) for v in got) == expected


def test_threefry_matches_jax_random_and_jits():
    key = jnp.asarray([123, 4567], jnp.uint32)
    counters = jnp.arange(40, dtype=jnp.uint32) * jnp.uint32(2654435761)
    theirs = np.asarray(threefry_2x32(key, counters))  # the first half as x0, the second as x1
    mine = jax.jit(lambda k, a, b: threefry2x32(k, a, b))(key, counters[:20], counters[20:])
    np.testing.assert_array_equal(np.concatenate(mine), theirs)


def test_counter_words_are_per_step_distinct_and_uniform_bits():
    """Words of a step depend on the step and the column, not on how many are asked for; 64
    steps × 64 words have every bit set about half the time (binomial, 5 standard deviations)."""
    words = CounterWords.of(jax.random.key(3))
    np.testing.assert_array_equal(np.asarray(words.words(0, 65))[10:20], np.asarray(words.words(10, 10)))
    table = np.stack([np.asarray(words._replace(step=jnp.uint32(s)).words(0, 64)) for s in range(64)])
    assert np.unique(table).size == table.size
    assert not np.array_equal(np.asarray(words.words(0, 8)), np.asarray(words.next().words(0, 8)))
    bits = (table.ravel()[:, None] >> np.arange(64, dtype=np.uint64)) & np.uint64(1)
    ones = bits.sum(axis=0)
    n = table.size
    assert np.all(np.abs(ones - n / 2) < 5 * np.sqrt(n / 4))
    raw = CounterWords.of(jax.random.PRNGKey(3))  # a raw uint32 key is the same threefry key
    np.testing.assert_array_equal(np.asarray(raw.key), np.asarray(words.key))
    high, low = threefry2x32(words.key, words.step, jnp.arange(3, dtype=jnp.uint32))
    np.testing.assert_array_equal(np.asarray(words.words(0, 3)),
                                  (np.asarray(high, np.uint64) << np.uint64(32)) | np.asarray(low, np.uint64))


@pytest.mark.parametrize("impl", ["threefry2x32", "rbg", "unsafe_rbg"])
def test_counter_words_of_batched_keys_equal_alone(impl):
    """Each member's words depend on its own key only, whatever the key's implementation
    (``jax.random.bits`` of a batch of rbg keys would draw them from the first)."""
    keys = jax.random.split(jax.random.key(7, impl=impl), 5)
    batched = np.asarray(jax.jit(jax.vmap(lambda k: CounterWords.of(k).words(0, 4)))(keys))
    alone = np.stack([np.asarray(CounterWords.of(k).words(0, 4)) for k in keys])
    np.testing.assert_array_equal(batched, alone)
    assert np.unique(alone).size == alone.size
