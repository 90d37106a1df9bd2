"""Resumable sweeps: a grid of cells (a configuration × a seed), evaluated in batches.

A *cell* is a flat dict of JSON values with a ``"seed"`` entry; the cells that
share everything but the seed form a *configuration* and are evaluated together
(``evaluate(config, seeds) -> [result, …]``, e.g. one ``solve_batch`` over the
seeds' keys).  Every finished cell is appended to ``<out>/<name>.jsonl`` as one
line ``{"cell": …, "result": …}`` with a single ``write`` and ``fsync``
(``_io.append_line``).  Re-running the sweep reads that file and skips the cells
it holds, so a sweep killed at any point (even by SIGKILL) loses at most the
batch it was computing.  A line that is not such a record stops the sweep with
its line number; the file is never rewritten.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Callable, Iterable

from ._checks import check_int, memory_limit_bytes
from ._io import append_line


def cell_key(cell: dict) -> str:
    """The canonical text of a cell (keys sorted): equal cells, equal keys."""
    return json.dumps(cell, sort_keys=True)


def read_results(path) -> dict[str, dict]:
    """``{cell_key: result}`` of a results file (missing file: empty).

    Raises ``ValueError`` naming the file and line of the first line that is not
    a whole ``{"cell": {…}, "result": {…}}`` record, or that repeats a cell.
    """
    path = Path(path)
    if not path.exists():
        return {}
    done: dict[str, dict] = {}
    text = path.read_text()
    for number, line in enumerate(text.splitlines(keepends=True), start=1):
        problem = None
        if not line.endswith("\n"):
            problem = "it is cut off (no newline at the end)"
        else:
            try:
                record = json.loads(line)
            except json.JSONDecodeError as err:
                problem = f"it is not JSON ({err.msg})"
            else:
                if not (isinstance(record, dict) and set(record) == {"cell", "result"}
                        and isinstance(record["cell"], dict) and isinstance(record["result"], dict)):
                    problem = 'it is not a {"cell": {...}, "result": {...}} record'
                elif cell_key(record["cell"]) in done:
                    problem = "it repeats a cell recorded on an earlier line"
        if problem:
            raise ValueError(f"results file {path}, line {number}: {problem}. The file was left as it is; "
                             f"repair or delete that line (or move the file away) to resume the sweep")
        done[cell_key(record["cell"])] = record["result"]
    return done


def configurations(cells: Iterable[dict]) -> list[tuple[dict, list]]:
    """Group cells by everything but ``"seed"``, in first-seen order: ``[(config, seeds)]``."""
    groups: dict[str, tuple[dict, list]] = {}
    for cell in cells:
        if "seed" not in cell:
            raise ValueError(f"every cell needs a 'seed' entry, got {cell!r}")
        config = {k: v for k, v in cell.items() if k != "seed"}
        groups.setdefault(cell_key(config), (config, []))[1].append(cell["seed"])
    return list(groups.values())


def run_sweep(name: str, cells: list[dict], evaluate: Callable[[dict, list], list[dict]], out_dir,
              batch: int = 10, memory: Callable[[dict, int], int] | None = None,
              progress: bool | None = None) -> list[tuple[dict, dict]]:
    """Evaluate every cell not yet in ``<out_dir>/<name>.jsonl``; return ``[(cell, result)]`` in grid order.

    Args:
      name: the results file's stem.
      cells: the grid (flat dicts with a ``"seed"``); duplicates are refused.
      evaluate: ``(config, seeds) -> results``, one dict per seed, in order.
      out_dir: folder of the results file (created).
      batch: at most this many seeds of one configuration per ``evaluate`` call.
      memory: ``(config, n_seeds) -> bytes`` a batch needs; a configuration
        over the limit (half the RAM or ``QUANTGRAPH_MAX_BYTES``) is refused
        before anything runs, with its size.
      progress: a tqdm bar on stderr (``None``: when stderr is a terminal).
    """
    check_int("batch", batch, 1)
    keys = [cell_key(c) for c in cells]
    if len(set(keys)) != len(keys):
        raise ValueError(f"sweep {name!r}: the grid lists a cell twice")
    groups = configurations(cells)
    if memory is not None:
        limit = memory_limit_bytes()
        for config, seeds in groups:
            need = memory(config, min(batch, len(seeds)))
            if need > limit:
                raise ValueError(f"sweep {name!r}: the cell {cell_key(config)} needs {need / 2**30:.3g} GiB for "
                                 f"a batch of {min(batch, len(seeds))} seeds, more than the limit of "
                                 f"{limit / 2**30:.3g} GiB (half the RAM, or QUANTGRAPH_MAX_BYTES); "
                                 f"shrink the grid or the batch")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name}.jsonl"
    done = read_results(path)
    wanted = set(keys)
    bar = _bar(name, len(cells), sum(k in done for k in wanted), progress)
    try:
        for config, seeds in groups:
            todo = [s for s in seeds if cell_key({**config, "seed": s}) not in done]
            for start in range(0, len(todo), batch):
                chunk = todo[start:start + batch]
                results = list(evaluate(dict(config), chunk))
                if len(results) != len(chunk):
                    raise RuntimeError(f"sweep {name!r}: evaluate returned {len(results)} results for "
                                       f"{len(chunk)} seeds of {cell_key(config)}")
                for seed, result in zip(chunk, results):
                    cell = {**config, "seed": seed}
                    append_line(path, json.dumps({"cell": cell, "result": _plain(result)}))
                    done[cell_key(cell)] = _plain(result)
                bar.update(len(chunk))
    finally:
        bar.close()
    return [(cell, done[key]) for cell, key in zip(cells, keys)]


def _plain(result: dict) -> dict:
    """Results as JSON values (NaN and ±inf become ``None``)."""
    def clean(v):
        if isinstance(v, dict):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if hasattr(v, "tolist"):
            return clean(v.tolist())
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    if not isinstance(result, dict):
        raise TypeError(f"evaluate must return dicts, got {type(result).__name__}")
    return clean(result)


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _bar(name, total, initial, progress):
    if progress is None:
        progress = sys.stderr.isatty()
    if not progress:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, desc=name, unit="cell", file=sys.stderr)
