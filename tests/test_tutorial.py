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


def _printed_out_dir(notebook) -> Path:
    """The folder the notebook's first code cell says its runs go to."""
    for cell in notebook.cells:
        for output in cell.get("outputs", []) if cell.cell_type == "code" else []:
            for line in output.get("text", "").splitlines():
                if line.startswith("the runs go to "):
                    return Path(line.removeprefix("the runs go to "))
    raise AssertionError("the notebook does not say where its runs go")


@pytest.mark.slow
def test_tutorial_notebook_executes_and_shows_its_figures(tmp_path, monkeypatch):
    # the kernel runs this interpreter (jupyter_client starts a kernelspec's "python" as
    # sys.executable); its working folder is tmp_path, which must stay empty: the runs go to a
    # temporary folder of their own
    monkeypatch.setenv("RERUN_ANALYTICS", "0")
    monkeypatch.setenv("TMPDIR", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    (tmp_path / "cwd").mkdir()
    notebook = nbformat.read(NOTEBOOK, as_version=4)

    client = nbclient.NotebookClient(
        notebook, timeout=240, kernel_name="python3", resources={"metadata": {"path": str(tmp_path / "cwd")}}
    )
    client.execute()

    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    # each demo shows its own figure and one drawn in the notebook
    assert _images(notebook) >= 2 * len(DEMOS)
    out = _printed_out_dir(notebook)
    assert out.parent == tmp_path / "tmp" and not any((tmp_path / "cwd").iterdir())
    for name in DEMOS:
        assert (out / f"demo_{name}.rrd").stat().st_size > 0
        assert (out / f"demo_{name}.png").stat().st_size > 0
