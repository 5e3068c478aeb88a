"""Every script in examples/ runs from a clean folder and produces what it says."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from .conftest import REPO

EXAMPLES = REPO / "examples"


def run_example(name: str, out: Path) -> str:
    env = dict(os.environ, ROUGHSENSE_PROGRESS="0")
    p = subprocess.run([sys.executable, str(EXAMPLES / f"{name}.py"), "--out", str(out)], capture_output=True,
                       text=True, env=env, cwd=REPO, timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout


def test_every_example_is_tested():
    scripts = {p.stem for p in EXAMPLES.glob("*.py") if not p.stem.startswith("_")}
    assert scripts == {"map_from_ply", "score_imu", "find_resonances", "export_nav2", "render_3d", "full_run"}


def test_map_from_ply(tmp_path):
    from roughsense.costmap import CostMap

    text = run_example("map_from_ply", tmp_path)
    cm = CostMap.load(tmp_path / "site_costmap.npz")
    half = cm.geometry.nx // 2
    assert np.nanmedian(cm["v_pc"][:, half:]) > 3 * np.nanmedian(cm["v_pc"][:, :half])
    assert (tmp_path / "site_v_pc.png").is_file() and (tmp_path / "site_v_pc.ply").is_file()
    assert "window around (6, 6): (21, 21) cells" in text


def test_score_imu(tmp_path):
    import pandas as pd

    run_example("score_imu", tmp_path)
    df = pd.read_csv(tmp_path / "v_imu.csv")
    assert len(df) == 6000 and df["v_imu"].dropna().between(0, 1).all()
    assert (tmp_path / "v_imu.png").stat().st_size > 10_000


def test_find_resonances(tmp_path):
    from roughsense.config import load_config

    run_example("find_resonances", tmp_path)
    bands = load_config(tmp_path / "notch_bands.yaml").imu.notch_bands
    assert len(bands) == 1 and abs(bands[0][0] - 27.5) < 0.5


def test_export_nav2(tmp_path):
    text = run_example("export_nav2", tmp_path)
    assert "max |cost difference| = 0" in text
    assert (tmp_path / "vibration.yaml").is_file() and (tmp_path / "gridmap_bag").exists()


def test_render_3d(tmp_path):
    from PIL import Image

    run_example("render_3d", tmp_path)
    img = np.asarray(Image.open(tmp_path / "v_pc_3d.png").convert("RGB"))
    assert img.shape == (640, 960, 3)
    assert (img.std(axis=2) > 10).mean() > 0.05  # coloured cells, not a blank frame


@pytest.mark.slow
def test_full_run(tmp_path):
    text = run_example("full_run", tmp_path)
    assert "updates" in text and "mean error" in text
    for name in ("costmap.npz", "maps.png", "updates.csv", "eval_error_vs_distance.png", "eval_bands.png"):
        assert (tmp_path / "run" / name).is_file(), name
