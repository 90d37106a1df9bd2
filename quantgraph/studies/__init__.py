"""The studies room: the paper's analytical claims as measurements.

Each study (one module: its grid, evaluation, summary, table and figure) is a
resumable sweep (``sweeps.run_sweep``); ``run_study`` writes ``<name>.jsonl``
(the cells), ``<name>.json`` (the summary), ``<name>.md`` (its table and
one-line conclusion) and ``<name>.png``; ``quick=True`` runs a small grid into
``<name>-quick.*``, whose summary (``note``) and table say it is illustrative only
(``QUICK_NOTE``).  The studies: ``fidelity`` (the paper's experiments under
every reading), ``precision`` and ``precision-cart-pole``, ``queries``,
``warm-start``, ``noise``, ``cart-pole`` (Fig. 4 over seeds and the
exhaustive variants), ``gas-schedules`` (GroverMin's growth schedules) and
``resources`` (gate counts of one Grover iteration; needs Qiskit),
``static-graph`` (Table I with the exact DP path), ``double-integrator``
(Fig. 3 with the exhaustive loop and the CasADi references; needs CasADi) and
``learning`` (the soft loop's gradients: a weight ratio and a pole mass fitted
with Adam; needs optax) and ``graphs`` (random DAGs, grids and geometric graphs to 10⁶ nodes:
monolithic and receding-horizon GroverMin against DP, Dijkstra and A*) and ``hardware`` (the paper's windows
transpiled to IBM fake backends, GroverMin under their noise, fault-tolerant costs of both oracles, and the
crossover with classical evaluation; needs the ``hardware`` extra) and ``classical`` (GroverMin against simulated
annealing, SCIP's exact MIQP and exhaustive search on the paper's windows, cart-pole windows and random QUBOs, and
in the closed loops; needs the ``classical`` extra) and ``feedback`` (the receding-horizon loop under
search misses, a plant apart from the model, and process and sensor noise, against open-loop twins).
``paper`` runs the paper's experiments, ``plotting`` draws every figure; ``load`` returns a results
file's (or folder's) cells as a pandas DataFrame.
"""

from __future__ import annotations

from quantgraph._checks import check_int
from quantgraph._io import file_path, folder_path, json_text, write_text_atomic
from quantgraph.studies import (cart_pole, classical, double_integrator, feedback, fidelity, graph_scaling, hardware,
                               learning, noise, precision, queries, resources, schedules, static_graph, warm_start)
from quantgraph.studies.common import Study
from quantgraph.studies.frames import load
from quantgraph.studies.sweeps import check_cells, run_sweep

__all__ = ["STUDIES", "Study", "load", "run_study", "run_sweep"]

STUDIES: dict[str, Study] = {study.name: study for study in (
    fidelity.STUDY, precision.PRECISION, precision.PRECISION_CART_POLE, queries.STUDY, warm_start.STUDY,
    noise.STUDY, cart_pole.STUDY, schedules.STUDY, resources.STUDY, static_graph.STUDY, double_integrator.STUDY,
    learning.STUDY, graph_scaling.STUDY, hardware.STUDY, classical.STUDY, feedback.STUDY)}


QUICK_NOTE = ("Quick run: a small grid that shows the study works, illustrative only; its numbers are not the "
              "study's results (run `quantgraph study {name}` without --quick for those).")


def run_study(name: str, out_dir, quick: bool = False, progress: bool | None = None,
              seeds: int | None = None, executor=None) -> dict:
    """Run (or resume) study ``name`` into ``out_dir``; returns its summary.  ``seeds``: the
    number of seeds per configuration, for a study that takes one (``Study.seeds``);
    ``executor``: where the batches run (``run_sweep``; ``studies.cluster.dask_executor``).
    Refused before any work: an empty ``out_dir`` or one that is a file, an output file
    (``<stem>.jsonl``, ``.json``, ``.md``, ``.png``) that is a folder, and ``seeds`` whose cells
    do not fit the memory limit (``sweeps.check_cells``)."""
    if name not in STUDIES:
        raise ValueError(f"unknown study {name!r}; the studies are {', '.join(STUDIES)}")
    study = STUDIES[name]
    if seeds is not None and study.seeds is None:
        takes = ", ".join(n for n, s in STUDIES.items() if s.seeds is not None)
        raise ValueError(f"study {name!r} runs a fixed grid and takes no number of seeds (those that do: {takes})")
    stem = f"{name}-quick" if quick else name
    out_dir = folder_path(out_dir, "out_dir")   # refuse '' (the current folder) and a file, before any work
    for suffix in (".json", ".md", ".png"):
        file_path(out_dir / f"{stem}{suffix}", "output file")
    if seeds is not None:   # count the cells before the grid holds them: grid(quick, 1) is one per configuration
        configurations = len(study.grid(quick, 1))
        check_cells(stem, configurations * check_int("seeds", seeds, 1), configurations)
    cells = study.grid(quick) if seeds is None else study.grid(quick, seeds)
    rows = run_sweep(stem, cells, study.evaluate, out_dir, study.batch, study.memory, progress, study.fields,
                     executor)
    summary = {"study": name, "quick": quick, "cells": len(rows), **study.summarize(rows)}
    if quick:
        summary["note"] = QUICK_NOTE.format(name=name)
    note = f"**{summary['note']}**\n\n" if quick else ""
    write_text_atomic(out_dir / f"{stem}.json", json_text(summary, indent=2))
    write_text_atomic(out_dir / f"{stem}.md", f"{note}{summary['conclusion']}\n\n{study.table(summary)}\n")
    summary["figure"] = str(study.figure(summary, out_dir / f"{stem}.png"))
    return summary
