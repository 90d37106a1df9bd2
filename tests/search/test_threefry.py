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
    table = np.stack([np.asarray(w.words(0, 64)) for w in
                      [jax.tree.map(lambda x: x, words._replace(step=jnp.uint32(s))) for s in range(64)]])
    assert np.unique(table).size == table.size
    assert not np.array_equal(np.asarray(words.words(0, 8)), np.asarray(words.next().words(0, 8)))
    bits = (table.ravel()[:, None] >> np.arange(64, dtype=np.uint64)) & np.uint64(1)
    ones = bits.sum(axis=0)
    n = table.size
    assert np.all(np.abs(ones - n / 2) < 5 * np.sqrt(n / 4))
    raw = CounterWords.of(jax.random.PRNGKey(3))  # a raw uint32 key works too
    assert raw.key.dtype == jnp.uint32 and raw.key.shape == (2,)
