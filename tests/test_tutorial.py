"""The tutorial notebook (docs/tutorial.ipynb) executes from top to bottom in a fresh kernel of this
Python and shows its figures inline; every demo it runs leaves its recording and its figure."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

from fosc_mj.teaching.demos import DEMOS  # noqa: E402

NOTEBOOK = Path(__file__).resolve().parents[1] / "docs" / "tutorial.ipynb"


def _images(notebook) -> int:
    return sum(
        "image/png" in output.get("data", {})
        for cell in notebook.cells
        if cell.cell_type == "code"
        for output in cell.get("outputs", [])
    )


@pytest.mark.slow
def test_tutorial_notebook_executes_and_shows_its_figures(tmp_path, monkeypatch):
    # the kernel runs this interpreter (jupyter_client starts a kernelspec's "python" as
    # sys.executable); the notebook's folder is tmp_path, so its runs/ folder lands there
    monkeypatch.setenv("RERUN_ANALYTICS", "0")
    notebook = nbformat.read(NOTEBOOK, as_version=4)

    client = nbclient.NotebookClient(
        notebook, timeout=240, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()

    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    # each demo shows its own figure and one drawn in the notebook
    assert _images(notebook) >= 2 * len(DEMOS)
    for name in DEMOS:
        assert (tmp_path / "runs" / f"demo_{name}.rrd").stat().st_size > 0
        assert (tmp_path / "runs" / f"demo_{name}.png").stat().st_size > 0
