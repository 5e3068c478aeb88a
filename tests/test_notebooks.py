"""The notebooks run top to bottom on a fresh checkout (executed with nbclient; a cell error fails)."""

import os

import nbformat
import pytest

from .conftest import BOREALTC, REPO

NOTEBOOKS = sorted((REPO / "notebooks").glob("*.ipynb"))


def test_the_three_notebooks_are_there():
    assert [p.name for p in NOTEBOOKS] == ["01_costmap_from_ply.ipynb", "02_imu_borealtc.ipynb", "03_full_run.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, monkeypatch):
    from nbclient import NotebookClient

    monkeypatch.setenv("ROUGHSENSE_PROGRESS", "0")
    monkeypatch.setenv("ROUGHSENSE_BOREALTC", str(BOREALTC))
    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=600, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    if path.stem.startswith("02") and not BOREALTC.is_dir():
        pytest.skip(f"notebook ran without the BorealTC data (not found at {BOREALTC}); figures not checked")
    assert len(images) >= 2, "figures and 3D views display inline"
    if path.stem.startswith("02") and BOREALTC.is_dir():
        text = "".join(str(o.get("data", {}).get("text/plain", "")) + o.get("text", "") for o in outputs)
        assert "found" in text and "Spearman" in text
    assert os.path.isdir(path.parent)
