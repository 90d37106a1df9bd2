"""``solve_batch``: the solver over a batch of keys, initial states or problems, in chunks that
fit memory, each chunk split over the devices (``jax.shard_map``)."""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from quantgraph._checks import as_float_array, check_int, check_key, format_bytes, is_concrete, memory_limit_bytes
from quantgraph.model.problem import TrajectoryProblem
from quantgraph.search import budgets
from quantgraph.solver.config import (CLASSICAL_SEARCHES, MAX_CHUNK, ROLLOUT_BATCH, QuantGraphConfig, check_config, check_loop_time,
                                      check_search, qubo_windows, solve_bytes, streams_window, watched)
from quantgraph.solver.feedback import applies_feedback, check_noise, check_plant
from quantgraph.solver.host import solve_host, stack_solutions
from quantgraph.solver.receding import check_model_loop, solve_traced
from quantgraph.solver.soft import check_temperature
from quantgraph.solver.results import Solution, raise_on_failure
from quantgraph.window.stream import stream_bytes

BATCH_AXIS = "batch"  # the name of the 1-D device mesh's axis


def _widths(problem: TrajectoryProblem, config: QuantGraphConfig) -> list[int]:
    """Bits of every distinct window searched: the global stage's, then the local stage's."""
    config = config.for_problem(problem)
    n_windows = len(config.window.starts(problem.horizon))
    widths = [b * problem.n_inputs * config.control_horizon for b in config.distinct_bits(n_windows)]
    if config.local_bits is not None:
        widths.append(config.local_bits * problem.n_inputs)
    return widths


def one_key_at_a_time(problem: TrajectoryProblem, config: QuantGraphConfig, memory_limit: int | None = None) -> bool:
    """Whether a batch runs its keys one after another (``lax.map``): a window is streamed
    (under ``memory_limit``, ``search.gas.streams``) or wider than the engine's ``vmap_bits``."""
    config = config.for_problem(problem)
    limit = config.gas.search_engine.vmap_bits
    n_windows = len(config.window.starts(problem.horizon))
    streamed = any(streams_window(problem, config, bits * problem.n_inputs * config.control_horizon, memory_limit)
                   for bits in config.distinct_bits(n_windows))
    return streamed or (limit is not None and max(_widths(problem, config)) > limit)


def batch_bytes(problem: TrajectoryProblem, config: QuantGraphConfig, n_keys: int, devices: int = 1) -> int:
    """Bytes ``solve_batch`` over ``n_keys`` keys holds at once on ``devices`` devices (an upper
    estimate, checked against XLA's memory analysis in the tests); ``problem`` is one element."""
    config = config.for_problem(problem)
    n_windows = len(config.window.starts(problem.horizon))
    n_x, n_u, T = problem.n_states, problem.n_inputs, problem.horizon
    rolled = not (problem.is_lti_quadratic and problem.state_bounds is None)
    per_string = config.gas.search_engine.bytes_per_string
    search = max((stream_bytes(n) if streams_window(problem, config, n) else per_string * 2**n)
                 + config.gas.history_bytes(2**n)
                 + (min(ROLLOUT_BATCH, 2**n) * 16 * (n_x + n_u + 2) if rolled else 0)
                 for n in _widths(problem, config))
    outputs = 8 * (2 * (T + 1) * n_x + 2 * T * (n_u + 2) + n_windows * (11 + n_x + config.control_horizon * n_u))
    outputs += sum(jnp.size(leaf) * jnp.result_type(leaf).itemsize  # a batched problem's own element
                   for leaf in jax.tree.leaves(problem))
    if one_key_at_a_time(problem, config):  # one search at a time per device
        return min(devices, n_keys) * search + n_keys * outputs
    return n_keys * (search + outputs)


def solve_batch(problem: TrajectoryProblem, keys, config: QuantGraphConfig = QuantGraphConfig(),
                search: str = "gas", check: bool = True, throw: bool = False, x0=None,
                temperature=None, plant=None, process_noise=None, measurement_noise=None) -> Solution:
    """``solve`` over a batch of ``B`` elements; every field of the ``Solution`` gains a
    leading axis ``B``, and element ``i`` is bit for bit ``solve(problem_i, keys[i], ...)``.

    The batch is one or more of:

    * ``keys`` ``(B,)`` (typed, or legacy ``uint32`` ``(B, 2)``): one PRNG key per element;
    * ``x0`` ``(B, n_x)``: element ``i`` starts from ``x0[i]`` instead of ``problem.x0``
      (finite, and inside the state box if there is one);
    * a batched ``problem``: every array leaf carries a leading axis ``B`` (``problem.x0``
      is ``(B, n_x)``), e.g. ``jax.vmap(lambda m: TrajectoryProblem(cart_pole(pole_mass=m),
      ...))(masses)``; element ``i`` is the problem of every leaf's ``[i]``.

    With ``x0`` or a batched problem, ``keys`` is ``B`` keys or a single key ``k``, which
    stands for ``jax.random.split(k, B)``; ``B`` must agree wherever it appears.

    The batch runs in chunks of at most ``MAX_CHUNK`` elements that fit the memory limit
    (``batch_bytes``; half the RAM or ``QUANTGRAPH_MAX_BYTES``), all of one compiled shape
    (the last chunk is padded with copies of its first element); results do not depend on the
    chunking.  With ``D > 1`` devices each chunk is padded to a multiple of ``D`` and split
    over a 1-D mesh of them (``jax.shard_map``): every device solves its own slice.
    Windows wider than the engine's ``vmap_bits`` (the analytic engine's 16) are searched
    one element after another (``lax.map``, on each device) inside the compiled program:
    under ``vmap`` their pivot tables' branches would both run every round.  ``throw``
    as in ``solve``, over every element; ``temperature`` as in ``solve`` (one for the batch).
    ``plant``, ``process_noise`` and ``measurement_noise`` as in ``solve``: one plant and one noise
    for the whole batch (not batched), each element's noise drawn from its own key.
    """
    check_search(search, check, throw, config)
    temperature = check_temperature(search, temperature)
    n_problems = problem_batch_size(problem)
    element = first_element(problem) if n_problems is not None else problem
    check_config(element, config, search, check)
    config = config.for_problem(element)   # global_bits=None: the grid's bits
    check_search(search, check, throw, config, element)
    plant = check_plant(plant, element.system, element.x0, element.grid.u_min)
    feedback = (plant, check_noise("process_noise", process_noise, element.n_states),
                check_noise("measurement_noise", measurement_noise, element.n_states))
    for size in (n_problems, _leading(x0, 2), None if _is_single_key(keys) else _leading(keys, 1)):
        if size is not None:  # before x0 or the keys are copied (a broadcast view holds no memory)
            check_batch_size(element, config, size)
    x0 = _check_initial_states(x0, element.n_states, n_problems)
    if x0 is not None:
        _check_inside(problem, x0, "x0")
    elif n_problems is not None:  # built under vmap, its x0 went unchecked
        _check_inside(problem, problem.x0, "the batched problem's x0")
    if n_problems is not None:
        _check_grid_rows(problem.grid)
    problem.check_elements()  # a batch built under vmap: every element's checks on its values
    n = n_problems if x0 is None else x0.shape[0]
    keys = _check_keys(keys, n)
    n = keys.shape[0]
    check_loop_time(element, config, search, check, n, "solve_batch")
    if search in CLASSICAL_SEARCHES:   # host calls: one element after another (solver.host)
        solution = _solve_batch_host(problem, keys, config, search, check, x0, n_problems is not None, feedback)
    else:
        solution = _solve_batch_compiled(problem, keys, config, search, check, x0, n_problems, temperature, feedback)
    if qubo_windows(element):  # as in solve: step must have been A x + B u where each loop went
        check_model_loop(problem.system, solution, applies_feedback(*feedback), batched=n_problems is not None)
    if throw:
        raise_on_failure(solution, config.gas.stop)
    return solution


def _solve_batch_host(problem, keys, config, search, check, x0, batched, feedback) -> Solution:
    """A batch of classical-search loops, element by element (``solver.host``)."""
    limit, solutions = memory_limit_bytes(), []
    for i in range(keys.shape[0]):
        element = jax.tree.map(lambda a: a[i], problem) if batched else problem
        element = element if x0 is None else element.with_initial_state(x0[i])
        solutions.append(solve_host(element, keys[i], config, search, check, limit, *feedback))
    return stack_solutions(solutions)


def _solve_batch_compiled(problem, keys, config, search, check, x0, n_problems, temperature, feedback) -> Solution:
    """The batch in compiled chunks (``solve_batch``'s docstring)."""
    n = keys.shape[0]
    element = first_element(problem) if n_problems is not None else problem

    devices = jax.devices()
    mesh = jax.sharding.Mesh(np.array(devices), (BATCH_AXIS,)) if len(devices) > 1 else None
    size = _chunk_size(element, config, n, len(devices))
    limit = memory_limit_bytes()
    is_watched = watched(element, config, search, limit)
    batched = (keys, x0, problem if n_problems is not None else None)
    parts = []
    for start in range(0, n, size):
        part = jax.tree.map(lambda a: a[start:start + size], batched)
        filled = part[0].shape[0]
        if filled < size:  # pad with copies of the first element: one compiled shape
            part = jax.tree.map(lambda a: jnp.concatenate([a, jnp.repeat(a[:1], size - filled, axis=0)]), part)
        part_keys, part_x0, part_problem = part
        sol = budgets.run(lambda: _solve_batch(problem if part_problem is None else part_problem, part_keys, config,
                                               search, check, x0=part_x0, temperature=temperature, mesh=mesh,
                                               memory_limit=limit, feedback=feedback), is_watched)
        parts.append(sol if filled == size else jax.tree.map(lambda a: a[:filled], sol))
    return parts[0] if len(parts) == 1 else jax.tree.map(lambda *a: jnp.concatenate(a), *parts)


def element_bytes(problem: TrajectoryProblem, config: QuantGraphConfig) -> int:
    """Bytes one element of a batch holds to the end (``problem`` one element): its results and
    records (``config.solve_bytes``), its row of ``x0`` and its key."""
    return solve_bytes(problem, config) + 8 * problem.n_states + 16


def check_batch_size(problem: TrajectoryProblem, config: QuantGraphConfig, n, what: str = "solve_batch") -> None:
    """Refuse, before anything is allocated, a batch of ``n`` elements (keys, seeds, initial
    states or problems; ``problem`` one element) whose results (``element_bytes`` each) and one
    search (``batch_bytes`` of one element) pass the memory limit."""
    n = check_int("the batch size", n, 1)
    each, one, limit = element_bytes(problem, config), batch_bytes(problem, config, 1), memory_limit_bytes()
    if one > limit:
        raise ValueError(f"{what}: one key needs {format_bytes(one)}, more than the limit of {format_bytes(limit)} "
                         "(half the RAM, or QUANTGRAPH_MAX_BYTES)")
    if one + n * each > limit:
        fit = max((limit - one) // each, 0)
        raise ValueError(f"{what}: a batch of {n} elements holds {format_bytes(one + n * each)} ({each} bytes of "
                         f"results per element and {format_bytes(one)} for a search), more than the memory limit of "
                         f"{format_bytes(limit)} (half the RAM, or QUANTGRAPH_MAX_BYTES): at most {fit} elements fit; "
                         "split the batch")


def _leading(value, dims: int) -> int | None:
    """The leading length of an array (or nested list) with at least ``dims`` dimensions, read
    without converting it; ``None`` otherwise (the checks that follow say what is wrong)."""
    if value is None:
        return None
    shape = np.shape(value) if isinstance(value, (np.ndarray, jax.Array)) else None
    if shape is None:
        try:
            shape = np.shape(value)
        except (TypeError, ValueError):  # ragged: x0's own check names it
            return None
    return int(shape[0]) if len(shape) >= dims and shape[0] > 0 else None


def problem_batch_size(problem: TrajectoryProblem) -> int | None:
    """``B`` of a batched problem (``x0`` ``(B, n_x)``, every array leaf leading with ``B``),
    ``None`` for a single problem (``x0`` ``(n_x,)``)."""
    if not isinstance(problem, TrajectoryProblem):
        raise TypeError(f"problem must be a TrajectoryProblem, got {type(problem).__name__}")
    ndim = np.ndim(problem.x0)
    if ndim == 1:
        return None
    if ndim != 2:
        raise ValueError(f"problem.x0 must be (n_x,), or (B, n_x) for a batched problem, "
                         f"got shape {np.shape(problem.x0)}")
    n = np.shape(problem.x0)[0]
    names = _leaf_names(problem, "problem")
    for path, leaf in jax.tree_util.tree_flatten_with_path(problem)[0]:
        shape = np.shape(leaf)
        if not shape or shape[0] != n:
            name = names.get(id(leaf), "problem" + jax.tree_util.keystr(path))
            raise ValueError(f"a batched problem needs every array leaf to lead with the batch axis B={n} "
                             f"(that of x0, shape {np.shape(problem.x0)}); {name} has shape {shape}")
    if n == 0:
        raise ValueError("a batched problem needs at least one element, got B=0")
    return n


def first_element(problem: TrajectoryProblem) -> TrajectoryProblem:
    """Element ``0`` of a batched problem (every leaf's ``[0]``): the static facts of all."""
    return jax.tree.map(lambda a: a[0], problem)


def _leaf_names(obj, name: str) -> dict[int, str]:
    """Readable names (``problem.system.pole_mass``) of the arrays under ``obj``, by identity."""
    if isinstance(obj, (jax.Array, np.ndarray)):
        return {id(obj): name}
    names = {}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for field in dataclasses.fields(obj):
            names.update(_leaf_names(getattr(obj, field.name), f"{name}.{field.name}"))
    elif isinstance(obj, (tuple, list)):
        for i, item in enumerate(obj):
            names.update(_leaf_names(item, f"{name}[{i}]"))
    return names


def _check_initial_states(x0, n_x: int, n_problems: int | None):
    """``x0`` as a ``(B, n_x)`` float64 array (``None`` stays ``None``)."""
    if x0 is None:
        return None
    x0 = as_float_array("x0", x0, ndim=2)
    if x0.shape[1] != n_x or x0.shape[0] == 0:
        raise ValueError(f"x0 must have shape (B, {n_x}) with B >= 1 (one initial state per row), "
                         f"got {tuple(x0.shape)}")
    if n_problems is not None and x0.shape[0] != n_problems:
        raise ValueError(f"x0 has {x0.shape[0]} rows but the batched problem has B={n_problems} elements")
    return x0


def _check_inside(problem: TrajectoryProblem, x0: jax.Array, what: str) -> None:
    """Every row of ``x0`` finite and inside the state box (``problem``'s, batched or not); a
    traced ``x0`` (``solve_batch`` under ``jit``/``grad``) is checked for its shape only."""
    if not is_concrete(x0) or not all(is_concrete(b) for b in (problem.state_bounds or ())):
        return
    states = np.asarray(x0)
    if not np.all(np.isfinite(states)):
        row = int(np.argwhere(~np.all(np.isfinite(states), axis=1))[0, 0])
        raise ValueError(f"{what} must be finite (no NaN or inf); row {row} is {states[row]}")
    if problem.state_bounds is None:
        return
    lower, upper = (np.asarray(b) for b in problem.state_bounds)
    outside = ~np.all((states >= lower) & (states <= upper), axis=1)
    if outside.any():
        row = int(np.argwhere(outside)[0, 0])
        lo, hi = (np.broadcast_to(b, states.shape)[row] for b in (lower, upper))
        raise ValueError(f"{what}: row {row} ({states[row]}) lies outside state_bounds [{lo}, {hi}] "
                         f"({int(outside.sum())} rows in all)")


def _check_grid_rows(grid) -> None:
    """Every element's control bounds ``u_min < u_max``, finite (built under ``vmap``, they went
    unchecked); traced bounds pass."""
    if not (is_concrete(grid.u_min) and is_concrete(grid.u_max)):
        return
    lower, upper = np.asarray(grid.u_min), np.asarray(grid.u_max)
    bad = ~(np.isfinite(lower) & np.isfinite(upper) & (lower < upper))
    if bad.any():
        row = int(np.argwhere(bad.reshape(bad.shape[0], -1).any(axis=1))[0, 0])
        raise ValueError(f"the batched problem's grid needs finite u_min < u_max in every element; element {row} "
                         f"has u_min={lower[row]}, u_max={upper[row]}")


def _check_keys(keys, n: int | None) -> jax.Array:
    """A batch of keys; with a batch size ``n`` from ``x0`` or the problem, ``n`` keys or one
    key split into ``n``."""
    if n is not None and _is_single_key(keys):
        return jax.random.split(check_key(keys), n)
    keys = check_key(keys, batch=True)
    if n is not None and keys.shape[0] != n:
        raise ValueError(f"keys must be one per batch element: the batch (x0 or the problem) has B={n} elements, "
                         f"got {keys.shape[0]} keys (or pass a single key, split into B)")
    return keys


def _is_single_key(key) -> bool:
    if not isinstance(key, (jax.Array, np.ndarray)):
        return False
    if jax.dtypes.issubdtype(key.dtype, jax.dtypes.prng_key):
        return key.ndim == 0
    return key.dtype == np.uint32 and key.shape == (2,)


def _chunk_size(problem: TrajectoryProblem, config: QuantGraphConfig, n: int, devices: int) -> int:
    """Elements per compiled call: ``min(n, MAX_CHUNK)`` rounded up to a multiple of the devices,
    halved (per device) until ``batch_bytes`` fits the memory limit."""
    limit = memory_limit_bytes()
    if batch_bytes(problem, config, 1) > limit:
        raise ValueError(f"solve_batch: one key needs {format_bytes(batch_bytes(problem, config, 1))}, more than "
                         f"the limit of {format_bytes(limit)} (half the RAM, or QUANTGRAPH_MAX_BYTES)")
    per_device = -(-min(n, MAX_CHUNK) // devices)
    while per_device > 1 and batch_bytes(problem, config, per_device * devices, devices) > limit:
        per_device //= 2
    return per_device * devices


@partial(jax.jit, static_argnums=(2, 3, 4), static_argnames=("mesh", "memory_limit"))
def _solve_batch(problem, keys, config, search, check, x0=None, temperature=None, mesh=None, memory_limit=None,
                 feedback=(None, None, None)):
    """The compiled batch: ``problem`` single or batched (``x0.ndim == 2``), ``keys`` ``(B,)``,
    ``x0`` ``None`` or ``(B, n_x)``; split over ``mesh`` when one is given; windows stream
    above ``memory_limit`` bytes (static: the compiled batch is keyed by it); ``feedback``
    ``(plant, process_noise, measurement_noise)``, the same for every element."""
    batched = problem.x0.ndim == 2
    element = first_element(problem) if batched else problem
    sequential = search == "gas" and one_key_at_a_time(element, config, memory_limit)

    def run(problem, keys, x0, temperature, feedback):
        def one(inputs):
            own_problem, key, start = inputs
            element = problem if own_problem is None else own_problem
            element = element if start is None else element.with_initial_state(start)
            return solve_traced(element, key, config, search, check, temperature, memory_limit, *feedback)

        inputs = (problem if batched else None, keys, x0)
        return jax.lax.map(one, inputs) if sequential else jax.vmap(one)(inputs)

    if mesh is None:
        return run(problem, keys, x0, temperature, feedback)
    # check_vma=False: the solver's scans start from constants (device-invariant) and carry
    # per-element values; every output is split along the batch, as out_specs says
    split, whole = jax.sharding.PartitionSpec(BATCH_AXIS), jax.sharding.PartitionSpec()
    return jax.shard_map(run, mesh=mesh, in_specs=(split if batched else whole, split, split, whole, whole),
                         out_specs=split, check_vma=False)(problem, keys, x0, temperature, feedback)
