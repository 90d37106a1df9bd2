"""A study's cells as a pandas DataFrame, for one's own analysis.

``load(path)``: a results file ``NAME.jsonl`` (one row per cell, in file order: the cell's
entries, then its result's; a result entry whose name a cell entry already has is prefixed
``result_``, and a file where that prefixed name is taken as well is refused), or a folder
(every ``*.jsonl`` in it, name order, with a first column ``study``: the file's stem; a file
whose rows have a ``study`` column of their own, from a cell or a result entry, is refused
there, naming it: load it alone, where nothing is added or renamed).

Every line of a results file records the sweep that wrote it (``sweeps``): a file whose name
is a study's (``NAME`` or ``NAME-quick``) but whose lines another sweep wrote is refused with
both names; a file under any other name is read as the sweep it records.  The file is checked
against that study's fields line by line, like a sweep that resumes it; files from before the
name was recorded are read by their stem, as before, with a warning.  A last line cut off
mid-write (a sweep still running, or killed) is left out with a warning, and so (with a
warning) is a ``*.jsonl`` in a folder that is not a regular file.  Lists (trajectories,
per-window arrays) stay Python lists in their cells.
"""

from __future__ import annotations

import json
import warnings

from quantgraph._extras import require
from quantgraph._io import given_path


def load(path):
    """The cells of a results file or of every results file in a folder (see the module docstring)."""
    pd = require("pandas", "frames", "quantgraph.studies.load")
    path = given_path(path, "path")
    if path.is_dir():
        found = sorted(path.glob("*.jsonl"))
        files = [p for p in found if p.is_file()]
        if len(files) < len(found):
            warnings.warn(f"folder {str(path)!r}: left out {', '.join(p.name for p in found if not p.is_file())}, "
                          "not a regular file", stacklevel=2)
        if not files:
            raise ValueError(f"folder {str(path)!r} holds no results file (*.jsonl)")
        frames = []
        for file in files:
            frame = _frame(pd, file)
            if "study" in frame.columns:
                raise ValueError(f"results file {file} has a column 'study' of its own (a cell or result entry), "
                                 "and a folder's load adds one (the file's stem): load that file alone, "
                                 f"load({str(file)!r}), where nothing is added or renamed")
            frames.append(frame.assign(study=file.stem))
        table = pd.concat(frames, ignore_index=True)
        return table[["study"] + [c for c in table.columns if c != "study"]]
    if not path.exists():
        raise ValueError(f"path {str(path)!r} does not exist: load takes a results file (NAME.jsonl) or a "
                         "folder of them")
    if not path.is_file():
        raise ValueError(f"path {str(path)!r} is not a regular file or folder (a FIFO, socket or device): load "
                         "takes a results file (NAME.jsonl) or a folder of them")
    try:
        return _frame(pd, path)
    except ValueError as err:
        if path.suffix != ".json":
            raise
        raise ValueError(f"{str(path)!r} is not a results file (one JSON record per line), and a .json file is "
                         f"usually a study's summary: load reads the cells from {path.stem}.jsonl (a summary is "
                         f"plain JSON: json.loads it). The reader said: {err}") from None


def _study_of(stem: str):
    from quantgraph.studies import STUDIES

    return STUDIES.get(stem.removesuffix("-quick"))


def _frame(pd, path):
    from quantgraph.studies.sweeps import read_results, read_text, recorded_sweep

    text = read_text(path)
    whole = text[:text.rfind("\n") + 1]
    if whole != text:
        warnings.warn(f"results file {path}: its last line is cut off (a sweep still writing, or killed); "
                      "it is left out", stacklevel=3)
    recorded = recorded_sweep(whole)
    if recorded is not None and recorded != path.stem and _study_of(path.stem) is not None:
        raise ValueError(f"results file {path} is named for sweep {path.stem!r}, but sweep {recorded!r} wrote it: "
                         f"name it {recorded}.jsonl (or any name that is no study's) to load it")
    study = _study_of(recorded or path.stem)
    results = read_results(path, None if study is None else study.fields, text=whole, name=recorded)
    rows = []
    for key, result in results.items():
        cell = json.loads(key)
        row = dict(cell)
        for name, value in result.items():
            column = f"result_{name}" if name in cell else name
            if column in row or (column != name and column in result):
                raise ValueError(f"results file {path}: its result entry {name!r} would be column {column!r}, "
                                 f"which {'a cell' if column in cell else 'another result'} entry has already; "
                                 "rename one of them")
            row[column] = value
        rows.append(row)
    return pd.DataFrame(rows)
