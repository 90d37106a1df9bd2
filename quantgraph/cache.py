"""JAX's persistent compilation cache, on by default for the ``quantgraph`` command and the notebooks.

Most of a short run is XLA compiling the solver's programs; with the cache a second process loads
them from disk instead.  The folder is, in this order: the ``folder`` argument;
``QUANTGRAPH_CACHE_DIR`` (``off``, ``none``, ``0`` or an empty value turn the cache off); the
user's cache folder (``$XDG_CACHE_HOME/quantgraph/jax``, ``~/.cache/quantgraph/jax``;
``~/Library/Caches/quantgraph/jax`` on macOS; ``%LOCALAPPDATA%\\quantgraph\\jax`` on Windows).

Several processes may share the folder: the cache is bounded (``MAX_BYTES``, least recently used
entries evicted), which makes JAX take a file lock around every read and write, so no process reads
an entry another is still writing.  An entry that cannot be read (a truncated file) is compiled
again, with a warning.  A cache the user configured through JAX itself (``jax_compilation_cache_dir``
or ``JAX_COMPILATION_CACHE_DIR``) is left as it is.  Only share a folder with users you trust: JAX
runs what it loads from it.
"""

from __future__ import annotations

import os
import sys
import time
from contextlib import contextmanager
from pathlib import Path

import jax

from quantgraph._io import unwritable

ENV = "QUANTGRAPH_CACHE_DIR"
OFF = ("off", "none", "0", "false", "no", "")
MAX_BYTES = 4 * 2**30
"""The cache's size bound (4 GiB): JAX evicts the least recently used entries past it."""
MIN_COMPILE_SECONDS = 0.0
"""Programs that compile faster than this are not written (JAX's default is 1 s, which leaves most
of the solver's programs out)."""
COMPILE_EVENTS = ("/jax/core/compile/jaxpr_trace_duration", "/jax/core/compile/jaxpr_to_mlir_module_duration",
                  "/jax/core/compile/backend_compile_duration")
"""JAX's monitoring events whose durations add up to a program's compile time (tracing, lowering,
XLA compiling or loading from the cache)."""


def default_folder() -> Path:
    """The user's cache folder for quantgraph's compiled programs (see the module's docstring)."""
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = Path.home() / "Library" / "Caches"
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "quantgraph" / "jax"


def cache_folder(folder: str | os.PathLike | None = None) -> Path | None:
    """The folder the cache would use: ``folder``, else ``QUANTGRAPH_CACHE_DIR``, else
    ``default_folder()``; ``None`` when ``QUANTGRAPH_CACHE_DIR`` turns it off."""
    if folder is not None:
        return Path(folder).expanduser()
    given = os.environ.get(ENV)
    if given is None:
        return default_folder()
    if given.strip().lower() in OFF:
        return None
    return Path(given).expanduser()


def enable_compilation_cache(folder: str | os.PathLike | None = None) -> Path | None:
    """Turn JAX's persistent compilation cache on in ``cache_folder(folder)``; returns the folder in
    use, or ``None`` when the cache is off.

    A cache configured through JAX is kept (its folder is returned).  Raises ``ValueError`` when the
    folder asked for (``folder`` or ``QUANTGRAPH_CACHE_DIR``) cannot be written; when the default
    folder cannot (a read-only home), the cache stays off with a warning on stderr.

    Examples:
        >>> import quantgraph as qg
        >>> folder = qg.enable_compilation_cache()   # before the first compile
    """
    configured = jax.config.jax_compilation_cache_dir
    if configured:
        return Path(configured)
    chosen = cache_folder(folder)
    if chosen is None:
        return None
    problem = unwritable(chosen)
    if problem is not None:
        if folder is None and os.environ.get(ENV) is None:
            print(f"quantgraph: compilation cache off: {chosen} cannot be written ({problem}); set {ENV} "
                  f"to a folder that can, or to off", file=sys.stderr)
            return None
        source = "folder" if folder is not None else ENV
        raise ValueError(f"{source} {str(chosen)!r} cannot hold the compilation cache: {problem} "
                         f"(give a folder this process can write in, or set {ENV}=off)")
    jax.config.update("jax_compilation_cache_max_size", MAX_BYTES)   # bounded: a file lock per read and write
    jax.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_SECONDS)
    jax.config.update("jax_compilation_cache_dir", str(chosen))
    return chosen


@contextmanager
def timed_compilation():
    """Measure a block: yields a dict that holds, once the block ends, ``wall_seconds`` (its wall
    time) and ``compile_seconds`` (the part JAX spent tracing, lowering and compiling or loading
    compiled programs, summed over ``COMPILE_EVENTS``; programs compiled on several threads at once
    can make it exceed the wall time)."""
    from jax import monitoring

    spent = {"compile_seconds": 0.0}

    def listen(event: str, duration: float, **_):
        if event in COMPILE_EVENTS:
            spent["compile_seconds"] += duration

    monitoring.register_event_duration_secs_listener(listen)
    start = time.perf_counter()
    try:
        yield spent
    finally:
        spent["wall_seconds"] = time.perf_counter() - start
        monitoring.unregister_event_duration_listener(listen)
