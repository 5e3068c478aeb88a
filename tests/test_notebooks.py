"""Every notebook in notebooks/ runs top to bottom (nbclient, the current interpreter as kernel)
without a cell error, and shows what it promises (figures, 3D renders, tables)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


@pytest.fixture(scope="module")
def kernel_specs(tmp_path_factory):
    """A kernelspec for this interpreter (the venv's python), installed in a temporary folder."""
    from jupyter_client.kernelspec import KernelSpecManager

    d = tmp_path_factory.mktemp("kernels")
    spec = d / "kernels" / "roughsense-test"
    spec.mkdir(parents=True)
    import json

    (spec / "kernel.json").write_text(
        json.dumps(
            {
                "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
                "display_name": "roughsense-test",
                "language": "python",
            }
        )
    )
    return KernelSpecManager(kernel_dirs=[str(d / "kernels")])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, kernel_specs, tmp_path, monkeypatch):
    from jupyter_client.manager import KernelManager

    monkeypatch.setenv("ROUGHSENSE_NB_OUT", str(tmp_path))
    nb = nbformat.read(path, as_version=4)
    km = KernelManager(kernel_name="roughsense-test", kernel_spec_manager=kernel_specs)
    client = nbclient.NotebookClient(
        nb, timeout=300, km=km, resources={"metadata": {"path": str(path.parent)}}
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    images = sum(
        "image/png" in o.get("data", {})
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
    )
    errors = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if o.get("output_type") == "error"
    ]
    assert not errors
    if path.stem.startswith("02"):
        borealtc = Path(__file__).resolve().parents[2] / "shared" / "data" / "borealtc"
        if not borealtc.is_dir():
            return  # the notebook says the dataset is absent and skips
        assert images >= 3  # one run's scores, the histograms, the spectra
    else:
        assert images >= 4  # 2D maps and offscreen 3D renders
