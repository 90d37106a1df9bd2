"""A study's cells as a pandas DataFrame, for one's own analysis.

``load(path)``: a results file ``NAME.jsonl`` (one row per cell, in file order: the cell's
entries, then its result's; a result entry whose name a cell entry already has is prefixed
``result_``), or a folder (every ``*.jsonl`` in it, name order, with a first column ``study``:
the file's stem; a cell's own ``study`` entry becomes ``cell_study``).  A file of a known study (``NAME`` or ``NAME-quick``) is checked against the
study's fields line by line, like a sweep that resumes it; a last line cut off mid-write (a
sweep still running, or killed) is left out with a warning.  Lists (trajectories, per-window
arrays) stay Python lists in their cells.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

from quantgraph._extras import require


def load(path):
    """The cells of a results file or of every results file in a folder (see the module docstring)."""
    pd = require("pandas", "frames", "quantgraph.studies.load")
    path = Path(path)
    if path.is_dir():
        files = sorted(p for p in path.glob("*.jsonl") if p.is_file())
        if not files:
            raise ValueError(f"folder {str(path)!r} holds no results file (*.jsonl)")
        frames = [_frame(pd, f).rename(columns={"study": "cell_study"}).assign(study=f.stem) for f in files]
        table = pd.concat(frames, ignore_index=True)
        return table[["study"] + [c for c in table.columns if c != "study"]]
    if not path.is_file():
        raise ValueError(f"{str(path)!r} is neither a results file (NAME.jsonl) nor a folder of them")
    return _frame(pd, path)


def _frame(pd, path: Path):
    from quantgraph.studies import STUDIES
    from quantgraph.studies.sweeps import read_results

    study = STUDIES.get(path.stem.removesuffix("-quick"))
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"results file {path} is not UTF-8 text ({err.reason} at byte {err.start}): not a "
                         "results file") from None
    whole = text[:text.rfind("\n") + 1]
    if whole != text:
        warnings.warn(f"results file {path}: its last line is cut off (a sweep still writing, or killed); "
                      "it is left out", stacklevel=3)
    results = read_results(path, None if study is None else study.fields, text=whole)
    rows = []
    for key, result in results.items():
        cell = json.loads(key)
        row = dict(cell)
        for name, value in result.items():
            row[f"result_{name}" if name in cell else name] = value
        rows.append(row)
    return pd.DataFrame(rows)
