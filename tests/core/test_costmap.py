import numpy as np
import pytest

from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import CostMapError


def make_map():
    g = GridGeometry(0.25, (-4, 10), (6, 8), frame="map")
    v = np.linspace(0, 1, g.size, dtype=np.float32).reshape(g.shape)
    v[2, 3] = np.nan
    z = np.full(g.shape, 0.5, np.float32)
    return CostMap(g, {"v_pc": v, "z": z}, meta={"source": "unit", "pose": [1.0, 2.0, 0.0]})


def test_layer_shape_checked_and_missing_layer_named():
    cm = make_map()
    with pytest.raises(CostMapError, match="shape"):
        cm["bad"] = np.zeros((2, 2))
    with pytest.raises(CostMapError, match="no layer 'v_imu'"):
        cm["v_imu"]


def test_merge_grows_and_keeps_known_values():
    g1 = GridGeometry(0.25, (0, 0), (2, 2))
    a = CostMap(g1, {"v_pc": np.ones((2, 2))})
    g2 = GridGeometry(0.25, (1, 1), (2, 2))
    b = CostMap(g2, {"v_pc": np.array([[np.nan, 2.0], [3.0, 4.0]])})
    m = a.merge(b)
    assert m.geometry == GridGeometry(0.25, (0, 0), (3, 3))
    expect = np.array([[1, 1, np.nan], [1, 1, 2], [np.nan, 3, 4]], np.float32)
    np.testing.assert_array_equal(m["v_pc"], expect)


def test_dataframe_one_row_per_cell():
    cm = make_map()
    df = cm.to_dataframe()
    assert len(df) == cm.geometry.size
    row = df[(df.kx == -4 + 3) & (df.ky == 10 + 2)].iloc[0]
    assert np.isnan(row.v_pc) and row.x == pytest.approx((-1 + 0.5) * 0.25)
    assert len(cm.to_dataframe(known_only="v_pc")) == cm.geometry.size - 1


def test_png_and_ply(tmp_path):
    import open3d as o3d

    from roughsense.io.costmap_ply import write_costmap_ply
    from roughsense.viz.maps import plot_costmap

    cm = make_map()
    png = plot_costmap(cm, path=tmp_path / "m.png")
    assert png.stat().st_size > 5000
    ply = write_costmap_ply(cm, tmp_path / "m.ply")
    mesh = o3d.io.read_triangle_mesh(str(ply))
    assert len(mesh.triangles) == 2 * cm.geometry.size  # unknown cells are drawn grey, not dropped
    cols = np.asarray(mesh.vertex_colors)
    grey = np.all(np.isclose(cols, 0.75, atol=0.01), axis=1)
    assert grey.sum() == 4  # the one unknown cell's 4 vertices
    verts = np.asarray(mesh.vertices)
    assert np.allclose(verts[:, 2], 0.5)
