"""Counter-based random words: Threefry-2x32 (20 rounds), unrolled.

``jax.random``'s generator is the same function, but XLA:CPU runs it as a rolled
loop of five small iterations, a kernel launch per operation.  Written out here it
is one fused elementwise kernel: a loop step's 65 words took 0.8 µs, against
2.8 µs through ``jax.random.bits`` (timed by hand, one core).  A word is a pure function of a key and a counter,
so a loop step computes the words it needs, and only those, from its own counter.
(Salmon et al., "Parallel random numbers: as easy as 1, 2, 3", SC 2011; the
known-answer vectors of Random123 are in the tests.)
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)


def _rotate_left(x, d: int):
    return (x << np.uint32(d)) | (x >> np.uint32(32 - d))


def threefry2x32(key, x0, x1):
    """Threefry-2x32-20 of the counter ``(x0, x1)`` (uint32 arrays, broadcast) under ``key``
    (``(2,)`` uint32): the two uint32 output words."""
    key = jnp.asarray(key, jnp.uint32)
    ks = (key[0], key[1], key[0] ^ key[1] ^ _PARITY)
    x = [jnp.asarray(x0, jnp.uint32) + ks[0], jnp.asarray(x1, jnp.uint32) + ks[1]]
    for block in range(5):
        for d in _ROTATIONS[block % 2]:
            x[0] = x[0] + x[1]
            x[1] = _rotate_left(x[1], d) ^ x[0]
        x = [x[0] + ks[(block + 1) % 3], x[1] + ks[(block + 2) % 3] + np.uint32(block + 1)]
    return x[0], x[1]


class CounterWords(NamedTuple):
    """A search's randomness: word ``j`` of loop step ``s`` is the 64-bit Threefry-2x32 output of
    the counter ``(s, j)`` under a key drawn once from the search's key (``of``)."""

    key: jax.Array    # (2,) uint32
    step: jax.Array   # uint32: the loop step whose words ``words`` gives

    @classmethod
    def of(cls, key) -> "CounterWords":
        """Words keyed by ``key``.  A threefry key (typed, or raw ``uint32[2]``) gives its first
        two ``jax.random.bits``; a typed key of another implementation its key data folded
        through ``threefry2x32``, elementwise, so that under ``vmap`` every member's words
        depend on its own key alone (``jax.random.bits`` of a batch of ``rbg`` keys is one
        generator call, keyed by the first)."""
        typed = jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key)
        if not typed or str(jax.random.key_impl(key)) == "threefry2x32":
            return cls(jax.random.bits(key, (2,), jnp.uint32), jnp.uint32(0))
        data = jax.random.key_data(key).reshape(-1)
        data = jnp.pad(data, (0, data.shape[0] % 2))
        folded = jnp.zeros(2, jnp.uint32)
        for i in range(0, data.shape[0], 2):
            folded = jnp.stack(threefry2x32(folded, data[i], data[i + 1]))
        return cls(folded, jnp.uint32(0))

    def words(self, first: int, count: int) -> jax.Array:
        """Words ``first … first + count − 1`` of this step, uint64 (with ``jax_enable_x64``;
        the chunked search refuses to run without it)."""
        high, low = threefry2x32(self.key, self.step, jnp.arange(first, first + count, dtype=jnp.uint32))
        return (high.astype(jnp.uint64) << np.uint64(32)) | low.astype(jnp.uint64)

    def next(self) -> "CounterWords":
        """The words of the next loop step."""
        return self._replace(step=self.step + np.uint32(1))
