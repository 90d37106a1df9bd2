"""A long-lived test worker frees XLA's compiled programs at file ends (the repository's conftest.py):
every compiled XLA:CPU program maps regions of its own, and a worker that reaches the kernel's
vm.max_map_count aborts inside the next compile."""

import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import pytest

ROOT_CONFTEST = Path(__file__).resolve().parents[1] / "conftest.py"


def _root_conftest():
    spec = importlib.util.spec_from_file_location("quantgraph_root_conftest", ROOT_CONFTEST)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="counts /proc/self/maps")
def test_a_file_end_past_the_region_limit_unmaps_the_compiled_programs(monkeypatch):
    hooks = _root_conftest()
    before = hooks._mapped_regions()
    for i in range(40):
        jax.jit(lambda x, i=i: jnp.sin(x) * i + 1.0)(jnp.ones(i + 1)).block_until_ready()
    grown = hooks._mapped_regions()
    assert grown > before + 80, (before, grown)          # about six regions per program
    this, other = SimpleNamespace(path=Path("a.py")), SimpleNamespace(path=Path("b.py"))
    monkeypatch.setattr(hooks, "_region_limit", lambda: 0)
    hooks.pytest_runtest_teardown(this, this)             # not a file's end: nothing freed
    assert hooks._mapped_regions() >= grown - 10
    hooks.pytest_runtest_teardown(this, other)            # a file's end past the limit
    assert hooks._mapped_regions() < grown - 80
    assert 0 < _root_conftest()._region_limit() <= 65530
