"""Every ```python block of the README and of the docs, and every ``>>>`` example in the package's
docstrings, runs as a test (Sybil): the blocks of one page or module run in order in one namespace,
in an empty folder of their own, so an example cannot drift from the library.  ``tests/conftest.py``
holds the test suite's own helpers."""

import os
import shutil
import sys
import tempfile

from doctest import ELLIPSIS, NORMALIZE_WHITESPACE

from sybil import Sybil
from sybil.parsers.markdown import PythonCodeBlockParser, SkipParser
from sybil.parsers.rest import DocTestParser

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("QDK_PYTHON_TELEMETRY", "none")
os.environ["QUANTGRAPH_CACHE_DIR"] = "off"   # as in tests/conftest.py


def _mapped_regions() -> int:
    """The memory regions this process maps (Linux: lines of /proc/self/maps; 0 elsewhere)."""
    try:
        with open("/proc/self/maps", "rb") as maps:
            return sum(1 for _ in maps)
    except OSError:
        return 0


def _region_limit() -> int:
    """A quarter of the kernel's limit on a process's mapped regions (vm.max_map_count, 65530 by default)."""
    try:
        with open("/proc/sys/vm/max_map_count") as limit:
            return int(limit.read()) // 4
    except (OSError, ValueError):
        return 16382


def pytest_runtest_teardown(item, nextitem):
    """At the end of each file, free the programs XLA compiled once the worker maps many regions.

    Each compiled XLA:CPU program maps about six regions (its code and data), and JAX keeps every
    program it compiled.  A long-lived test worker compiles thousands, and when its regions reach
    vm.max_map_count the next compile's mmap fails inside LLVM: the worker aborts or segfaults in
    backend_compile_and_load, in whatever test it runs (one or two a full run before this hook;
    measured: 10457 regions in a worker 312 s old).  ``jax.clear_caches()`` unmaps them."""
    if nextitem is not None and nextitem.path == item.path:
        return
    if _mapped_regions() > _region_limit():
        import gc

        import jax

        jax.clear_caches()
        gc.collect()


def _in_empty_folder(namespace):
    """Run the page in a temporary folder of its own: what its blocks write stays out of the checkout."""
    namespace["__page_folder__"] = (os.getcwd(), tempfile.mkdtemp(prefix="quantgraph-docs-"))
    os.chdir(namespace["__page_folder__"][1])


def _leave_folder(namespace):
    home, folder = namespace["__page_folder__"]
    os.chdir(home)
    shutil.rmtree(folder, ignore_errors=True)
    if "matplotlib.pyplot" in sys.modules:
        sys.modules["matplotlib.pyplot"].close("all")


pages = Sybil(
    parsers=[PythonCodeBlockParser(), SkipParser()],
    patterns=["README.md", "docs/*.md", "docs/*/*.md"],
    setup=_in_empty_folder,
    teardown=_leave_folder,
)
# the ``>>>`` examples of the package's docstrings (the reference pages show them)
docstrings = Sybil(
    parsers=[DocTestParser(optionflags=ELLIPSIS | NORMALIZE_WHITESPACE)],
    patterns=["quantgraph/*.py", "quantgraph/*/*.py", "quantgraph/*/*/*.py"],
    setup=_in_empty_folder,
    teardown=_leave_folder,
)
pytest_collect_file = (pages + docstrings).pytest()
