"""``map_cloud`` of a map with far points (issue 14 item 2): mapped block-sparse, the map's cells
as without the far points, the arrays held sized by the occupied cells; a non-Earth coordinate
dropped and counted; a window fitted from its own cells; the tiled path likewise."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from roughsense.app.mapping import map_cloud
from roughsense.config import Config
from roughsense.core.blocks import BlockCostMap
from roughsense.core.costmap import CostMap
from roughsense.errors import CostMapError, PointCloudError
from roughsense.io.costmap_tiles import TiledCostMap, load_tiled_costmap, save_block_costmap
from tests.conftest import noisy_plane

CFG = Config()


@pytest.fixture(scope="module")
def base():
    return noisy_plane(20, 8.0, 0.02, seed=3)  # 20,480 points


@pytest.fixture(scope="module")
def ref(base):
    return map_cloud(base, CFG, progress=False)


@pytest.mark.parametrize("far", [1000.0, 3000.0, 100_000.0])
def test_far_point_mapped_block_sparse(base, ref, far):
    res = map_cloud(np.vstack([base, [[far, far, 0.0]]]), CFG, progress=False)
    assert res.sparse and isinstance(res.costmap, BlockCostMap) and res.roughness is None
    bcm = res.costmap
    assert bcm.n_blocks == 2 and bcm.stored_cells <= 2 * 256 * 256
    assert bcm.geometry.size > 1.5e7  # the rectangle: 16e6 cells at 1 km ... 1.6e11 at 100 km
    assert bcm.nbytes == 44 * bcm.stored_cells
    np.testing.assert_array_equal(bcm.read(geometry=ref.costmap.geometry)["v_pc"], ref.costmap["v_pc"])
    s = res.summary()
    assert s["points"] == 20481 and s["known"] == ref.summary()["known"] and s["blocks"] == 2
    assert bcm.meta["mode"] == "whole" and bcm.meta["block_sparse"]


def test_bit_flipped_coordinate_is_dropped_and_counted(base, ref):
    pts = np.vstack([base, [[1e30, 2.0, 0.1]], [[3.0, -4e12, 0.0]]])
    with pytest.warns(UserWarning, match=r"dropped 2 of 20482 points .* beyond ±1e\+08 m"):
        res = map_cloud(pts, CFG, progress=False)
    assert not res.sparse and res.n_dropped == 2 and res.n_points == 20480
    assert res.costmap.geometry == ref.costmap.geometry
    np.testing.assert_array_equal(res.costmap["v_pc"], ref.costmap["v_pc"])


def test_window_with_a_far_point_is_the_window_without_it(base):
    pose = (4.1, 3.9, 0.0)
    want = map_cloud(base, CFG, pose=pose, progress=False)
    got = map_cloud(np.vstack([base, [[5e4, -5e4, 0.0]]]), CFG, pose=pose, progress=False)
    assert isinstance(got.costmap, CostMap) and got.costmap.geometry == want.costmap.geometry
    for n in want.costmap.names:
        np.testing.assert_array_equal(got.costmap[n], want.costmap[n], err_msg=n)
    assert got.n_points == 20481
    with pytest.raises(PointCloudError, match="no point of the cloud"):
        map_cloud(np.vstack([base, [[5e4, -5e4, 0.0]]]), CFG, pose=(900.0, 0.0, 0.0), progress=False)


def test_saved_and_read_back(base, tmp_path):
    far = np.vstack([base, noisy_plane(20, 2.0, 0.05, seed=9) + [3000.0, 3000.0, 1.0], [[1e5, 1e5, 0.0]]])
    res = map_cloud(far, CFG, progress=False)
    bcm = res.costmap
    folder = save_block_costmap(bcm, tmp_path / "m_costmap.tiles")
    tm = TiledCostMap(folder)
    assert tm.block_sparse and len(tm.tiles) == 3 and len(tm.known_tiles()) == 2
    assert [len(p) for p in tm.groups()] == [1, 1]
    assert {t.points for t in tm.tiles} == {20480, 1280, 1}
    # a region reads back what the blocks hold
    box = (2999.0, 2999.0, 3003.0, 3003.0)
    a, b = tm.read(bbox=box), bcm.read(bbox=box)
    for n in bcm.names:
        np.testing.assert_array_equal(a[n], b[n], err_msg=n)
    # whole: the two known parts are 3 km apart: more cells than one grid takes -> one line
    with pytest.raises(CostMapError) as e:
        load_tiled_costmap(folder)
    msg = str(e.value)
    assert "\n" not in msg and "2 separate part(s)" in msg and "x 3000.0..3002.0 m, y 3000.0..3002.0 m" in msg
    # one known part (the lone far point has no value): its region, with a warning
    near = save_block_costmap(
        map_cloud(np.vstack([base, [[1e5, 1e5, 0.0]]]), CFG).costmap, tmp_path / "n.tiles"
    )
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        cm = load_tiled_costmap(near)
    assert any("1 tile(s) without a known cell left out" in str(x.message) for x in w)
    assert cm.geometry.shape == (36, 36)  # 32 x 32 known cells + 1 m, clipped at the map's edge
    assert np.isfinite(cm["v_pc"]).sum() == 1024


def test_a_killed_writers_staging_folder_is_removed_by_the_next_save(base, tmp_path):
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()  # a pid that no longer runs
    stale = tmp_path / f".m.tiles.{p.pid}.partial"
    stale.mkdir()
    (stale / "tile_0_0.npz").write_bytes(b"half")
    alive = tmp_path / ".m.tiles.1.partial"  # pid 1 runs: another writer's, left alone
    alive.mkdir()
    res = map_cloud(np.vstack([base, [[1e5, 1e5, 0.0]]]), CFG, progress=False)
    save_block_costmap(res.costmap, tmp_path / "m.tiles")
    assert not stale.exists() and alive.exists()
    assert sorted(x.name for x in tmp_path.iterdir()) == [".m.tiles.1.partial", "m.tiles"]
