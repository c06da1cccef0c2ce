"""The notebooks run top to bottom in a small-budget mode; a failing cell fails the test."""
import os

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "notebooks")


@pytest.mark.parametrize("name", ["quickstart", "reproduce_paper", "train_agent"])
def test_notebook_runs(name, monkeypatch):
    monkeypatch.setenv("CONTOUR_GYM_NOTEBOOK_TIMESTEPS", "2000")  # the training notebook's small budget
    monkeypatch.setenv("MPLBACKEND", "Agg")
    root = os.path.dirname(NOTEBOOKS)
    monkeypatch.setenv("PYTHONPATH", root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    book = nbformat.read(os.path.join(NOTEBOOKS, f"{name}.ipynb"), as_version=4)
    client = nbclient.NotebookClient(book, timeout=600, kernel_name="python3", resources={"metadata": {"path": root}})
    client.execute()  # raises CellExecutionError on the first failing cell
    outputs = [o for cell in book.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert outputs, "the notebook printed or showed nothing"
