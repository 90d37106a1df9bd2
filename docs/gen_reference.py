"""Write docs/reference/*.md: one page per room of the package, one mkdocstrings block per public module.

Run from the repository root (``python docs/gen_reference.py``); ``tests/test_docs.py`` fails when the
pages and the package disagree, so a new module cannot go undocumented.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = ROOT / "docs" / "reference"
ROOMS = {
    "model": "Problems: systems, costs, control grids, the paper's examples",
    "window": "Windows: exact QUBOs, rollouts, streaming tables, the state box",
    "search": "Searches: Grover simulation, GroverMin and its engines, the classical solvers",
    "solver": "The solver: the local stage, the receding-horizon loop, batches, feedback",
    "graphs": "Graphs: DAGs, digraphs, the receding-horizon walk",
    "references": "Classical references: dynamic programming and CasADi optima",
    "circuits": "Circuits: Qiskit/Aer verification, hardware resources, fault tolerance",
    "studies": "Studies: the resumable sweeps behind the results pages",
    "interop": "Interoperability: LP files and qiskit-optimization",
    "cli": "The command line",
    "cache": "The persistent compilation cache that the command line and the tutorials turn on",
}


def public_modules() -> list[str]:
    """Every module of the package whose own name has no leading underscore."""
    import quantgraph

    names = ["quantgraph"]
    for info in pkgutil.walk_packages(quantgraph.__path__, "quantgraph."):
        if not any(part.startswith("_") for part in info.name.split(".")):
            names.append(info.name)
    return sorted(names)


def room_of(module: str) -> str:
    return module.split(".")[1] if module.count(".") else "quantgraph"


def top_level_page() -> str:
    import quantgraph

    lines = ["# `quantgraph`", "", "The names `import quantgraph as qg` gives, each documented in its module.", "",
             "| name | module | what it is |", "|---|---|---|"]
    for name in quantgraph.__all__:
        obj = getattr(quantgraph, name)
        module = obj.__module__
        first = (inspect.getdoc(obj) or "").strip().splitlines()[0].replace("|", "\\|")
        lines.append(f"| [`{name}`][{module}.{name}] | `{module}` | {first} |")
    return "\n".join(lines) + "\n"


def room_page(room: str, modules: list[str]) -> str:
    lines = [f"# `quantgraph.{room}`", "", ROOMS[room] + ".", ""]
    if room == "cli":
        lines += json_keys_section()
    for module in modules:
        lines += [f"::: {module}", ""]
    return "\n".join(lines)


def json_keys_section() -> list[str]:
    """The keys of ``quantgraph run --json`` and of its per-seed records, as tables
    (``studies.paper.RUN_JSON_KEYS`` and ``PER_SEED_JSON_KEYS``, which ``tests/test_cli.py`` holds
    every run's output to)."""
    from quantgraph.studies.paper import PER_SEED_JSON_KEYS, RUN_JSON_KEYS

    lines = []
    for title, keys in (("`quantgraph run --json` (and `--out`'s JSON)", RUN_JSON_KEYS),
                        ("A record of `per_seed`", PER_SEED_JSON_KEYS)):
        lines += [f"## The keys of {title}", "", "| key | meaning |", "|---|---|"]
        lines += ["| `" + key + "` | " + text.replace("|", "\\|") + " |" for key, text in keys.items()]
        lines.append("")
    return lines


def pages() -> dict[str, str]:
    rooms: dict[str, list[str]] = {}
    for module in public_modules():
        if module != "quantgraph":
            rooms.setdefault(room_of(module), []).append(module)
    unknown = set(rooms) - set(ROOMS)
    if unknown:
        raise SystemExit(f"rooms without a description in docs/gen_reference.py: {sorted(unknown)}")
    out = {"index.md": top_level_page()}
    out.update({f"{room}.md": room_page(room, rooms[room]) for room in ROOMS if room in rooms})
    return out


def main() -> None:
    sys.path.insert(0, str(ROOT))
    for name in public_modules():
        importlib.import_module(name)
    PAGES.mkdir(exist_ok=True)
    for name, text in pages().items():
        (PAGES / name).write_text(text)
    print(f"wrote {len(pages())} pages under {PAGES}")


if __name__ == "__main__":
    main()
