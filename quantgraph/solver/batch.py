"""``solve_batch``: the solver over a batch of keys, in chunks that fit memory, sharded over devices."""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import check_key, format_bytes, memory_limit_bytes
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.solver.config import MAX_CHUNK, ROLLOUT_BATCH, QuantGraphConfig, check_config, check_search
from quantgraph.solver.receding import solve_traced
from quantgraph.solver.results import Solution, raise_on_failure


def _widths(problem: TrajectoryProblem, config: QuantGraphConfig) -> list[int]:
    """Bits of every window searched: the global stage's, then the local stage's."""
    n_windows = len(config.window.starts(problem.horizon))
    widths = [b * problem.n_inputs * config.control_horizon for b in config.bits_per_window(n_windows)]
    if config.local_bits is not None:
        widths.append(config.local_bits * problem.n_inputs)
    return widths


def one_key_at_a_time(problem: TrajectoryProblem, config: QuantGraphConfig) -> bool:
    """Whether a batch runs its keys one after another (``lax.map``): a window is wider
    than the engine's ``vmap_bits``."""
    limit = config.gas.search_engine.vmap_bits
    return limit is not None and max(_widths(problem, config)) > limit


def batch_bytes(problem: TrajectoryProblem, config: QuantGraphConfig, n_keys: int) -> int:
    """Bytes ``solve_batch`` over ``n_keys`` keys holds at once (an upper estimate,
    checked against XLA's memory analysis in the tests)."""
    n_windows = len(config.window.starts(problem.horizon))
    n_x, n_u, T = problem.n_states, problem.n_inputs, problem.horizon
    rolled = not (problem.is_lti_quadratic and problem.state_bounds is None)
    per_string = config.gas.search_engine.bytes_per_string
    search = max(per_string * 2**n + config.gas.history_bytes(2**n)
                 + (min(ROLLOUT_BATCH, 2**n) * 16 * (n_x + n_u + 2) if rolled else 0)
                 for n in _widths(problem, config))
    outputs = 8 * (2 * (T + 1) * n_x + 2 * T * (n_u + 2) + n_windows * (10 + config.control_horizon * n_u))
    if one_key_at_a_time(problem, config):
        return search + n_keys * outputs
    return n_keys * (search + outputs)


def solve_batch(problem: TrajectoryProblem, keys, config: QuantGraphConfig = QuantGraphConfig(),
                search: str = "gas", check: bool = True, throw: bool = False) -> Solution:
    """``vmap`` of ``solve`` over ``keys`` ``(B,)``; fields gain a leading axis ``B``
    (``throw`` as in ``solve``, over every key).

    The keys run in chunks of at most ``MAX_CHUNK`` that fit the memory limit
    (``batch_bytes``; half the RAM or ``QUANTGRAPH_MAX_BYTES``), all of one
    compiled shape (the last chunk is padded); results do not depend on the chunking.
    With several devices a chunk's keys are sharded over them (``jax.sharding``).
    Windows wider than the engine's ``vmap_bits`` (the analytic engine's 16) are
    searched one key after another (``lax.map``) inside the compiled program:
    under ``vmap`` their pivot tables' branches would both run every round.
    """
    check_config(problem, config)
    check_search(search, check, throw)
    keys = check_key(keys, batch=True)
    n_keys = keys.shape[0]
    limit = memory_limit_bytes()
    if batch_bytes(problem, config, 1) > limit:
        raise ValueError(f"solve_batch: one key needs {format_bytes(batch_bytes(problem, config, 1))}, more than "
                         f"the limit of {format_bytes(limit)} (half the RAM, or QUANTGRAPH_MAX_BYTES)")
    chunk = min(n_keys, MAX_CHUNK)
    while chunk > 1 and batch_bytes(problem, config, chunk) > limit:
        chunk //= 2
    parts = []
    for start in range(0, n_keys, chunk):
        part = keys[start:start + chunk]
        filled = part.shape[0]
        if filled < chunk:  # pad with copies of the first key: one compiled shape
            part = jnp.concatenate([part, jnp.repeat(part[:1], chunk - filled, axis=0)])
        sol = _solve_batch(problem, _shard(part), config, search, check)
        parts.append(sol if filled == chunk else jax.tree.map(lambda a: a[:filled], sol))
    solution = parts[0] if len(parts) == 1 else jax.tree.map(lambda *a: jnp.concatenate(a), *parts)
    if throw:
        raise_on_failure(solution, config.gas.stop)
    return solution


def _shard(keys):
    """``keys`` sharded over the devices when there are several and they divide the batch."""
    devices = jax.devices()
    if len(devices) > 1 and keys.shape[0] % len(devices) == 0:
        from jax.sharding import Mesh, NamedSharding, PartitionSpec

        mesh = Mesh(np.array(devices), ("seeds",))
        return jax.device_put(keys, NamedSharding(mesh, PartitionSpec("seeds")))
    return keys


@partial(jax.jit, static_argnums=(2, 3, 4))
def _solve_batch(problem, keys, config, search, check):
    def one(key):
        return solve_traced(problem, key, config, search, check)

    if search == "gas" and one_key_at_a_time(problem, config):
        return jax.lax.map(one, keys)
    return jax.vmap(one)(keys)
