"""The one convention of every matplotlib figure in RoughSense.

Figures are made with :func:`pyplot` (the Agg backend outside Jupyter, so no display is needed;
inside Jupyter the inline backend, so figures display). A figure writer takes ``path=None``:
without it the Figure is returned, with it the figure is written by :func:`save_figure`
(atomically, at :data:`DPI`, format from the suffix), closed, and the path returned.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from roughsense.io.atomic import atomic_path

DPI = 130  # saved figures [dots per inch]


def pyplot():
    """``matplotlib.pyplot``, on the Agg backend unless running in a Jupyter kernel."""
    import matplotlib

    if "ipykernel" not in sys.modules:  # in Jupyter keep the inline backend: figures display
        matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | os.PathLike, dpi: float = DPI) -> Path:
    """Write a figure atomically (format from the suffix, PNG without one) and close it."""
    p = Path(path)
    with atomic_path(p) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format=p.suffix.lstrip(".") or "png")
    pyplot().close(fig)
    return p


def figure_png(fig, dpi: float = DPI) -> bytes:
    """A figure as PNG bytes (for Jupyter's display), and close it."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    pyplot().close(fig)
    return buf.getvalue()


__all__ = ["DPI", "pyplot", "save_figure", "figure_png"]
