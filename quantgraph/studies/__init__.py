"""The studies room: the paper's analytical claims as measurements.

Each study (one module: its grid, evaluation, summary, table and figure) is a
resumable sweep (``sweeps.run_sweep``); ``run_study`` writes ``<name>.jsonl``
(the cells), ``<name>.json`` (the summary), ``<name>.md`` (its table and
one-line conclusion) and ``<name>.png``; ``quick=True`` runs a small grid into
``<name>-quick.*``.  The studies: ``fidelity`` (the paper's experiments under
every reading), ``precision`` and ``precision-cart-pole``, ``queries``,
``warm-start`` and ``noise``.  ``paper`` runs the paper's experiments,
``plotting`` draws every figure.
"""

from __future__ import annotations

from pathlib import Path

from quantgraph._io import json_text, write_text_atomic
from quantgraph.studies import fidelity, noise, precision, queries, warm_start
from quantgraph.studies.common import Study
from quantgraph.studies.sweeps import run_sweep

STUDIES: dict[str, Study] = {study.name: study for study in (
    fidelity.STUDY, precision.PRECISION, precision.PRECISION_CART_POLE, queries.STUDY, warm_start.STUDY,
    noise.STUDY)}


def run_study(name: str, out_dir, quick: bool = False, progress: bool | None = None) -> dict:
    """Run (or resume) study ``name`` into ``out_dir``; returns its summary."""
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; the studies are {', '.join(STUDIES)}")
    study = STUDIES[name]
    stem = f"{name}-quick" if quick else name
    out_dir = Path(out_dir)
    rows = run_sweep(stem, study.grid(quick), study.evaluate, out_dir, study.batch, study.memory, progress,
                     study.fields)
    summary = {"study": name, "quick": quick, "cells": len(rows), **study.summarize(rows)}
    write_text_atomic(out_dir / f"{stem}.json", json_text(summary, indent=2))
    write_text_atomic(out_dir / f"{stem}.md", f"{summary['conclusion']}\n\n{study.table(summary)}\n")
    summary["figure"] = str(study.figure(summary, out_dir / f"{stem}.png"))
    return summary
