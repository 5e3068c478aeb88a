"""The top-down figure of a tiled or block-sparse cost map (:mod:`roughsense.io.costmap_tiles`):
its main part (the group of touching tiles with the most known cells) cell by cell, or as block
means when that part alone is too large to draw, with a title that says the map is sparse, how
many blocks it has and what is not shown."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from roughsense.viz.maps import layer_title, plot_costmap

#: most cells drawn one by one (larger parts are drawn as block means)
MAX_DRAWN_CELLS = 1_000_000


def plot_tiled_costmap(tm, layer: str = "v_pc", path=None, max_cells: int = MAX_DRAWN_CELLS):
    """Draw the main part of the tiled cost map ``tm`` (a :class:`TiledCostMap`) to ``path``
    (returns the path, or the Figure without one); the title names the blocks, the cells shown
    and the parts left out."""
    g = tm.geometry
    parts = tm.groups()
    T = tm.tile_cells
    kind = "block-sparse" if tm.block_sparse else "tiled"
    head = f"{layer_title(layer)}\n{kind} map: {len(tm.tiles)} blocks of {T} x {T} cells in a {g.nx} x {g.ny} grid"
    if not parts:
        region, note = g, "no known cell"
        cm = tm.overview(layer, max_cells)
    else:
        margin = int(math.ceil(1.0 / g.resolution - 1e-9))
        region = tm.known_region(margin, parts[0])
        cm = tm.overview(layer, max_cells, geometry=region)
        shown = int(np.isfinite(cm[layer]).sum())
        step = cm.meta.get("overview_step", 1)
        note = f"shown: {_n(len(parts[0]), 'block')}, " + (
            f"as means of {step} x {step} cells ({shown} of them known)"
            if step > 1
            else f"{shown} known cells"
        )
        if len(parts) > 1:
            x0, x1, y0, y1 = region.extent
            far = max(_distance(tm, p, ((x0 + x1) / 2, (y0 + y1) / 2)) for p in parts[1:])
            note += (
                f"; not shown: {_n(len(parts) - 1, 'other part')} with known cells, up to {far:.0f} m away"
            )
        empty = len(tm.tiles) - len(tm.known_tiles())
        if empty:
            note += f"; {_n(empty, 'block')} without a known cell"
    import textwrap

    title = head + "\n" + textwrap.fill(note, 56)
    return plot_costmap(cm, layer, path=Path(path) if path is not None else None, title=title)


def _n(k: int, word: str) -> str:
    return f"{k} {word}{'' if k == 1 else 's'}"


def _distance(tm, part, xy) -> float:
    r = tm.known_region(0, part)
    x0, x1, y0, y1 = r.extent
    return math.hypot((x0 + x1) / 2 - xy[0], (y0 + y1) / 2 - xy[1])


__all__ = ["MAX_DRAWN_CELLS", "plot_tiled_costmap"]
