"""The cost-map PLY written with NumPy: Open3D reads it back exactly as the mesh Open3D itself
writes, the header and sizes are those of the format, and colours / normals are the expected ones."""

import numpy as np
import pytest

from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import CostMapError
from roughsense.io.costmap_ply import (
    FACE_DTYPE,
    VERTEX_DTYPE,
    color_bytes,
    costmap_mesh,
    quad_normals,
    write_costmap_ply,
)


def _map(seed=0, shape=(7, 9)):
    rng = np.random.default_rng(seed)
    g = GridGeometry(0.25, (-3, 5), shape[::-1], frame="map")
    v = rng.uniform(0, 1, g.shape).astype(np.float32)
    v[rng.random(g.shape) < 0.2] = np.nan
    z = rng.normal(0.3, 0.2, g.shape).astype(np.float32)
    z[0, :2] = np.nan  # cells without a height are left out
    return CostMap(g, {"v_pc": v, "z": z, "rmse": rng.uniform(0.0, 0.05, g.shape).astype(np.float32)})


def _arrays(mesh):
    return {
        k: np.asarray(getattr(mesh, k)) for k in ("vertices", "triangles", "vertex_colors", "vertex_normals")
    }


@pytest.mark.parametrize("layer", ["v_pc", "rmse"])
def test_open3d_reads_it_back_as_its_own_writer_writes_it(tmp_path, layer):
    import open3d as o3d

    cm = _map()
    ours = write_costmap_ply(cm, tmp_path / "ours.ply", layer)
    ref = costmap_mesh(cm, layer)
    ref.compute_vertex_normals()  # Open3D's own normals, not ours
    assert o3d.io.write_triangle_mesh(str(tmp_path / "o3d.ply"), ref, write_ascii=False)
    a = _arrays(o3d.io.read_triangle_mesh(str(ours)))
    b = _arrays(o3d.io.read_triangle_mesh(str(tmp_path / "o3d.ply")))
    for k in a:
        assert a[k].shape == b[k].shape and np.array_equal(a[k], b[k]), k
    # the bytes after the header are Open3D's too
    body = [p.read_bytes().split(b"end_header\n", 1)[1] for p in (ours, tmp_path / "o3d.ply")]
    assert body[0] == body[1]


def test_header_sizes_and_values(tmp_path):
    cm = _map(1, (3, 4))
    p = write_costmap_ply(cm, tmp_path / "m.ply")
    raw = p.read_bytes()
    head, body = raw.split(b"end_header\n", 1)
    n_cells = int(np.isfinite(cm["z"]).sum())  # unknown values are drawn grey, not dropped
    nv, nf = 4 * n_cells, 2 * n_cells
    assert f"element vertex {nv}\n".encode() in head and f"element face {nf}\n".encode() in head
    assert head.startswith(b"ply\nformat binary_little_endian 1.0\n")
    assert len(body) == nv * 51 + nf * 13 == nv * VERTEX_DTYPE.itemsize + nf * FACE_DTYPE.itemsize
    v = np.frombuffer(body, VERTEX_DTYPE, nv)
    f = np.frombuffer(body, FACE_DTYPE, nf, offset=nv * 51)
    # first kept cell: row 0, col 2 (cols 0, 1 of row 0 have no height); corners counter-clockwise
    x0, y0 = (-3 + 2 + 0.5) * 0.25, (5 + 0.5) * 0.25
    np.testing.assert_array_equal(v["x"][:4], x0 + np.array([-1, 1, 1, -1]) * 0.125)
    np.testing.assert_array_equal(v["y"][:4], y0 + np.array([-1, -1, 1, 1]) * 0.125)
    assert np.all(v["z"][:4] == np.float64(cm["z"][0, 2]))
    assert np.all(v["nz"] == 1.0) and not v["nx"].any() and not v["ny"].any()  # flat cells face up
    np.testing.assert_array_equal(f["n"], 3)
    np.testing.assert_array_equal(f["v"][:2], [[0, 1, 2], [0, 2, 3]])
    # colour of a known cell: viridis of its value, rounded as Open3D rounds
    from matplotlib import colormaps

    val = cm["v_pc"][np.isfinite(cm["z"])]
    rgb = np.stack([v["red"], v["green"], v["blue"]], axis=1)[::4]
    k = np.isfinite(val)
    expect = np.floor(colormaps["viridis"](val[k].astype(np.float64))[:, :3] * 255 + 0.5)
    np.testing.assert_array_equal(rgb[k], expect)
    np.testing.assert_array_equal(rgb[~k], 191)  # 0.75 * 255 = 191.25 -> 191


def test_cell_normals_are_those_of_their_quads():
    from roughsense.core.mesh import cell_quads
    from roughsense.io.costmap_ply import cell_mesh

    cm = _map(2)
    m = cell_mesh(cm)
    g, keep = cm.geometry, np.isfinite(cm["z"])
    xc, yc = g.centers()
    q = cell_quads(xc[keep], yc[keep], cm["z"][keep].astype(np.float64), g.resolution / 2)
    np.testing.assert_array_equal(m.normals, np.repeat(quad_normals(q), 4, axis=0))


def test_color_rounding_and_normals_by_hand():
    np.testing.assert_array_equal(
        color_bytes([[0.0, 1.0, 0.5], [-0.2, 1.3, 2.5 / 255]]), [[0, 255, 128], [0, 255, 3]]
    )
    tilted = np.array([[[0, 0, 0], [1, 0, 1], [1, 1, 1], [0, 1, 0]]], float)  # z = x: normal (-1, 0, 1)/sqrt2
    np.testing.assert_allclose(quad_normals(tilted), [[-(0.5**0.5), 0.0, 0.5**0.5]], atol=1e-15)


def test_nothing_to_draw_is_one_line_error(tmp_path):
    g = GridGeometry(0.25, (0, 0), (2, 2))
    cm = CostMap(g, {"v_pc": np.ones((2, 2), np.float32), "z": np.full((2, 2), np.nan, np.float32)})
    with pytest.raises(CostMapError, match="no cell with a height"):
        write_costmap_ply(cm, tmp_path / "m.ply")
    assert not (tmp_path / "m.ply").exists()
