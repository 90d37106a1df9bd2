"""``studies.load``: a results file's cells as a DataFrame, row for row and value for value the
JSON lines, checked like a resumed sweep."""

import json
import math
import os

import pytest

from quantgraph.studies import load
from quantgraph.studies.sweeps import run_sweep

pd = pytest.importorskip("pandas")


def _sweep(out, name, n=4):
    def evaluate(config, seeds):
        return [{"cost": config["M"] * 10.0 + s, "path": [s, s + 1], "seed": -s, "note": None if s else math.nan}
                for s in seeds]

    cells = [{"M": m, "seed": s} for m in (1, 2) for s in range(n)]
    run_sweep(name, cells, evaluate, out)
    return [json.loads(line) for line in (out / f"{name}.jsonl").read_text().splitlines()]


def test_load_equals_the_lines(tmp_path):
    records = _sweep(tmp_path, "mine")
    frame = load(tmp_path / "mine.jsonl")
    assert len(frame) == len(records) == 8
    for (_, row), rec in zip(frame.iterrows(), records):
        assert row["M"] == rec["cell"]["M"] and row["seed"] == rec["cell"]["seed"]
        assert row["cost"] == rec["result"]["cost"] and row["path"] == rec["result"]["path"]
        assert row["result_seed"] == rec["result"]["seed"]          # a result entry a cell entry already names
        assert pd.isna(row["note"])                                  # NaN stored as null, read back missing
    both = load(tmp_path)
    assert list(both.columns[:1]) == ["study"] and set(both["study"]) == {"mine"}
    run_sweep("own", [{"study": "x", "seed": 0}], lambda config, seeds: [{"v": 1.0}], tmp_path)
    with pytest.raises(ValueError, match=r"own.jsonl has a column 'study' of its own .* load that file alone"):
        load(tmp_path)                                               # a folder's column would collide: refused
    alone = load(tmp_path / "own.jsonl")                             # alone, nothing is added or renamed
    assert alone.columns.tolist() == ["seed", "study", "v"] and alone["study"].tolist() == ["x"]


def test_load_a_folder_of_studies_and_a_running_sweep(tmp_path):
    _sweep(tmp_path, "a", 2)
    _sweep(tmp_path, "b", 3)
    path = tmp_path / "b.jsonl"
    path.write_text(path.read_text() + '{"cell": {"M": 9, "se')      # a sweep mid-write
    with pytest.warns(UserWarning, match="last line is cut off"):
        frame = load(tmp_path)
    assert frame.groupby("study").size().to_dict() == {"a": 4, "b": 6}


def test_load_checks_a_known_studys_fields_and_refuses_bad_paths(tmp_path):
    bad = tmp_path / "static-graph.jsonl"
    bad.write_text(json.dumps({"cell": {"seed": 0}, "result": {"cost": 1.0}}) + "\n")
    with pytest.raises(ValueError, match="line 1: its result has no field 'path'"):
        load(bad)
    (tmp_path / "x.jsonl").write_text("not json\n")
    with pytest.raises(ValueError, match="x.jsonl, line 1: it is not JSON"):
        load(tmp_path / "x.jsonl")
    with pytest.raises(ValueError, match="missing.jsonl' does not exist: load takes a results file"):
        load(tmp_path / "missing.jsonl")
    (tmp_path / "summary.json").write_text('{\n  "cells": 3\n}\n')     # a study's summary, not its cells
    with pytest.raises(ValueError, match=r"summary.json' is not a results file .* load reads the cells from summary.jsonl"):
        load(tmp_path / "summary.json")
    os.mkfifo(tmp_path / "fifo.jsonl")                                 # would block a reader
    with pytest.raises(ValueError, match=r"fifo.jsonl' is not a regular file or folder \(a FIFO"):
        load(tmp_path / "fifo.jsonl")
    os.unlink(tmp_path / "fifo.jsonl")
    with pytest.raises(ValueError, match=f"path '{os.devnull}' is not a regular file or folder"):
        load(os.devnull)                                               # a device
    (tmp_path / "folder.jsonl").mkdir()
    (tmp_path / "latin.jsonl").write_bytes(b"\xff\xfe\n")
    with pytest.raises(ValueError, match="latin.jsonl is not UTF-8"):
        load(tmp_path / "latin.jsonl")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="holds no results file"):
        load(empty)
