"""Every notebook executes without error (nbclient, a fresh kernel each)."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_the_seven_walkthroughs_are_there_and_stored_without_outputs():
    assert [p.name for p in NOTEBOOKS] == ["01_static_graph.ipynb", "02_double_integrator.ipynb",
                                           "03_cart_pole.ipynb", "04_precision_vs_bits.ipynb",
                                           "05_inverse_optimal_control.ipynb", "06_system_identification.ipynb",
                                           "07_your_own_system.ipynb"]
    for path in NOTEBOOKS:
        for cell in nbformat.read(path, as_version=4).cells:
            assert cell.cell_type != "code" or (not cell.outputs and cell.execution_count is None), path.name


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    NotebookClient(nb, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert any(out.get("output_type") in ("stream", "execute_result", "display_data")
               for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs)
