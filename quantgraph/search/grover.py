"""Exact simulation of Grover iterations ``G = D·O_τ`` on the uniform superposition.

The oracle marks ``{s : L(s) < τ}`` (``t`` strings of ``N``); ``D = 2|u⟩⟨u| − I``.
For a diagonal oracle the state stays in the plane of the uniform states over
the marked and the unmarked set, so after ``r`` iterations

    P(marked) = sin²((2r + 1) θ),   sin²θ = t / N,

and within each set the outcome is uniform.  Two engines:

* ``"analytic"``: a table of the costs prepared once; each measurement costs
  ``O(log N)`` (count ``t`` by binary search, draw the set, draw a uniform
  member).  Exact for the ideal device.
* ``"statevector"``: applies ``O_τ`` and ``D`` ``r`` times to a length-``N``
  real state (``O(N·r)``); the general engine and the cross-check.
* ``"tabulated"``: samples from given distributions ``P[τ, r]`` (for example
  Aer density-matrix runs under a gate-noise model: ``circuits.tabulate``).

Tables are sorted by ``stable_argsort``: two passes over one packed integer
array each, several times faster on XLA:CPU than a float sort carrying the
index.  For ``N > 2**16`` the analytic table avoids sorting all ``N`` costs (XLA's CPU
sort is slow): it sorts only the costs below a pivot (a sample quantile, chosen so that at most ``N/256``, within
``[2**10, 2**14]``, lie below it).  Under ``vmap`` both sides of each branch
run, so batched searches of windows over 16 bits pay a counting pass per
round; windows up to 16 bits (the paper's) are sorted whole and never branch.  For a
threshold at or below the pivot ``t`` is a binary search and a marked draw a
uniform rank; above it ``t`` is one counting pass (done once per threshold:
GroverMin caches it) and draws are by rejection from uniform proposals, which
is exactly uniform.  Unmarked draws are by rejection too (acceptance
``1 − t/N``).  The pivot only affects speed, never the distribution.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

import numpy as np

from quantgraph._checks import (MEMORY_VARIABLE, check_int, check_normal, check_number, format_bytes, is_concrete,
                               memory_limit_bytes, real_values)

WHOLE_SORT_BITS = 16   # a table of at most 2**16 costs is sorted whole
SORTED_CAP_BITS = 14   # above that, at most 2**14 costs below the pivot are sorted
SAMPLE = 2**14         # costs sampled to place the pivot
ROW = 16               # row width of the blocked compaction
PROPOSALS = 256        # candidates per rejection-sampling batch
ENGINES = ("analytic", "statevector", "tabulated")
STATEVECTOR_TIME_BUDGET = 60.0   # seconds (the statevector engine's and function's default time budget)
TABLE_BYTES = 40       # bytes per string a simulation holds (the statevector engine's: costs, signs, state, …)


def marked_probability(marked: jax.Array, total: int, rotations: jax.Array) -> jax.Array:
    """``sin²((2r+1)θ)`` with ``sin²θ = marked/total``: ``total ≥ 1`` strings, ``0 ≤ marked ≤ total``
    of them marked (checked where concrete, so that it stays usable inside ``jit``; outside that
    range ``arcsin(√(marked/total))`` is NaN or a division by zero).

    Examples:
        One iteration finds the single marked string of four surely (``θ = π/6``, ``3θ = π/2``);
        with 1 of 64 the probability climbs to ``r ≈ (π/4)·√64 − 1/2 ≈ 6`` and falls after:

        >>> import quantgraph as qg
        >>> round(float(qg.marked_probability(marked=1, total=4, rotations=1)), 6)
        1.0
        >>> [round(float(qg.marked_probability(1, 64, r)), 3) for r in range(8)]
        [0.016, 0.135, 0.344, 0.591, 0.816, 0.964, 0.997, 0.907]
    """
    if any(jnp.iscomplexobj(v) for v in (marked, total, rotations)):
        raise TypeError("marked_probability takes real counts and rotations, got a complex value")
    _check_counts(marked, total, rotations)
    theta = jnp.arcsin(jnp.sqrt(marked / total))
    return jnp.sin((2 * rotations + 1) * theta) ** 2


def _check_counts(marked, total, rotations) -> None:
    """``marked_probability``'s arguments, each where concrete: real numbers (no strings or bools),
    ``total ≥ 1``, ``0 ≤ marked ≤ total`` (neither NaN)."""
    values = {}
    for name, value in (("marked", marked), ("total", total), ("rotations", rotations)):
        if is_concrete(value):
            values[name] = real_values(f"marked_probability's {name}", value)
    if "total" in values and not np.all(values["total"] >= 1):
        raise ValueError(f"marked_probability's total (the number of strings N) must be >= 1, got {total!r}")
    if "marked" in values:
        high = values.get("total", np.inf)
        with np.errstate(invalid="ignore"):
            bad = ~((values["marked"] >= 0) & (values["marked"] <= high))
        if np.any(bad):
            first = float(np.broadcast_to(values["marked"], np.broadcast(values["marked"], high).shape)[bad].flat[0])
            raise ValueError(f"marked_probability's marked (the count t of marked strings) must lie in [0, total] = "
                             f"[0, {total!r}], got {first!r}")


def _check_rotations(rotations):
    """``r``: an int in ``[0, 2**62]`` (a tracer passes)."""
    return check_int("rotations", rotations, 0, 2**62) if is_concrete(rotations) else rotations


def statevector(costs: jax.Array, threshold, rotations, time_budget=STATEVECTOR_TIME_BUDGET) -> jax.Array:
    """Real amplitudes after ``r`` Grover iterations from the uniform state, ``(N,)``.

    ``time_budget``: seconds the ``r·N`` amplitude updates may take (``search.budgets``; a concrete
    ``r`` beyond it is refused before any work); default ``STATEVECTOR_TIME_BUDGET``, the
    statevector engine's; ``None``: no limit."""
    costs, threshold = check_costs(costs, threshold)
    rotations = _check_rotations(rotations)
    n_total = costs.shape[0]
    if is_concrete(rotations):
        _check_iterations(n_total, int(rotations), time_budget)
    sign = jnp.where(costs < threshold, -1.0, 1.0)
    psi = jnp.full(n_total, 1.0 / jnp.sqrt(n_total))

    def iterate(_, psi):
        psi = sign * psi
        return 2.0 * jnp.mean(psi) - psi

    return jax.lax.fori_loop(0, rotations, iterate, psi)


def _check_iterations(n_total: int, rotations: int, time_budget) -> None:
    """Refuse ``r`` iterations over ``N`` amplitudes expected to take more than ``time_budget``."""
    from quantgraph.search import budgets  # the engines import this module
    from quantgraph.search.engines import statevector as engine

    budget = budgets.check_budget(time_budget)
    found = engine.iterations_estimate(n_total, rotations, 1)._replace(
        instead="Use outcome_probabilities(engine='analytic') (the same distribution in O(N)), or fewer rotations")
    budgets.check_estimate(found, budget, "statevector", f"{rotations} Grover iterations over {n_total} amplitudes",
                           "time_budget=None")


def outcome_probabilities(costs: jax.Array, threshold, rotations, engine: str = "analytic",
                          fidelity=1.0, time_budget=STATEVECTOR_TIME_BUDGET) -> jax.Array:
    """Distribution of the measured string after ``r`` iterations, ``(N,)``.

    ``fidelity`` ``f``: global depolarizing noise, each iteration keeps the state
    with probability ``f`` and otherwise leaves the maximally mixed state, so
    ``p = f^r p_ideal + (1 − f^r)/N`` (marked mass ``f^r sin²((2r+1)θ) + (1 − f^r) t/N``).
    ``rotations`` ``r ≥ 0`` an int, ``0 < f ≤ 1``, ``engine`` ``"analytic"`` or ``"statevector"``;
    ``time_budget`` the statevector's (``statevector``).

    Examples:
        The oracle marks the strings below the threshold.  One marked string of four is measured
        surely after one iteration; with half of them marked, an iteration changes nothing; noise
        mixes in the uniform distribution:

        >>> import jax.numpy as jnp
        >>> import quantgraph as qg
        >>> costs = jnp.array([3.0, 1.0, 2.0, 0.0])
        >>> [round(float(p), 6) for p in qg.outcome_probabilities(costs, threshold=0.5, rotations=1)]
        [0.0, 0.0, 0.0, 1.0]
        >>> [round(float(p), 6) for p in qg.outcome_probabilities(costs, threshold=1.5, rotations=1)]
        [0.25, 0.25, 0.25, 0.25]
        >>> [round(float(p), 6) for p in qg.outcome_probabilities(costs, 0.5, 1, fidelity=0.9)]   # 0.9·p + 0.1/4
        [0.025, 0.025, 0.025, 0.925]
        >>> [round(float(p), 6) for p in qg.outcome_probabilities(costs, 0.5, 1, engine="statevector")]
        [0.0, 0.0, 0.0, 1.0]
    """
    costs, threshold = check_costs(costs, threshold)
    if engine not in ENGINES[:2]:
        raise ValueError(f"engine must be one of {ENGINES[:2]} (a tabulated engine has its own tables), "
                         f"got {engine!r}")
    rotations = _check_rotations(rotations)
    if is_concrete(fidelity):
        fidelity = check_number("fidelity", fidelity, 0, 1, low_open=True)
    keep = jnp.asarray(fidelity, jnp.float64) ** rotations
    ideal = _ideal_probabilities(costs, threshold, rotations, engine, time_budget)
    return keep * ideal + (1.0 - keep) / costs.shape[0]


def check_costs(costs, threshold, power_of_two: bool = False, scan_device: bool = True,
                bytes_per_string: int = TABLE_BYTES) -> tuple[jax.Array, jax.Array]:
    """``(costs, τ)`` checked: a real 1-D table (``2**n`` entries, ``n ≥ 1``, if
    ``power_of_two``) without NaN, as float64 unless float32; a real scalar ``τ``, not NaN.
    ``scan_device=False`` scans only host tables (numpy, lists) for NaN: reading a JAX
    array back would block on it (``grover_min`` flags those in the search instead).  A numpy
    table of more entries than ``bytes_per_string`` each fit in the memory limit is refused before
    it is copied (a broadcast view holds no memory of its own)."""
    on_host = not isinstance(costs, jax.Array)
    if costs is None:
        raise TypeError("costs must be a real array, got None (the table is required: ints or floats)")
    if isinstance(costs, (str, bytes)):
        raise TypeError(f"costs must be a real array (ints or floats), got {_shown_type(costs)}")
    if isinstance(costs, np.ndarray):  # sized before it is copied (a broadcast view holds no memory)
        need, limit = costs.size * bytes_per_string, memory_limit_bytes()
        if need > limit:
            raise ValueError(f"costs has {costs.size} entries (shape {costs.shape}): simulating them needs "
                             f"{format_bytes(need)} ({bytes_per_string} bytes each), more than the memory limit of "
                             f"{format_bytes(limit)} (half the RAM, or {MEMORY_VARIABLE}); use a smaller table")
    costs = _real_costs(costs, on_host)
    n_total = costs.shape[0] if costs.ndim == 1 else 0
    if costs.ndim != 1 or n_total < (2 if power_of_two else 1) or (power_of_two and n_total & (n_total - 1)):
        want = "2**n entries (n >= 1)" if power_of_two else "at least one entry"
        raise ValueError(f"costs must be a 1-D array of {want}, got shape {tuple(costs.shape)}")
    if costs.dtype not in (jnp.float32, jnp.float64):
        costs = costs.astype(jnp.float64)
    if (on_host or scan_device) and is_concrete(costs):
        if np.any(np.isnan(np.asarray(costs))):
            raise ValueError("costs must not contain NaN (use +inf for strings never to be marked)")
        check_normal("costs", costs)
    return costs, check_threshold(threshold)


def _shown_type(value) -> str:
    return "None" if value is None else f"{type(value).__name__} {value!r}"[:120]


def _real_costs(costs, on_host: bool) -> jax.Array:
    """A table as a JAX array of real numbers, by ``_checks.real_values``' rule where it is on the host
    (lists, numpy: strings, bools, objects refused; float32 kept); integers must be float64 exactly
    (``|v| ≤ 2**53`` or a float64), which is read back from a 64-bit integer JAX array too."""
    if on_host:
        if isinstance(costs, np.ndarray) and costs.dtype == np.float32:
            return jnp.asarray(costs)
        if isinstance(costs, np.ndarray) and (costs.dtype == np.bool_ or np.iscomplexobj(costs)):
            return _real_costs(jnp.asarray(costs), False)   # the messages of a JAX table
        return jnp.asarray(real_values("costs", costs, exact_integers=True))
    if jnp.iscomplexobj(costs):
        raise TypeError(f"costs must be a real array, got {costs.dtype}")
    if costs.dtype == jnp.bool_:
        raise TypeError("costs must be real numbers, got a bool array (True/False are no costs): pass "
                        "floats, e.g. costs.astype(float) if 0/1 costs are meant")
    if is_concrete(costs) and jnp.issubdtype(costs.dtype, jnp.integer) and costs.dtype.itemsize >= 8:
        real_values("costs", np.asarray(costs), exact_integers=True)   # an integer table: read back, not a hot path
    return costs


def check_threshold(threshold) -> jax.Array:
    """``τ`` checked: a real scalar (not a bool, a string or another object; an integer one that a float64
    holds exactly), not NaN, as float64."""
    if isinstance(threshold, jax.core.Tracer):
        if jnp.iscomplexobj(threshold) or threshold.dtype == jnp.bool_:
            raise TypeError(f"threshold must be a real number, got a traced {threshold.dtype} value")
    else:
        if threshold is None or isinstance(threshold, (str, bytes)) or np.iscomplexobj(threshold):
            raise TypeError(f"threshold must be a real number, got {_shown_type(threshold)}")
        try:
            threshold = real_values("threshold", threshold, exact_integers=True)
        except TypeError:
            raise TypeError(f"threshold must be a real number (an int or a float; not a bool), got "
                            f"{_shown_type(threshold)}") from None
    threshold = jnp.asarray(threshold, jnp.float64)
    if threshold.ndim != 0:
        raise ValueError(f"threshold must be a scalar, got shape {tuple(threshold.shape)}")
    if is_concrete(threshold) and np.isnan(np.asarray(threshold)):
        raise ValueError("threshold must not be NaN (use +inf for a cold start)")
    check_normal("threshold", threshold)
    return threshold


def _ideal_probabilities(costs, threshold, rotations, engine, time_budget=None):
    if engine == "statevector":
        return statevector(costs, threshold, rotations, time_budget) ** 2
    if engine != "analytic":
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    return outcome_mixture(costs < threshold, rotations)


def outcome_mixture(marked: jax.Array, rotations) -> jax.Array:
    """The measured string's distribution, ``(N,)``, after ``r`` rotations of an oracle that
    marks ``m(s)`` (``0``/``1`` for the exact oracle, in ``[0, 1]`` for a tempered one)::

        P(s) = p·m(s)/t + (1 − p)·(1 − m(s))/(N − t),   p = sin²((2r+1)θ),  sin²θ = t/N,  t = Σ m(s);

    uniform when ``t = 0`` or ``t = N`` (the oracle is then the identity up to phase)."""
    marked = jnp.asarray(marked, jnp.float64)
    n_total = marked.shape[0]
    t = jnp.sum(marked)
    p = jnp.sin((2 * rotations + 1) * jnp.arcsin(jnp.sqrt(jnp.clip(t / n_total, 0.0, 1.0)))) ** 2
    inside = p * marked / jnp.where(t > 0, t, 1.0)
    outside = (1.0 - p) * (1.0 - marked) / jnp.where(t < n_total, n_total - t, 1.0)
    return jnp.where((t > 0) & (t < n_total), inside + outside, jnp.full(n_total, 1.0 / n_total))


class AnalyticTable(NamedTuple):
    """Costs prepared for ``O(log N)`` measurements (see the module docstring).

    ``sorted_values``/``sorted_index``: every cost below ``pivot``, sorted and
    padded with ``+inf`` (all ``N`` costs, ``pivot = +inf``, when ``N ≤ 2**16``).
    """

    costs: jax.Array
    pivot: jax.Array
    sorted_values: jax.Array
    sorted_index: jax.Array

    @property
    def whole(self) -> bool:
        """Static: the sorted part holds every string."""
        return self.sorted_values.shape[0] == self.costs.shape[0]


def analytic_table(costs: jax.Array) -> AnalyticTable:
    """Prepare the analytic engine's table: two counting passes and one small sort."""
    n_total = costs.shape[0]
    if n_total <= 2**WHOLE_SORT_BITS:
        index = stable_argsort(costs)
        return AnalyticTable(costs, jnp.float64(jnp.inf), costs[index], index)
    cap = _sorted_cap(n_total)
    pivot, row_counts = _pivot(costs, cap)
    values, index = _compact_below(costs, pivot, row_counts, cap)
    order = stable_argsort(values)
    return AnalyticTable(costs, pivot, values[order], index[order])


def order_keys(values: jax.Array) -> jax.Array:
    """Unsigned integers ordered as the floats ``values`` (``-0.0`` as ``+0.0``; no NaN):
    flip every bit of a negative number, only the sign bit of a positive one."""
    unsigned = {jnp.dtype(jnp.float32): jnp.uint32, jnp.dtype(jnp.float64): jnp.uint64}[values.dtype]
    sign = unsigned(1) << (8 * values.dtype.itemsize - 1)
    raw = jax.lax.bitcast_convert_type(jnp.where(values == 0, jnp.zeros_like(values), values), unsigned)
    return jnp.where(raw & sign, ~raw, raw | sign)


def stable_argsort(values: jax.Array) -> jax.Array:
    """``argsort(values, stable=True)`` of a 1-D float array (at most ``2**16`` entries, no NaN).

    XLA:CPU sorts one integer operand several times faster than floats carrying an index, so
    this is a least-significant-digit radix sort of the values' ``order_keys``, one pass per
    32-bit digit: each pass sorts ``(digit, position in the current order)`` packed in one
    integer, which is stable, so ties keep their index order.
    """
    n = values.shape[0]
    if n > 2**16:
        raise ValueError(f"stable_argsort takes at most 2**16 values, got {n}")
    keys = order_keys(values).astype(jnp.uint64)
    position = jnp.arange(n, dtype=jnp.uint64)
    order = position
    for shift in range(0, 8 * values.dtype.itemsize, 32):
        digit = (keys[order] >> shift) & jnp.uint64(2**32 - 1)
        order = order[jnp.sort((digit << 16) | position) & jnp.uint64(2**16 - 1)]
    return order.astype(jnp.int64)


def _sorted_cap(n_total: int) -> int:
    """Costs kept below the pivot: ``N/256`` within ``[2**10, 2**16]``.

    Balances the sort (``∝ cap``) against the counting passes for thresholds
    above the pivot (about ``ln(N/2cap)`` passes of ``N``).
    """
    bits = n_total.bit_length() - 1
    return 2 ** min(max(bits - 8, 10), SORTED_CAP_BITS)


def _pivot(costs, cap):
    """Largest sample quantile near ``cap/2`` with at most ``cap`` costs below it.

    Returns the pivot and the per-row counts of costs below it (rows of ``ROW``).
    """
    n_total = costs.shape[0]
    sample = costs[jax.random.randint(jax.random.key(0), (SAMPLE,), 0, n_total)]
    sample = sample[stable_argsort(sample)]
    rank0 = max(int(SAMPLE * cap / (2 * n_total)), 1)
    rows = costs.reshape(-1, ROW)

    def counts(pivot):
        return jnp.sum(rows < pivot, axis=1, dtype=jnp.int32)

    def too_many(state):
        return jnp.sum(state[2]) > cap

    def lower(state):
        rank = state[0] // 2
        pivot = jnp.where(rank > 0, sample[rank], -jnp.inf)
        return rank, pivot, counts(pivot)

    start = sample[rank0]
    _, pivot, row_counts = jax.lax.while_loop(too_many, lower, (jnp.int64(rank0), start, counts(start)))
    return pivot, row_counts


def _compact_below(costs, pivot, row_counts, cap):
    """The (at most ``cap``) costs below ``pivot`` and their indices, padded with ``+inf``/-1.

    Blocked: first the rows holding any, then the entries inside those rows,
    so the prefix sums run over ``N/ROW`` and ``cap·ROW`` entries, not ``N``.
    """
    rows = costs.reshape(-1, ROW)
    n_rows = rows.shape[0]
    width = min(cap, n_rows)
    (hit_rows,) = jnp.nonzero(row_counts > 0, size=width, fill_value=n_rows)
    padded = jnp.concatenate([rows, jnp.full((1, ROW), jnp.inf)])
    values = padded[hit_rows]
    index = hit_rows[:, None] * ROW + jnp.arange(ROW, dtype=jnp.int64)
    (flat,) = jnp.nonzero((values < pivot).reshape(-1), size=cap, fill_value=width * ROW)
    values = jnp.concatenate([values.reshape(-1), jnp.array([jnp.inf])])[flat]
    index = jnp.concatenate([index.reshape(-1), jnp.array([-1], dtype=jnp.int64)])[flat]
    return values, index


def count_marked(table: AnalyticTable, threshold) -> jax.Array:
    """``t = #{s : L(s) < τ}``: binary search at or below the pivot, else one pass."""
    # unrolled: a nested while loop per GroverMin round costs more than the search itself
    sorted_count = lambda: jnp.searchsorted(table.sorted_values, threshold, side="left",
                                            method="scan_unrolled").astype(jnp.int64)
    if table.whole:
        return sorted_count()
    return jax.lax.cond(threshold <= table.pivot, sorted_count,
                        lambda: _count_below(table.costs, threshold))


def _count_below(values, threshold) -> jax.Array:
    """``#{values < τ}``: int32 counts per row of ``ROW``, then their int64 sum (on XLA:CPU 3–6×
    faster than one flat reduction, measured at 2^20–2^24)."""
    rows = values.reshape(-1, min(ROW, values.shape[0]))
    return jnp.sum(jnp.sum(rows < threshold, axis=1, dtype=jnp.int32), dtype=jnp.int64)


def _reject(key, costs, accept, needed):
    """Uniform draw of a string whose cost passes ``accept`` (uniform proposals); ``-1`` at once
    unless ``needed`` (under ``vmap`` both sides of a ``cond`` run, and the side not taken may
    have an empty set: its loop must not wait for a string that does not exist)."""

    def missing(state):
        return (state[1] < 0) & needed

    def propose(state):
        key, _ = state
        key, sub = jax.random.split(key)
        slots = jax.random.randint(sub, (PROPOSALS,), 0, costs.shape[0], dtype=jnp.int64)
        ok = accept(costs[slots])
        first = jnp.argmax(ok)
        return key, jnp.where(ok[first], slots[first], -1)

    _, found = jax.lax.while_loop(missing, propose, (key, jnp.int64(-1)))
    return found


def analytic_sample(table: AnalyticTable, key, threshold, rotations, marked_count=None) -> jax.Array:
    """Measure after ``r`` iterations: exact draw from ``outcome_probabilities``.

    ``marked_count``: ``t`` for this threshold if the caller has it (saves a pass).
    """
    n_total = table.costs.shape[0]
    t = count_marked(table, threshold) if marked_count is None else marked_count
    p = marked_probability(t, n_total, rotations)
    k_set, k_member = jax.random.split(key)
    marked = (t == n_total) | ((t > 0) & (jax.random.uniform(k_set) < p))
    u = jax.random.uniform(k_member)

    def draw_marked():
        in_sorted = lambda: table.sorted_index[
            jnp.minimum((u * t).astype(jnp.int64), jnp.maximum(t - 1, 0))]
        if table.whole:
            return in_sorted()
        return jax.lax.cond(threshold <= table.pivot, in_sorted,
                            lambda: _reject(k_member, table.costs, lambda v: v < threshold,
                                            marked & (t > 0) & (threshold > table.pivot)))

    def draw_unmarked():
        if table.whole:
            rank = t + jnp.minimum((u * (n_total - t)).astype(jnp.int64), n_total - t - 1)
            return table.sorted_index[rank]
        return _reject(k_member, table.costs, lambda v: ~(v < threshold), ~marked & (t < n_total))

    return jax.lax.cond(marked, draw_marked, draw_unmarked)


def statevector_sample(costs: jax.Array, key, threshold, rotations) -> jax.Array:
    """Measure the simulated state after ``r`` iterations (inverse-CDF draw, ``O(N)``)."""
    cdf = jnp.cumsum(statevector(costs, threshold, rotations) ** 2)
    x = jax.random.uniform(key) * cdf[-1]
    return jnp.minimum(jnp.searchsorted(cdf, x, side="right"), costs.shape[0] - 1).astype(jnp.int64)


class Tabulated(NamedTuple):
    """Outcome distributions ``probs[k, r]`` ``(K, R, N)`` for the thresholds ``thresholds[k]``
    (sorted; every value GroverMin's ``τ`` can take) and ``r = 0 … R − 1``."""

    costs: jax.Array
    thresholds: jax.Array
    probs: jax.Array


def tabulated_sample(table: Tabulated, key, threshold, rotations) -> jax.Array:
    """Inverse-CDF draw from the tabulated distribution of ``(τ, r)``."""
    k = jnp.clip(jnp.searchsorted(table.thresholds, threshold, side="left"), 0, table.thresholds.shape[0] - 1)
    r = jnp.minimum(rotations, table.probs.shape[1] - 1)
    return inverse_cdf_sample(table.probs[k, r], key)


def inverse_cdf_sample(probs: jax.Array, key) -> jax.Array:
    """The index ``s`` with ``C[s−1] ≤ u·C[N−1] < C[s]`` for ``C = cumsum(probs)`` ``(N,)`` and
    ``u ~ U[0, 1)`` drawn on ``key`` (the tabulated engines' draw)."""
    cdf = jnp.cumsum(probs)
    x = jax.random.uniform(key) * cdf[-1]
    return jnp.minimum(jnp.searchsorted(cdf, x, side="right"), probs.shape[0] - 1).astype(jnp.int64)
