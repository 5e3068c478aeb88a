"""``roughsense map`` of a map with far points end to end (issue 14 item 2): the block-sparse
tiles folder, its PNG and PLY, then ``export`` of the result; the tiled (Dask) path drops a
bit-flipped coordinate and draws the main part."""

from __future__ import annotations

import json

import numpy as np
import pytest

from roughsense.cli import main
from roughsense.io.clouds import write_cloud
from roughsense.io.costmap_tiles import TiledCostMap
from tests.conftest import noisy_plane


@pytest.fixture(scope="module")
def far_ply(tmp_path_factory):
    d = tmp_path_factory.mktemp("sparse_cli")
    pts = np.vstack([noisy_plane(20, 8.0, 0.02, seed=3), [[1e5, -1e5, 0.0]], [[2.0, 1e30, 0.0]]])
    return write_cloud(d / "far.ply", pts)


def test_map_far_point_writes_the_block_sparse_outputs(far_ply, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.warns(UserWarning, match=r"dropped 1 of 20482 points with a coordinate beyond ±1e\+08 m"):
        assert main(["map", str(far_ply), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    assert (
        "20481 points (1 dropped)" in cap.out
        and "block-sparse" in cap.out
        and "2 blocks of 256 x 256" in cap.out
    )
    folder = out / "far_costmap.tiles"
    index = json.loads((folder / "index.json").read_text())
    assert index["made"]["block_sparse"] and len(index["tiles"]) == 2
    assert sorted(p.name for p in folder.iterdir()) == ["index.json", "tile_0_0.npz", "tile_1562_-1563.npz"]
    assert not (out / "far_costmap.npz").exists()
    # the PLY holds the 32 x 32 known cells (4 vertices each), the PNG is drawn
    import open3d as o3d

    mesh = o3d.io.read_triangle_mesh(str(out / "far_v_pc.ply"))
    assert len(mesh.vertices) == 4 * 32 * 32
    assert (out / "far_v_pc.png").stat().st_size > 10_000
    # export reads the region of the known cells (32 x 32 + 1 m, clipped at the map's corner)
    csv = tmp_path / "cells.csv"
    with pytest.warns(UserWarning, match="without a known cell left out"):
        assert main(["export", str(out), "-f", "csv", "-o", str(csv)]) == 0
    import pandas as pd

    df = pd.read_csv(csv)
    assert int(np.isfinite(df["v_pc"]).sum()) == 1024


def test_tiled_path_drops_a_non_earth_coordinate(far_ply, tmp_path):
    from distributed import Client

    from roughsense.app.tiles import map_tiled
    from roughsense.config import Config
    from roughsense.viz.sparse_map import plot_tiled_costmap

    client = Client(processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None)
    with client as c, pytest.warns(UserWarning, match="dropped 1 points"):
        res = map_tiled(far_ply, Config(), outdir=tmp_path, tile_size=16.0, client=c, progress=False)
    assert res.n_dropped == 1 and res.n_points == 20481 and len(res.tiles) == 2 and res.costmap is None
    tm = TiledCostMap(res.tiles_path)
    assert len(tm.known_tiles()) == 1 and tm.known_tiles()[0].known.shape == (32, 32)
    png = plot_tiled_costmap(tm, "v_pc", tmp_path / "ov.png")
    assert png.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("key", "value", "want"),
    [
        ("resolution", "1.0e-4", "grid.resolution = 0.0001 m: expected >= 0.001 m"),
        (
            "coarse_factor",
            "64",
            "grid.coarse_factor = 64: expected at most 16 (a coarse fill cell of 4.1e+03 cells",
        ),
    ],
)
def test_lattice_settings_refused_at_config_time_with_the_estimate(
    far_ply, tmp_path, capsys, key, value, want
):
    c = tmp_path / "c.yaml"
    window = "0.01" if key == "resolution" else "5.0"  # a window small enough to pass its own check
    c.write_text(f"grid:\n  {key}: {value}\n  window: {window}\n")
    assert main(["map", str(far_ply), "--config", str(c), "-o", str(tmp_path / "out")]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and want in err[0] and "GB" in err[0], err
    assert not (tmp_path / "out").exists()


def test_dense_and_sparse_runs_into_one_folder_replace_each_other(tmp_path):
    base = noisy_plane(20, 3.0, 0.01, seed=2)
    ply = tmp_path / "m.ply"
    out = tmp_path / "out"
    write_cloud(ply, np.vstack([base, [[2000.0, 2000.0, 0.0]]]))
    assert main(["-q", "map", str(ply), "-o", str(out)]) == 0
    assert (out / "m_costmap.tiles" / "index.json").is_file() and not (out / "m_costmap.npz").exists()
    write_cloud(ply, base)
    assert main(["-q", "map", str(ply), "-o", str(out)]) == 0
    assert (out / "m_costmap.npz").is_file() and not (out / "m_costmap.tiles").exists()
    write_cloud(ply, np.vstack([base, [[2000.0, 2000.0, 0.0]]]))
    assert main(["-q", "map", str(ply), "-o", str(out)]) == 0
    assert not (out / "m_costmap.npz").exists()
    assert sorted(p.name for p in out.iterdir() if p.name.startswith(".")) == []  # no staging left


def test_view_of_a_block_sparse_map_and_export_of_parts_too_far_apart(far_ply, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.warns(UserWarning):
        assert main(["-q", "map", str(far_ply), "-o", str(out)]) == 0
    png = tmp_path / "v.png"
    with pytest.warns(UserWarning, match="without a known cell left out"):
        assert main(["view", str(out), "--png", str(png), "--width", "320", "--height", "240"]) == 0
    assert png.stat().st_size > 5_000
    # two surveyed parts 3 km apart (diagonal): each is mapped, but no single grid holds both
    two = np.vstack(
        [noisy_plane(20, 3.0, 0.01, seed=2), noisy_plane(20, 2.0, 0.02, seed=4) + [3000.0, 3000.0, 0.0]]
    )
    ply = write_cloud(tmp_path / "two.ply", two)
    assert main(["-q", "map", str(ply), "-o", str(tmp_path / "two")]) == 0
    capsys.readouterr()
    assert main(["export", str(tmp_path / "two"), "-f", "nav2", "-o", str(tmp_path / "nav2" / "m")]) == 2
    err = [x for x in capsys.readouterr().err.splitlines() if x.strip()]
    assert len(err) == 1 and "2 separate part(s)" in err[0] and "Traceback" not in err[0], err
    assert (
        TiledCostMap(tmp_path / "two" / "two_costmap.tiles").read(bbox=(2999, 2999, 3003, 3003)).geometry.size
        > 0
    )
