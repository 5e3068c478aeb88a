"""`roughsense map` end to end, and its answers to bad input (one line, exit 2, no traceback)."""

import numpy as np
import pytest

from roughsense.cli import main
from roughsense.io.clouds import write_cloud
from roughsense.io.costmap_file import load_costmap
from tests.conftest import noisy_plane


@pytest.fixture
def ply(tmp_path):
    return write_cloud(tmp_path / "site.ply", noisy_plane(60, 3.0, 0.01, seed=1))


def run(capsys, *argv):
    code = main(list(map(str, argv)))
    out, err = capsys.readouterr()
    return code, out, err


def test_map_whole_writes_outputs(ply, tmp_path, capsys):
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "map", ply, "-o", out)
    assert code == 0, err
    for name in ("site_costmap.npz", "site_v_pc.png", "site_v_pc.ply", "config.yaml"):
        assert (out / name).is_file()
    cm = load_costmap(out / "site_costmap.npz")
    assert cm.geometry.shape == (12, 12)
    assert np.nanmedian(cm["v_pc_raw"]) == pytest.approx(0.01, rel=0.1)
    assert "144 known" in stdout and "median" in stdout


def test_map_window_with_config(ply, tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("grid:\n  window: 1.0\n")
    code, stdout, err = run(
        capsys, "map", ply, "--pose", 1.5, 1.5, 0.0, "--config", cfg, "-o", tmp_path / "w"
    )
    assert code == 0, err
    cm = load_costmap(tmp_path / "w" / "site_costmap.npz")
    assert cm.geometry.shape == (5, 5)
    assert "window: 1.0" in (tmp_path / "w" / "config.yaml").read_text()


def write_bytes(path, data):
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(
    "maker,match",
    [
        (lambda d: d / "missing.ply", "does not exist"),
        (lambda d: write_bytes(d / "x.txt", b"1 2 3\n"), "unsupported point-cloud extension"),
        (lambda d: write_bytes(d / "empty.ply", b""), "empty"),
        (lambda d: write_bytes(d / "junk.ply", np.random.default_rng(0).bytes(2000)), "not a PLY"),
        (
            lambda d: write_bytes(d / "junk.pcd", b"hello world\nthis is no pcd\n"),
            "could not be read as a point cloud",
        ),
        (
            lambda d: write_bytes(
                d / "zero.ply",
                b"ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\n"
                b"property float y\nproperty float z\nend_header\n",
            ),
            "no points",
        ),
        (lambda d: d, "is a folder"),
    ],
)
def test_bad_files_one_line_exit_2(tmp_path, capsys, maker, match):
    code, out, err = run(capsys, "map", maker(tmp_path), "-o", tmp_path / "o")
    assert code == 2
    assert err.startswith("error: ") and match in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_nan_points_dropped_and_counted(tmp_path, capsys):
    pts = noisy_plane(40, 2.0, 0.01, seed=2)
    pts[::100] = np.nan
    pts[1::100, 2] = np.inf
    p = write_cloud(tmp_path / "nan.ply", pts)
    with pytest.warns(UserWarning, match=r"dropped \d+ of \d+ points"):
        code, out, err = run(capsys, "map", p, "-o", tmp_path / "o")
    assert code == 0
    n_bad = len(range(0, len(pts), 100)) + len(range(1, len(pts), 100))
    assert f"({n_bad} dropped)" in out


def test_all_points_outside_window(ply, tmp_path, capsys):
    code, out, err = run(capsys, "map", ply, "--pose", 50, 50, 0, "-o", tmp_path / "o")
    assert code == 2 and "no point" in err and "window" in err


def test_bad_config_value(ply, tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text("grid:\n  resolution: -1\n")
    code, out, err = run(capsys, "map", ply, "--config", cfg)
    assert code == 2 and "grid.resolution" in err


def test_every_cell_degenerate_is_reported(tmp_path, capsys):
    line = np.c_[np.linspace(0, 2, 400), np.linspace(0, 2, 400) * 0 + 0.1, np.zeros(400)]
    p = write_cloud(tmp_path / "line.ply", line)
    with pytest.warns(UserWarning, match="degenerate"):
        code, out, err = run(capsys, "map", p, "-o", tmp_path / "o")
    assert code == 2 and "no cell could be fitted" in err and "degenerate" in err
