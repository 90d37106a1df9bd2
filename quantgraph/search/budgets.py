"""Time budgets of a search: each engine's estimate, one refusal before any work, one watch while it runs.

Every engine estimates one GroverMin search of a window of ``n`` bits (``Engine.estimate``) as an
``Estimate``: ``strings`` string-operations of the kernel that dominates its work (a counting pass over
costs in memory, a Grover iteration over a statevector, a streamed pass over a QUBO), at that kernel's
rate in strings per second, measured in this process (``measured_rate``: the median of three timed
runs of the kernel itself over ``2^22``–``2^24`` strings, once per process).  The budget is the
engine's ``time_budget`` in seconds (``None``: no limit).  It guarantees two things, compilation
excluded:

* **before any work** (``check_time``, at the public calls: ``grover_min``, ``solve``, ``solve_batch``,
  ``local_stage``): a search whose estimate exceeds its budget is refused with a ``ValueError`` that
  names the engine, the bits, the estimate, the budget and what to do;
* **while it runs** (``Watch``, inside the search loop, ``retiring.while_running``): a search is
  stopped once its loop has run longer than its budget, checked by a host callback after every
  round (the per-round engines) or chunk of rounds (counting, streaming), so at most one loop
  step late (one pass over the window at most); the work before the loop (the window's costs or
  tables, a sort or the first counting pass: a few passes) is not on that clock.  The public call
  then raises ``TimeBudgetExceeded`` (a ``ValueError``), and a closed loop or a batch stops at
  that window.  A wrong estimate (a loaded machine runs the kernels 2–4× slower than when their
  rate was measured) can therefore never make a search run much past its budget.

A search whose work is under ``WATCH_SECONDS`` even at ``SLOW_RATE`` (slower than any machine it
runs on: 100 ns per string) compiles no watch, and is accepted without measuring a rate; an engine
that calls the host every round (``LazyTabulated``: Aer), whose time no kernel rate predicts, is
always watched.  The budget is per search: a closed loop of ``W`` windows may take ``W`` budgets.
"""

from __future__ import annotations

import contextlib
import logging
import math
import numbers
import time
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import io_callback

from quantgraph.search.results import TimeBudgetExceeded

SLOW_RATE = 1e7        # strings per second no machine is slower than (measured: 1.5e8–1e9 on 2 loaded cores)
WATCH_SECONDS = 10.0   # work under this at SLOW_RATE compiles no watch (a callback per loop step)


def check_budget(value) -> float | None:
    """A ``time_budget``: a positive, finite number of seconds (as float), or ``None`` (no limit)."""
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real) \
            or not math.isfinite(value) or value <= 0:
        why = ": the number must be finite (None is no limit)" if isinstance(value, numbers.Real) \
            and value == math.inf else ""   # a bool is never inf
        raise ValueError(f"time_budget must be a positive number of seconds or None, got {value!r}{why}")
    return float(value)


class Estimate(NamedTuple):
    """One search's work: ``strings`` operations of a kernel running at ``rate()`` strings/s
    (``unit`` names them), ``work`` in words for the messages, ``instead`` what else to use,
    ``host``: the search also calls the host every round (time no rate predicts: always watched)."""

    strings: float
    rate: Callable[[], float]
    unit: str
    work: str
    instead: str
    host: bool = False

    def seconds(self) -> float:
        """The expected wall on this machine, compilation excluded."""
        return self.strings / self.rate()

    def plus(self, strings: float) -> "Estimate":
        """The same estimate with ``strings`` more of its kernel's operations (e.g. a verification pass)."""
        return self._replace(strings=self.strings + strings)


def search_work(n_bits: int, config) -> tuple[float, float]:
    """``(Grover iterations, rounds)`` one search of ``n`` bits is expected to make under ``config``
    (a ``GasConfig``): under the ``"stagnation"`` rule about ``(patience + 3)·√N`` iterations
    (measured 6.5–7.5·√N at the default patience 4) and ``12·n`` rounds, within the query budget and
    the round limit; under any other rule those caps (``max_queries`` plus the last round's
    ``√N``, ``round_limit``), which the search may reach."""
    from quantgraph.search.schedules import STAGNATION  # engines import this module

    n_total = 2**n_bits
    root = math.sqrt(n_total)
    iterations, rounds = config.query_budget(n_total) + root, float(config.round_limit(n_total))
    if config.stop_rule == STAGNATION:
        iterations, rounds = min(iterations, (config.patience + 3) * root), min(rounds, 12.0 * n_bits + 16)
    return iterations, rounds


_RATES: dict[str, float] = {}


def measured_rate(name: str, make: Callable[[], Callable[[], object]], strings: int) -> float:
    """Strings per second of the kernel ``name``: ``run = make()`` (a compiled call over
    ``strings`` strings) once to compile, then the median of three timed runs; measured once per
    process, the first time an estimate needs it."""
    if name not in _RATES:
        run = make()
        jax.block_until_ready(run())
        seconds = []
        for _ in range(3):
            start = time.perf_counter()
            jax.block_until_ready(run())
            seconds.append(time.perf_counter() - start)
        _RATES[name] = strings / max(sorted(seconds)[1], 1e-9)
    return _RATES[name]


def engine_call(engine) -> str:
    """How to ask for ``engine`` without a time limit, for the messages."""
    from quantgraph.search.engines.noise import unwrap  # engines import this module

    inner, _ = unwrap(engine)
    others = [f.name for f in getattr(inner, "__dataclass_fields__", {}).values() if f.name != "time_budget"]
    return f"{type(inner).__name__}({'…, ' if others else ''}time_budget=None)"


def estimate(engine, n_bits: int, config) -> Estimate | None:
    """``engine.estimate(n_bits, config)``, or ``None`` for an engine that makes none (a user's
    engine without ``estimate``: it is never timed)."""
    method = getattr(engine, "estimate", None)
    return method(n_bits, config) if callable(method) else None


def check_time(engine, n_bits: int, config, what: str, passes: float = 0.0, search: bool = True) -> None:
    """Refuse, before any work, a search of ``n`` bits (``config`` a ``GasConfig``) whose estimate
    (plus ``passes`` passes over the window, e.g. the solver's exhaustive check; with
    ``search=False`` those passes alone, in the engine's kernel) exceeds ``engine.time_budget``."""
    found = estimate(engine, n_bits, config)
    if found is None:
        return
    subject = f"the {engine.name} engine's search of a window of {n_bits} bits"
    if not search:
        found = found._replace(strings=0.0, work=f"{passes:g} passes over 2**{n_bits} strings")
        subject = f"the exhaustive optimum of a window of {n_bits} bits ({engine.name} engine)"
    check_estimate(found.plus(passes * 2.0**n_bits), getattr(engine, "time_budget", None), what, subject,
                   f"GasConfig(engine={engine_call(engine)})")


def check_estimate(found: Estimate, budget: float | None, what: str, subject: str, unlimited: str) -> None:
    """Refuse ``found`` past ``budget`` seconds (``None``: no limit): ``what`` the call, ``subject``
    what would run, ``unlimited`` how to run it anyway.  Work under the budget even at
    ``SLOW_RATE`` is accepted without measuring a rate."""
    if budget is None or found.strings / SLOW_RATE <= budget:
        return
    seconds = found.seconds()
    if seconds > budget:
        raise ValueError(
            f"{what}: {subject} is expected to take about {seconds:.3g} s here, compilation excluded "
            f"({found.work}, at {found.rate():.3g} {found.unit}/s measured in this process), more than "
            f"time_budget={budget:g} s. {found.instead}, a larger time_budget, or {unlimited} to run it anyway")


def watched(engine, n_bits: int, config) -> bool:
    """Whether a search of ``n`` bits compiles a ``Watch``: a budget, and work over
    ``WATCH_SECONDS`` at ``SLOW_RATE`` (or host calls every round)."""
    budget = getattr(engine, "time_budget", None)
    found = estimate(engine, n_bits, config)
    return budget is not None and found is not None and (found.host or found.strings / SLOW_RATE > WATCH_SECONDS)


_MARK = "quantgraph: a search ran past its time budget"
_LAST: list[str] = []


class _Overrun(Exception):
    """Raised in the watch's host callback: it aborts the compiled call (``raise_overruns`` turns it
    into ``TimeBudgetExceeded`` at the public call)."""


class _QuietOverruns(logging.Filter):
    def filter(self, record):  # JAX logs a callback's exception with its traceback before re-raising it
        return not (record.exc_info and isinstance(record.exc_info[1], _Overrun))


logging.getLogger("jax._src.callback").addFilter(_QuietOverruns())


class Watch(NamedTuple):
    """A search's clock (static: hashable): ``start()`` reads the host's clock when the loop starts,
    ``check(t0)`` after each loop step aborts the call once ``budget`` seconds have passed."""

    budget: float
    message: str   # what ran: "the statevector engine's search of a window of 22 bits"

    def start(self) -> jax.Array:
        return io_callback(lambda: np.float64(time.perf_counter()),
                                            jax.ShapeDtypeStruct((), jnp.float64))

    def check(self, t0) -> jax.Array:
        """``False`` (so that the loop's ``done`` depends on it); aborts past the budget."""
        return io_callback(self._over, jax.ShapeDtypeStruct((), jnp.bool_), t0)

    def _over(self, t0):
        elapsed = time.perf_counter() - float(t0)
        if elapsed > self.budget:
            text = (f"{self.message} ran past its time_budget={self.budget:g} s ({elapsed:.3g} s when checked) "
                    "and was stopped: its estimate was low (a loaded machine runs slower than when the rate "
                    "was measured). Use fewer bits or another engine, a larger time_budget, or time_budget=None "
                    "to run it anyway")
            _LAST[:] = [text]
            raise _Overrun(f"{_MARK}: {text}")
        return np.bool_(False)


def watch(engine, n_bits: int, config) -> Watch | None:
    """The ``Watch`` of a search of ``n`` bits, or ``None`` where ``watched`` says none is needed."""
    if not watched(engine, n_bits, config):
        return None
    return Watch(float(engine.time_budget), f"the {engine.name} engine's search of a window of {n_bits} bits")


@contextlib.contextmanager
def raise_overruns():
    """Turn a search stopped by its ``Watch`` inside the block into ``TimeBudgetExceeded``."""
    try:
        yield
    except jax.errors.JaxRuntimeError as err:
        if _MARK not in str(err):
            raise
        raise TimeBudgetExceeded(_LAST[0] if _LAST else _MARK) from None


def run(call: Callable[[], object], is_watched: bool):
    """``call()`` (a compiled search, solve or batch), inside ``raise_overruns``; waited for if it
    is watched (an overrun may surface only when its result is ready), else returned at once (and
    under a caller's ``jit``, where an overrun surfaces at the caller's call as JAX's runtime error
    carrying the message)."""
    with raise_overruns():
        result = call()
        traced = any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(result))
        return jax.block_until_ready(result) if is_watched and not traced else result
