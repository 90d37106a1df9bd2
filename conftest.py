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
