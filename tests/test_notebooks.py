"""The notebooks run top to bottom in a small-budget mode; a failing cell fails the test.

Each runs in well under 5 minutes on 2 cores (measured in this test with the kernels compiled:
quickstart 4 s, about 25 s when the kernels compile first; reproduce_paper 20 s; train_agent 46 s
with 512 training steps; run_gcode 6 s). The notebooks are stored without outputs, and each links
the docs page it illustrates (tested below)."""
import os

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "notebooks")
NAMES = ["quickstart", "reproduce_paper", "train_agent", "run_gcode"]
# the training notebook's budget: preset2_ppo simulates a whole run per env step (about 0.07 s
# each on 2 cores), so 512 steps (4 PPO updates of 8 envs x 16 steps) take about 45 s
TIMESTEPS = "512"


@pytest.mark.parametrize("name", NAMES)
def test_notebook_runs(name, monkeypatch):
    monkeypatch.setenv("CONTOUR_GYM_NOTEBOOK_TIMESTEPS", TIMESTEPS)
    # the inline backend, as Jupyter's: headless, and plt.show() leaves the figure as an output
    # (under Agg it shows nothing)
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    root = os.path.dirname(NOTEBOOKS)
    monkeypatch.setenv("PYTHONPATH", root + os.pathsep + os.environ.get("PYTHONPATH", ""))
    book = nbformat.read(os.path.join(NOTEBOOKS, f"{name}.ipynb"), as_version=4)
    client = nbclient.NotebookClient(book, timeout=600, kernel_name="python3", resources={"metadata": {"path": root}})
    client.execute()  # raises CellExecutionError on the first failing cell
    outputs = [o for cell in book.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]
    assert outputs, "the notebook printed or showed nothing"
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert images, "the notebook showed no plot"


def test_notebooks_listed_and_stored_without_outputs():
    assert sorted(NAMES) == sorted(f[:-6] for f in os.listdir(NOTEBOOKS) if f.endswith(".ipynb"))
    for name in NAMES:
        book = nbformat.read(os.path.join(NOTEBOOKS, f"{name}.ipynb"), as_version=4)
        for cell in book.cells:
            if cell.cell_type == "code":
                assert cell.outputs == [] and cell.execution_count is None, f"{name}.ipynb is stored with outputs"


@pytest.mark.parametrize("name", NAMES)
def test_notebook_links_its_docs_page(name):
    book = nbformat.read(os.path.join(NOTEBOOKS, f"{name}.ipynb"), as_version=4)
    text = "".join(cell.source for cell in book.cells if cell.cell_type == "markdown")
    links = [part.split(")")[0].split("#")[0] for part in text.split("](../")[1:]]
    assert any(link.startswith("docs/") for link in links), f"{name}.ipynb links to no docs page"
    for link in links:
        assert os.path.isfile(os.path.join(os.path.dirname(NOTEBOOKS), link)), f"{name}.ipynb: a broken link {link}"
