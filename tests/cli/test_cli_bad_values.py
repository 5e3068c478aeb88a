"""Bad values on the command line and in files (issue 14 item 6): one line on stderr, exit 2, no
traceback."""

from __future__ import annotations

import pytest

from roughsense.cli import main
from roughsense.io.clouds import write_cloud
from tests.conftest import noisy_plane


@pytest.fixture
def ply(tmp_path):
    p = tmp_path / "m.ply"
    write_cloud(p, noisy_plane(20, 2.0, 0.01, seed=1))
    return p


def _fails(capsys, *argv) -> str:
    code = main(list(map(str, argv)))
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("bad", ["nan", "inf", "1e300", "NaN"])
def test_pose_not_finite_or_absurd(ply, tmp_path, capsys, bad):
    line = _fails(capsys, "map", ply, "--pose", "0", bad, "0", "-o", tmp_path / "out")
    assert "--pose Y" in line and "finite coordinate" in line
    assert not (tmp_path / "out").exists()


def test_config_not_utf8(ply, tmp_path, capsys):
    c = tmp_path / "c.yaml"
    c.write_bytes(b"grid:\n  resolution: \xff\n")
    line = _fails(capsys, "map", ply, "--config", c, "-o", tmp_path / "out")
    assert str(c) in line and "UTF-8" in line


def test_tiny_resolution(ply, tmp_path, capsys):
    c = tmp_path / "c.yaml"
    c.write_text("grid:\n  resolution: 1.0e-6\n")
    line = _fails(capsys, "map", ply, "--config", c, "-o", tmp_path / "out")
    assert "grid.resolution" in line and "cells" in line


def test_huge_seed(ply, tmp_path, capsys):
    c = tmp_path / "c.yaml"
    c.write_text("roughness:\n  seed: " + "9" * 400 + "\n")
    line = _fails(capsys, "map", ply, "--config", c, "-o", tmp_path / "out")
    assert "roughness.seed" in line and len(line) < 400


def test_far_point_mapped_block_sparse(tmp_path, capsys):
    import numpy as np

    pts = np.vstack([noisy_plane(20, 3.0, 0.01, seed=2), [[1000.0, 1000.0, 0.0]]])
    p = write_cloud(tmp_path / "far.ply", pts)
    assert main(["map", str(p), "-o", str(tmp_path / "out")]) == 0  # tests/cli/test_cli_sparse_map.py
    assert "block-sparse" in capsys.readouterr().out and (tmp_path / "out" / "far_costmap.tiles").is_dir()


def test_far_point_at_3km_on_a_line_is_small_enough(tmp_path, capsys):
    import numpy as np

    pts = np.vstack([noisy_plane(20, 3.0, 0.01, seed=2), [[3000.0, 1.0, 0.0]]])
    p = write_cloud(tmp_path / "far.ply", pts)
    assert main(["map", str(p), "-o", str(tmp_path / "out")]) == 0


def test_output_naming_an_existing_file(ply, tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep me")
    for out in (f, f / "sub"):
        line = _fails(capsys, "map", ply, "-o", out)
        assert str(f) in line and "existing file" in line
    assert f.read_text() == "keep me"


def test_save_costmap_under_a_file(tmp_path):
    import numpy as np

    from roughsense.core.costmap import CostMap
    from roughsense.core.grid import GridGeometry
    from roughsense.errors import InputFileError
    from roughsense.io.costmap_file import save_costmap

    f = tmp_path / "afile"
    f.write_text("x")
    cm = CostMap(GridGeometry(0.25, (0, 0), (1, 1)), {"v_pc": np.zeros((1, 1), np.float32)}, {})
    with pytest.raises(InputFileError, match="is an existing file"):
        save_costmap(cm, f / "c.npz")


@pytest.mark.parametrize("kind", ["laughs", "deep", "alias_value"])
def test_hostile_yaml(ply, tmp_path, capsys, kind):
    c = tmp_path / "c.yaml"
    if kind == "deep":
        c.write_text("grid: " + "[" * 3000 + "]" * 3000 + "\n")
    else:
        lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
        prev, names = "a", "bcdefghi" if kind == "laughs" else "bcd"
        for name in names:
            lines.append(f"k{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
            prev = name
        c.write_text("grid:\n" + "\n".join("  " + x for x in lines) + f"\n  resolution: *{prev}\n")
    line = _fails(capsys, "map", ply, "--config", c, "-o", tmp_path / "out")
    assert str(c) in line and len(line) < 600
