"""The one convention of every matplotlib figure in RoughSense.

Figures are made with :func:`pyplot` (the Agg backend outside Jupyter, so no display is needed;
inside Jupyter the inline backend, so figures display). A figure writer takes ``path=None``:
without it the Figure is returned, with it the figure is written by :func:`save_figure`
(atomically, at :data:`DPI`, format from the suffix), closed, and the path returned.

A PNG is drawn once: the figure is rendered with Agg, cropped to its content plus
:data:`PAD_INCHES` (what ``bbox_inches="tight"`` gives, which would draw it twice: once to
measure, once to write) and encoded at zlib level :data:`PNG_COMPRESS_LEVEL`. A figure whose
content reaches beyond its canvas (an artist placed outside it) and other formats are saved by
``savefig(bbox_inches="tight")``.

:func:`preload` lets a command that draws after a long computation import matplotlib on a
background thread meanwhile; :func:`pyplot` waits for it, so matplotlib is only ever used by one
thread at a time.
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
from pathlib import Path

import numpy as np

from roughsense.io.atomic import atomic_path

DPI = 130  # saved figures [dots per inch]
PAD_INCHES = 0.1  # margin around the content of a saved figure [in] (matplotlib's default)
SLACK_INCHES = 0.5  # a laid-out figure wider than its content by more than this is narrowed to it
PNG_COMPRESS_LEVEL = 1  # zlib level of PNG figures: 1 is ~2x faster than 6 for ~15 % more bytes


_preload: threading.Thread | None = None


def preload() -> None:
    """Start importing ``matplotlib.pyplot`` on a daemon thread, for a command that draws once its
    compiled kernels are done: they release the GIL, so where a core is free the ~0.3 s of
    matplotlib's import cost no wall-clock time (on a busy machine they cost what they cost).
    Idempotent; a failure here is silent (the figure's own import then raises it). Only the
    import: drawing a throwaway figure meanwhile (fonts loaded) was measured to save nothing."""
    global _preload
    if _preload is None and "matplotlib.pyplot" not in sys.modules:
        _preload = threading.Thread(target=_warm, name="roughsense-preload-matplotlib", daemon=True)
        _preload.start()


def _warm() -> None:
    with contextlib.suppress(Exception):  # best effort: the figure's own import reports any problem
        _pyplot()


def pyplot():
    """``matplotlib.pyplot``, on the Agg backend unless running in a Jupyter kernel (after a
    :func:`preload` under way has finished)."""
    t = _preload
    if t is not None and t is not threading.current_thread():
        t.join()
    return _pyplot()


def _pyplot():
    import matplotlib

    if "ipykernel" not in sys.modules:  # in Jupyter keep the inline backend: figures display
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def render_cropped(fig, dpi: float = DPI, pad: float = PAD_INCHES) -> np.ndarray | None:
    """The figure drawn once at ``dpi`` with Agg, cropped to its content + ``pad`` inches: uint8
    RGB ``(h, w, 3)`` (RGBA ``(h, w, 4)`` where the figure is not opaque). Where the margin
    reaches beyond the canvas (a constrained layout puts its content a few points from the
    edge), it is the figure's background colour, as ``savefig(bbox_inches="tight")`` gives it.
    None when the content itself reaches beyond the canvas (cropping cannot show what was not
    drawn)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import to_rgba

    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    content = fig.get_tightbbox(canvas.get_renderer())  # inches
    width = fig.get_size_inches()[0]
    if fig.get_layout_engine() is not None and content.width < width - SLACK_INCHES:
        # a layout of aspect-locked maps narrower than the figure: the figure is narrowed to them
        # and laid out again, so that what is centred on the figure (its legend) is centred on them
        fig.set_size_inches(content.width + 2 * pad, fig.get_size_inches()[1])
        canvas.draw()
        content = fig.get_tightbbox(canvas.get_renderer())
    img = np.asarray(canvas.buffer_rgba())
    h, w = img.shape[:2]
    slack = 1  # rounding of the canvas size to whole pixels
    cx0, cx1 = round(content.x0 * dpi), round(content.x1 * dpi)
    cy0, cy1 = round(h - content.y1 * dpi), round(h - content.y0 * dpi)  # rows from the top
    if cx0 < -slack or cy0 < -slack or cx1 > w + slack or cy1 > h + slack:
        return None
    box = content.padded(pad)
    x0, x1 = round(box.x0 * dpi), round(box.x1 * dpi)
    y0, y1 = round(h - box.y1 * dpi), round(h - box.y0 * dpi)
    bg = np.array([round(255 * c) for c in to_rgba(fig.get_facecolor())], np.uint8)
    out = np.empty((y1 - y0, x1 - x0, 4), np.uint8)
    out[...] = bg
    sy0, sy1, sx0, sx1 = max(y0, 0), min(y1, h), max(x0, 0), min(x1, w)
    out[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = img[sy0:sy1, sx0:sx1]
    return out[..., :3].copy() if (out[..., 3] == 255).all() else out


def _write_png(fig, fh, dpi: float) -> bool:
    """Write ``fig`` as PNG into the binary file ``fh`` (:func:`render_cropped`); False when it
    cannot be cropped (nothing written)."""
    img = render_cropped(fig, dpi)
    if img is None:
        return False
    import matplotlib
    from PIL import Image, PngImagePlugin

    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, https://matplotlib.org/")
    Image.fromarray(img).save(
        fh, format="PNG", compress_level=PNG_COMPRESS_LEVEL, pnginfo=info, dpi=(dpi, dpi)
    )
    return True


def save_figure(fig, path: str | os.PathLike, dpi: float = DPI) -> Path:
    """Write a figure atomically (format from the suffix, PNG without one) and close it."""
    p = Path(path)
    fmt = p.suffix.lstrip(".").lower() or "png"
    with atomic_path(p) as tmp:
        done = False
        if fmt == "png":
            with open(tmp, "wb") as fh:
                done = _write_png(fig, fh, dpi)
        if not done:
            fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=fmt)
    pyplot().close(fig)
    return p


def figure_png(fig, dpi: float = DPI) -> bytes:
    """A figure as PNG bytes (for Jupyter's display), and close it."""
    import io

    buf = io.BytesIO()
    if not _write_png(fig, buf, dpi):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    pyplot().close(fig)
    return buf.getvalue()


__all__ = [
    "DPI",
    "PAD_INCHES",
    "PNG_COMPRESS_LEVEL",
    "preload",
    "pyplot",
    "render_cropped",
    "save_figure",
    "figure_png",
]
