"""The top-down figure of one cost-map layer drawn with NumPy and Pillow, without matplotlib.

``roughsense map`` writes one PNG per run; importing matplotlib and drawing that figure with it
cost ~0.5 s of CPU, more than fitting a 4M-point map. This module draws the same figure (the
layout of :func:`roughsense.viz.maps.plot_costmap` at :data:`~roughsense.viz.figures.DPI`: the
layer over the hatched grey of the unknown cells, axes with ticks in metres and the frame's
name, a colour bar with the layer's label, a two-line title, the legend of the unknown cells)
from the cell values directly: the raster is the cells' colours repeated to pixels (nearest,
as ``imshow(interpolation="nearest")``), the colours are the colour map's table
(:mod:`roughsense.io.colormap`, the bytes matplotlib gives), text is DejaVu Sans (the font
matplotlib ships, found without importing it) rendered by FreeType.

:func:`can_draw` says which figures it draws (a numeric layer, no driven path, no observed
cells, a font found); :func:`roughsense.viz.maps.plot_costmap` uses matplotlib for the others.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import numpy as np

from roughsense.core.layers import LAYERS, UNIT_RANGE_LAYERS, label
from roughsense.io.atomic import atomic_path
from roughsense.io.colormap import colormap_index, colormap_lut
from roughsense.viz.figures import DPI, PAD_INCHES, PNG_COMPRESS_LEVEL

PT = DPI / 72.0  # pixels per point
FIG_HEIGHT_IN = 5.2  # as plot_costmap
UNKNOWN_RGB8 = (217, 217, 217)  # viz.colors.UNKNOWN_COLOR (#d9d9d9)
HATCH_PERIOD = DPI / 9.0  # horizontal distance of the '///' hatch lines [px] (matplotlib's at this dpi)
MINUS = "\u2212"  # the typographic minus of matplotlib's tick labels
FONT_FILE = "DejaVuSans.ttf"


@lru_cache(maxsize=1)
def font_path() -> str | None:
    """DejaVu Sans: matplotlib's copy (located without importing matplotlib), else the system's."""
    import importlib.util

    candidates = []
    try:
        spec = importlib.util.find_spec("matplotlib")
    except (ImportError, ValueError):
        spec = None
    if spec is not None and spec.submodule_search_locations:
        for d in spec.submodule_search_locations:
            candidates.append(Path(d) / "mpl-data" / "fonts" / "ttf" / FONT_FILE)
    candidates.append(Path("/usr/share/fonts/truetype/dejavu") / FONT_FILE)
    for c in candidates:
        if c.is_file():
            return str(c)
    return None


@lru_cache(maxsize=8)
def _font(points: float):
    from PIL import ImageFont

    path = font_path()
    assert path is not None  # can_draw checked it
    return ImageFont.truetype(path, size=points * PT)


def may_draw(layer: str) -> bool:
    """Whether a figure of ``layer`` can be drawn here at all (before the map is known: a numeric
    layer, Pillow and the font present)."""
    import importlib.util

    spec = LAYERS.get(layer)
    return (
        spec is not None
        and not spec.categorical
        and font_path() is not None
        and importlib.util.find_spec("PIL") is not None
    )


def can_draw(costmap, layer: str, path_xy=None, **kw) -> bool:
    """Whether :func:`write_layer_png` draws this figure: a numeric (non-categorical) layer with
    a known cell, no driven path, no observed cells to outline, no other drawing options, Pillow
    and the font present."""
    if kw or path_xy is not None or layer not in costmap:
        return False
    spec = LAYERS.get(layer)
    if spec is None or spec.categorical:
        return False
    if "observed" in costmap and layer != "observed" and bool((costmap["observed"] > 0).any()):
        return False
    a = costmap[layer]
    if a.dtype.kind != "f" or not np.isfinite(a).any() or font_path() is None:
        return False
    try:
        import PIL  # noqa: F401
    except ImportError:
        return False
    return True


# ------------------------------------------------------------------------------------ ticks
def nice_ticks(lo: float, hi: float, nbins: int) -> tuple[np.ndarray, int]:
    """Ticks at multiples of the smallest step of 1, 2, 2.5, 5 x 10^k giving at most ``nbins``
    intervals over [lo, hi] (matplotlib's ``MaxNLocator`` steps), and the decimals to print."""
    span = hi - lo
    if not (span > 0 and math.isfinite(span)):
        return np.array([lo]), 0
    raw = span / max(nbins, 1)
    scale = 10.0 ** math.floor(math.log10(raw))
    step, mult = 10.0 * scale, 10.0
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * scale >= raw * (1 - 1e-9):
            step, mult = m * scale, m
            break
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    ticks = np.arange(first, last + 1) * step
    decimals = max(0, -math.floor(math.log10(step) + 1e-9)) + (1 if mult == 2.5 else 0)
    return ticks, decimals


def tick_label(v: float, decimals: int) -> str:
    s = f"{abs(v):.{decimals}f}"
    return (MINUS + s) if v < 0 and float(s) != 0.0 else s


# ------------------------------------------------------------------------------------ drawing
def hatch(h: int, w: int, base=UNKNOWN_RGB8) -> np.ndarray:
    """(h, w, 3) uint8: ``base`` under black '///' lines 1 pt wide, antialiased (a pixel's shade
    depends on x + y only: one profile, gathered)."""
    k = np.arange(h + w - 1, dtype=np.float64)
    d = np.mod(k - h, HATCH_PERIOD)
    perp = np.minimum(d, HATCH_PERIOD - d) / math.sqrt(2.0)
    keep = 1.0 - np.clip(PT * 0.5 + 0.5 - perp, 0.0, 1.0)
    prof = np.rint(np.asarray(base, np.float64)[None, :] * keep[:, None]).astype(np.uint8)
    idx = np.arange(h)[:, None] + np.arange(w)[None, :]
    return prof[idx]


def raster(values: np.ndarray, vmin: float, vmax: float, width: int, height: int, cmap: str) -> np.ndarray:
    """The layer as (height, width, 3) uint8 pixels (origin lower, nearest cell), NaN hatched."""
    ny, nx = values.shape
    a = values.astype(np.float64)
    finite = np.isfinite(a)
    t = np.zeros_like(a)
    if vmax > vmin:
        t[finite] = np.clip((a[finite] - vmin) / (vmax - vmin), 0.0, 1.0)
    lut8 = (colormap_lut(cmap) * 255).astype(np.uint8)  # matplotlib's bytes=True conversion
    cols = np.minimum(((np.arange(width) + 0.5) * nx / width).astype(np.int64), nx - 1)
    rows = ny - 1 - np.minimum(((np.arange(height) + 0.5) * ny / height).astype(np.int64), ny - 1)
    cell = lut8[colormap_index(t)]
    pix = cell[rows][:, cols]
    unknown = ~finite[rows][:, cols]
    if unknown.any():
        pix = np.where(unknown[..., None], hatch(height, width), pix)
    return pix


def _text_size(draw, text: str, font) -> tuple[int, int]:
    x0, y0, x1, y1 = draw.textbbox((0, 0), text, font=font, anchor="ls")
    return x1 - x0, y1 - y0


def _rotated_text(text: str, font, fill=(0, 0, 0)):
    """``text`` turned 90 degrees counter-clockwise, as an L mask and its colour image."""
    from PIL import Image, ImageDraw

    probe = ImageDraw.Draw(Image.new("L", (1, 1)))
    x0, y0, x1, y1 = probe.textbbox((0, 0), text, font=font, anchor="lt")
    im = Image.new("L", (x1 - x0 + 2, y1 - y0 + 2), 0)
    ImageDraw.Draw(im).text((1 - x0, 1 - y0), text, font=font, fill=255, anchor="lt")
    return im.rotate(90, expand=True)


def render_layer(costmap, layer: str = "v_pc", title: str | None = None, cmap: str = "viridis"):
    """The figure of :func:`roughsense.viz.maps.plot_costmap` as an RGB ``PIL.Image`` (cropped to
    its content + :data:`PAD_INCHES`)."""
    from PIL import Image, ImageDraw

    a = costmap[layer]
    g = costmap.geometry
    finite = a[np.isfinite(a)]
    if layer in UNIT_RANGE_LAYERS:
        vmin, vmax = 0.0, 1.0
    else:
        vmin, vmax = float(finite.min()), float(finite.max())
    x0, x1, y0, y1 = (float(v) for v in g.extent)
    ex, ey = x1 - x0, y1 - y0
    # the axes box of plot_costmap's figure (subplot 0.775 x 0.77 of it, less the colour bar's 9 %)
    fig_w = max(4.0, min(12.0, 2.0 + g.nx / max(g.ny, 1) * 5.0))
    box_w, box_h = 0.775 * 0.914 * fig_w * DPI, 0.77 * FIG_HEIGHT_IN * DPI
    if ex / ey > box_w / box_h:
        W, H = round(box_w), max(1, round(box_w * ey / ex))
    else:
        W, H = max(1, round(box_h * ex / ey)), round(box_h)
    cb_h = round(box_h)
    cb_w = max(4, round(cb_h / 20.0))
    f_tick, f_label, f_title, f_legend = _font(10), _font(10), _font(12), _font(8)
    tick_len, tick_pad, label_pad = round(3.5 * PT), round(3.5 * PT), round(4 * PT)

    scratch = ImageDraw.Draw(Image.new("RGB", (1, 1)))
    # ticks: matplotlib's tick space (x: 3 font sizes per label, y: 2), at most 9 intervals
    xt, xd = nice_ticks(x0, x1, max(1, min(9, int(W / PT // 30))))
    yt, yd = nice_ticks(y0, y1, max(1, min(9, int(H / PT // 20))))
    ct, cd = nice_ticks(vmin, vmax, max(1, min(9, int(cb_h / PT // 20))))
    xl = [tick_label(v, xd) for v in xt]
    yl = [tick_label(v, yd) for v in yt]
    cl = [tick_label(v, cd) for v in ct]
    asc, desc = f_tick.getmetrics()
    ytw = max(_text_size(scratch, s, f_tick)[0] for s in yl)
    ctw = max(_text_size(scratch, s, f_tick)[0] for s in cl)
    ylab = _rotated_text(f"y [m] ({g.frame})", f_label)
    clab = _rotated_text(label(layer), f_label)
    s = costmap.summary(layer)
    title_lines = (title or f"{label(layer)}\n{s['known']} of {s['cells']} cells known").split("\n")
    t_desc = f_title.getmetrics()[1]
    line_h = round(1.2 * 12 * PT)

    gap = round(0.3 * DPI)  # axes -> colour bar
    left = ylab.width + label_pad + ytw + tick_pad + tick_len
    # a title or legend wider than a narrow map reaches left of it (the crop keeps it whole)
    title_w = max(_text_size(scratch, line, f_title)[0] for line in title_lines)
    left = max(left, (title_w - W) // 2 + 4)
    leg_w = _legend_width(scratch, f_legend)
    leg_below = leg_w > W - round(8 * PT)  # a map narrower than its legend: the legend goes below it
    top = line_h * len(title_lines) + round(6 * PT)
    ax_x, ax_y = left + 2, top + max(0, (cb_h - H) // 2) + 2
    cb_x, cb_y = ax_x + W + gap, ax_y + H // 2 - cb_h // 2
    width = cb_x + cb_w + tick_len + tick_pad + ctw + label_pad + clab.width + 4
    width = max(width, ax_x + (W + title_w) // 2 + 4, ax_x + (W + leg_w) // 2 + 4)
    height = max(ax_y + H, cb_y + cb_h) + tick_len + tick_pad + 2 * (asc + desc) + label_pad + 4
    if leg_below:
        height += round(8 * PT * 2.5)
    img = Image.new("RGB", (width, height), (255, 255, 255))
    img.paste(Image.fromarray(raster(a, vmin, vmax, W, H, cmap)), (ax_x, ax_y))
    grad = (colormap_lut(cmap) * 255).astype(np.uint8)[colormap_index((np.arange(cb_h)[::-1] + 0.5) / cb_h)]
    img.paste(Image.fromarray(np.repeat(grad[:, None, :], cb_w, axis=1)), (cb_x, cb_y))
    d = ImageDraw.Draw(img)
    black = (0, 0, 0)
    d.rectangle((ax_x - 1, ax_y - 1, ax_x + W, ax_y + H), outline=black, width=1)
    d.rectangle((cb_x - 1, cb_y - 1, cb_x + cb_w, cb_y + cb_h), outline=black, width=1)
    for v, txt in zip(xt, xl, strict=True):
        px = ax_x + round((v - x0) / ex * W)
        d.line((px, ax_y + H, px, ax_y + H + tick_len), fill=black, width=1)
        d.text((px, ax_y + H + tick_len + tick_pad), txt, font=f_tick, fill=black, anchor="ma")
    for v, txt in zip(yt, yl, strict=True):
        py = ax_y + H - round((v - y0) / ey * H)
        d.line((ax_x - 1 - tick_len, py, ax_x - 1, py), fill=black, width=1)
        d.text((ax_x - 1 - tick_len - tick_pad, py), txt, font=f_tick, fill=black, anchor="rm")
    span = vmax - vmin if vmax > vmin else 1.0
    for v, txt in zip(ct, cl, strict=True):
        py = cb_y + cb_h - round((v - vmin) / span * cb_h)
        d.line((cb_x + cb_w, py, cb_x + cb_w + tick_len, py), fill=black, width=1)
        d.text((cb_x + cb_w + tick_len + tick_pad, py), txt, font=f_tick, fill=black, anchor="lm")
    xlab_y = ax_y + H + tick_len + tick_pad + asc + desc + label_pad
    d.text((ax_x + W / 2, xlab_y), f"x [m] ({g.frame})", font=f_label, fill=black, anchor="ma")
    img.paste(
        black,
        (ax_x - 1 - tick_len - tick_pad - ytw - label_pad - ylab.width, ax_y + H // 2 - ylab.height // 2),
        ylab,
    )
    img.paste(
        black,
        (cb_x + cb_w + tick_len + tick_pad + ctw + label_pad, cb_y + cb_h // 2 - clab.height // 2),
        clab,
    )
    base = ax_y - round(6 * PT) - t_desc
    for i, line in enumerate(reversed(title_lines)):
        d.text((ax_x + W / 2, base - i * line_h), line, font=f_title, fill=black, anchor="ms")
    if leg_below:
        _legend(img, ax_x + (W + leg_w) // 2 + round(4 * PT), xlab_y + asc + desc, f_legend)
    else:
        _legend(img, ax_x + W, ax_y, f_legend)
    return _crop(img)


LEGEND_TEXT = "unknown (no data)"


def _legend_width(draw, font) -> int:
    em = 8 * PT
    return round(0.4 * em) * 2 + round(2.0 * em) + round(0.8 * em) + _text_size(draw, LEGEND_TEXT, font)[0]


def _legend(img, right: int, top: int, font) -> None:
    """The legend of the unknown cells in the axes' upper right corner (matplotlib's metrics:
    border pad 0.4, handle 2.0 x 0.7, text pad 0.8, axes pad 0.5 font sizes; frame alpha 0.85)."""
    from PIL import Image, ImageDraw

    em = 8 * PT
    text = LEGEND_TEXT
    d = ImageDraw.Draw(img)
    asc, desc = font.getmetrics()
    hw, hh = round(2.0 * em), round(0.7 * em)
    bw = _legend_width(d, font)
    bh = round(0.4 * em) * 2 + asc + desc
    bx1, by0 = right - round(0.5 * em), top + round(0.5 * em)
    bx0, by1 = bx1 - bw, by0 + bh
    region = np.asarray(img.crop((bx0, by0, bx1 + 1, by1 + 1)), np.float64)
    region = np.rint(region * 0.15 + 255 * 0.85).astype(np.uint8)
    img.paste(Image.fromarray(region), (bx0, by0))
    d = ImageDraw.Draw(img)
    d.rounded_rectangle((bx0, by0, bx1, by1), radius=round(0.2 * em), outline=(204, 204, 204), width=1)
    hx0 = bx0 + round(0.4 * em)
    hy0 = by0 + (bh - hh) // 2
    sw = hatch(hh, hw)
    grey = np.array([217, 217, 217]) * 0 + 128
    dark = sw[..., 0] < 217
    sw = sw.astype(np.float64)
    sw[dark] = 217 - (217 - sw[dark]) * (217 - 128) / 217  # grey hatch lines, as the legend's handle
    img.paste(Image.fromarray(np.rint(sw).astype(np.uint8)), (hx0, hy0))
    d.rectangle((hx0, hy0, hx0 + hw - 1, hy0 + hh - 1), outline=tuple(int(c) for c in grey), width=1)
    d.text((hx0 + hw + round(0.8 * em), by0 + bh / 2), text, font=font, fill=(0, 0, 0), anchor="lm")


def _crop(img):
    """``img`` cropped to its non-white content + :data:`PAD_INCHES`."""
    a = np.asarray(img)
    ink = (a < 255).any(axis=2)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    pad = round(PAD_INCHES * DPI)
    if not rows.size:
        return img
    from PIL import Image

    out = Image.new(
        "RGB", (cols[-1] - cols[0] + 1 + 2 * pad, rows[-1] - rows[0] + 1 + 2 * pad), (255, 255, 255)
    )
    out.paste(img.crop((cols[0], rows[0], cols[-1] + 1, rows[-1] + 1)), (pad, pad))
    return out


def write_layer_png(
    costmap, layer: str = "v_pc", path=None, title: str | None = None, cmap: str = "viridis"
) -> Path:
    """Write :func:`render_layer` as a PNG (atomically, zlib level
    :data:`~roughsense.viz.figures.PNG_COMPRESS_LEVEL`, :data:`~roughsense.viz.figures.DPI`)."""
    from PIL import PngImagePlugin

    img = render_layer(costmap, layer, title, cmap)
    p = Path(path)
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", "RoughSense (NumPy + Pillow)")
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        img.save(fh, format="PNG", compress_level=PNG_COMPRESS_LEVEL, pnginfo=info, dpi=(DPI, DPI))
    return p


__all__ = [
    "may_draw",
    "can_draw",
    "font_path",
    "nice_ticks",
    "tick_label",
    "hatch",
    "raster",
    "render_layer",
    "write_layer_png",
]
