"""The persistent compilation cache (quantgraph.cache): where it lives, how it is turned off, and
several processes writing one folder at once.  Every process that turns it on is a child: the
suite's own processes run with ``QUANTGRAPH_CACHE_DIR=off`` (tests/conftest.py)."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import jax
import pytest

import quantgraph as qg
from quantgraph.cache import ENV, cache_folder, default_folder

# a child: turn the cache on, compile a window's QUBO, its cost table and GroverMin, and report
# the result with the cache's hits and misses (JAX's monitoring events)
WORK = textwrap.dedent("""
    import collections, json, sys
    from jax import monitoring
    events = collections.Counter()
    monitoring.register_event_listener(lambda event, **_: events.update([event]))
    import jax, quantgraph as qg
    folder = qg.enable_compilation_cache()
    problem = qg.double_integrator_problem(bits=3)
    costs = qg.all_costs(qg.window_qubo(problem, problem.x0, t=0, control_horizon=2))
    result = qg.grover_min(costs, jax.random.key(int(sys.argv[1])))
    print(json.dumps({"folder": str(folder), "index": int(result.index), "cost": float(result.cost),
                      "hits": events["/jax/compilation_cache/cache_hits"],
                      "misses": events["/jax/compilation_cache/cache_misses"]}))
""")


def _child_env(folder) -> dict:
    return {**os.environ, ENV: str(folder)}


def _start(seed: int, folder) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", WORK, str(seed)], env=_child_env(folder), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _finish(child: subprocess.Popen) -> dict:
    out, err = child.communicate(timeout=600)
    assert child.returncode == 0, err[-3000:]
    return json.loads(out.strip().splitlines()[-1])


def _expected(seed: int) -> tuple[int, float]:
    problem = qg.double_integrator_problem(bits=3)
    costs = qg.all_costs(qg.window_qubo(problem, problem.x0, t=0, control_horizon=2))
    result = qg.grover_min(costs, jax.random.key(seed))
    return int(result.index), float(result.cost)


def test_processes_sharing_a_fresh_folder_agree_and_a_later_one_loads_everything(tmp_path):
    """Three processes fill one empty folder at once (the suite's aborts came with shared writers):
    each gets the uncached answer; a fourth compiles nothing (every program a cache hit); after
    every entry is cut to half its length, a fifth still gets the answer (it compiles again)."""
    folder = tmp_path / "cache"
    seeds = (3, 4, 5)
    children = [_start(seed, folder) for seed in seeds]
    reports = [_finish(child) for child in children]
    for seed, report in zip(seeds, reports):
        assert report["folder"] == str(folder)
        assert (report["index"], report["cost"]) == _expected(seed)
    entries = [p for p in folder.iterdir() if p.name.endswith("-cache")]
    assert entries, sorted(p.name for p in folder.iterdir())
    warm = _finish(_start(6, folder))
    assert warm["misses"] == 0 and warm["hits"] > 0, warm
    assert (warm["index"], warm["cost"]) == _expected(6)
    for entry in entries:
        entry.write_bytes(entry.read_bytes()[: entry.stat().st_size // 2])
    torn = _finish(_start(7, folder))
    assert (torn["index"], torn["cost"]) == _expected(7)


def test_the_folder_is_the_argument_then_the_variable_then_the_users_cache(monkeypatch, tmp_path):
    monkeypatch.delenv(ENV, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform not in ("win32", "darwin"):
        assert default_folder() == tmp_path / "xdg" / "quantgraph" / "jax"
    assert cache_folder() == default_folder()
    assert cache_folder(tmp_path / "mine") == tmp_path / "mine"
    monkeypatch.setenv(ENV, str(tmp_path / "env"))
    assert cache_folder() == tmp_path / "env"
    for off in ("off", "OFF", "none", "0", "", " "):
        monkeypatch.setenv(ENV, off)
        assert cache_folder() is None


def test_a_folder_that_cannot_hold_the_cache_is_refused_by_name(monkeypatch, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    monkeypatch.setenv(ENV, str(blocker / "cache"))
    assert not jax.config.jax_compilation_cache_dir       # the suite runs without one
    with pytest.raises(ValueError, match=f"{ENV} .*a-file/cache.*cannot hold the compilation cache"):
        qg.enable_compilation_cache()
    with pytest.raises(ValueError, match="folder .*a-file.*cannot hold"):
        qg.enable_compilation_cache(blocker)
    assert not jax.config.jax_compilation_cache_dir       # nothing was turned on


def test_the_command_refuses_an_unwritable_cache_folder_in_one_line(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    done = subprocess.run([sys.executable, "-m", "quantgraph.cli", "run", "static-graph", "--seeds", "1"],
                          env=_child_env(blocker), capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.count("\n") == 1 and f"{ENV} '{blocker}' cannot hold the compilation cache" in done.stderr


def test_the_notebooks_turn_the_cache_on():
    """Each tutorial turns the cache on in its first code cell (before anything compiles)."""
    import nbformat

    for path in sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb")):
        first = next(c for c in nbformat.read(path, as_version=4).cells if c.cell_type == "code")
        assert "qg.enable_compilation_cache()" in first.source, path.name
