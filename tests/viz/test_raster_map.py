"""The map figure drawn with NumPy + Pillow (roughsense.viz.raster_map): its ticks (hand-computed),
its cell colours (matplotlib's own colour bytes, an independent method), its hatching of the
unknown cells, and when plot_costmap falls back to matplotlib."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.viz import raster_map
from roughsense.viz.raster_map import can_draw, nice_ticks, raster, tick_label, write_layer_png

pytestmark = pytest.mark.skipif(raster_map.font_path() is None, reason="no DejaVu Sans font")


def _map(ny=6, nx=8) -> CostMap:
    g = GridGeometry(0.25, (-4, 10), (ny, nx), frame="map")
    v = np.linspace(0, 1, g.size, dtype=np.float32).reshape(g.shape)
    v[2, 3] = np.nan
    return CostMap(g, {"v_pc": v, "z": np.zeros(g.shape, np.float32)})


@pytest.mark.parametrize(
    ("lo", "hi", "nbins", "ticks", "decimals"),
    [
        (-24.75, 128.75, 9, list(range(-20, 121, 20)), 0),  # raw step 17.1 -> 20
        (-33.25, 36.0, 9, [-30, -20, -10, 0, 10, 20, 30], 0),  # raw 7.7 -> 10
        (0.0, 1.0, 9, [0.0, 0.2, 0.4, 0.6, 0.8, 1.0], 1),  # raw 0.111 -> 0.2
        (0.0, 0.9, 4, [0.0, 0.25, 0.5, 0.75], 2),  # raw 0.225 -> 0.25
        (0.0, 2.3, 9, [0.0, 0.5, 1.0, 1.5, 2.0], 1),  # raw 0.256 -> 0.5 (0.25 is too small)
    ],
)
def test_nice_ticks_hand_computed(lo, hi, nbins, ticks, decimals):
    t, d = nice_ticks(lo, hi, nbins)
    np.testing.assert_allclose(t, ticks, atol=1e-12)
    assert d == decimals


def test_tick_labels_use_the_typographic_minus():
    assert tick_label(-20.0, 0) == "\u221220"
    assert tick_label(0.4, 1) == "0.4"
    assert tick_label(-1e-13, 1) == "0.0"  # no "-0.0"


def test_cell_colours_are_matplotlibs_bytes():
    from matplotlib import colormaps

    cm = _map()
    v = cm["v_pc"]
    pix = raster(v, 0.0, 1.0, 80, 60, "viridis")  # 10 x 10 pixels per cell, origin lower
    want = colormaps["viridis"](np.nan_to_num(v.astype(np.float64)), bytes=True)[..., :3]
    for r in range(6):
        for c in range(8):
            got = pix[(5 - r) * 10 + 5, c * 10 + 5]
            if np.isfinite(v[r, c]):
                assert tuple(got) == tuple(want[r, c]), (r, c)
            else:  # hatched grey: the unknown colour or darker (a hatch line), grey either way
                block = pix[(5 - r) * 10 : (6 - r) * 10, c * 10 : (c + 1) * 10]
                assert (block[..., 0] == block[..., 1]).all() and (block[..., 1] == block[..., 2]).all()
                assert block.max() == 217 and block.min() < 100


def test_png_written_with_every_part(tmp_path):
    cm = _map(40, 120)  # a wide strip
    p = write_layer_png(cm, "v_pc", tmp_path / "m.png")
    im = Image.open(p)
    assert im.format == "PNG" and im.mode == "RGB"
    assert im.info["dpi"] == pytest.approx((130, 130), abs=0.01)
    a = np.asarray(im)
    assert 700 < a.shape[1] < 1700 and 150 < a.shape[0] < 900
    # the margin is white all round (content + the 0.1 in pad), the raster's colours are inside
    assert (a[:5] == 255).all() and (a[-5:] == 255).all() and (a[:, :5] == 255).all()
    from roughsense.io.colormap import colormap_lut

    top = tuple((colormap_lut()[255] * 255).astype(np.uint8))
    assert (a == top).all(axis=2).sum() > 50  # the yellow end: in the map and the colour bar


def test_plot_costmap_uses_it_and_falls_back_for_marks(tmp_path):
    from roughsense.viz.maps import plot_costmap

    cm = _map()
    assert can_draw(cm, "v_pc")
    assert not can_draw(cm, "v_pc", path_xy=np.zeros((2, 2)))
    obs = np.zeros(cm.geometry.shape, np.float32)
    obs[1, 1] = 1
    marked = CostMap(cm.geometry, {**cm.layers, "observed": obs})
    assert not can_draw(marked, "v_pc")  # observed cells are outlined: matplotlib draws it
    p = plot_costmap(cm, "v_pc", path=tmp_path / "a.png")
    assert Image.open(p).info.get("Software", "").startswith("RoughSense")
    q = plot_costmap(marked, "v_pc", path=tmp_path / "b.png")
    assert Image.open(q).info.get("Software", "").startswith("Matplotlib")
