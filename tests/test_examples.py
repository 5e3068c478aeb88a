"""The examples run as scripts (subprocess, default synthetic data) and write what they say."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, out: Path, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / f"{name}.py"), "--out", str(out), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


def test_map_from_ply(tmp_path):
    out = run_example("map_from_ply", tmp_path)
    from roughsense.io.costmap_file import load_costmap

    cm = load_costmap(tmp_path / "costmap.npz")
    v = cm["v_pc"]
    assert np.isfinite(v).mean() > 0.95 and 0.0 <= np.nanmin(v) and np.nanmax(v) <= 1.0
    # 3 mm sensor noise on rocks and craters: the smooth cells sit near 3 mm / pc_max (0.05 m)
    assert 0.04 < np.nanmedian(v) < 0.15
    assert (tmp_path / "v_pc.png").stat().st_size > 10_000 and (tmp_path / "v_pc.ply").is_file()
    assert "cells known" in out


def test_imu_scoring(tmp_path):
    run_example("imu_scoring", tmp_path)
    import pandas as pd

    df = pd.read_csv(tmp_path / "scores.csv")
    assert len(df) == 4000
    # the 27.5 Hz motor line is notched out: the filtered norm varies much less than the raw one
    assert df.norm_filtered.std() < 0.8 * df.norm_raw.std()
    assert df.v_imu.dropna().between(0, 1).all()


def test_find_resonances(tmp_path):
    out = run_example("find_resonances", tmp_path)
    import yaml

    bands = yaml.safe_load((tmp_path / "notch.yaml").read_text())["imu"]["notch_bands"]
    assert len(bands) == 1 and bands[0][0] == pytest.approx(27.5, abs=0.3)
    assert "11.0 Hz" in out  # the terrain line seen only while moving is kept


def test_export_nav2(tmp_path):
    out = run_example("export_nav2", tmp_path)
    assert "loads back the same costs: True" in out
    from roughsense.io.export import read_bag_costmaps, read_nav2

    m = read_nav2(tmp_path / "nav2" / "site.yaml")
    assert m.mode == "raw" and m.resolution == 0.25
    gm = read_bag_costmaps(tmp_path / "gridmap_bag")["/roughsense/grid_map"]
    assert "v_pc" in gm and "z" in gm


def test_render_3d(tmp_path):
    run_example("render_3d", tmp_path)
    from PIL import Image

    for name in ("oblique", "top", "cloud"):
        img = np.asarray(Image.open(tmp_path / f"{name}.png").convert("RGB"))
        assert img.shape == (600, 960, 3)
        view = img[:, :700].reshape(-1, 3).astype(int)
        dark = np.all(np.abs(view - [68, 1, 84]) < 40, axis=1).mean()  # smooth ground: dark viridis
        assert dark > 0.05, name


@pytest.mark.slow
def test_full_run(tmp_path):
    run_example("full_run", tmp_path, "--duration", "25")
    s = json.loads((tmp_path / "run" / "eval_summary.json").read_text())
    assert s["overall"]["n"] > 0
    assert (tmp_path / "run" / "view_v_corrected.png").is_file()
    assert (tmp_path / "run" / "nav2_v_corrected.yaml").is_file()
