"""The README leads with a quickstart (its Python blocks, and the docs', run as tests through Sybil:
the repository's conftest.py)."""

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), re.S)


def test_the_readme_has_a_quickstart():
    assert BLOCKS and "qg.solve(" in BLOCKS[0]


def test_the_python_blocks_of_the_readme_and_docs_are_collected():
    """pytest collects README.md and docs/ (testpaths) and Sybil runs their Python blocks."""
    import tomllib

    settings = tomllib.loads((README.parent / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
    assert {"README.md", "docs"} <= set(settings["testpaths"])
    assert "PythonCodeBlockParser" in (README.parent / "conftest.py").read_text()
