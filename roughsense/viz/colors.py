"""Colours of every view, 2D and 3D: the colour map, layer labels, and the cell-status classes.

``viridis`` over [0, 1] for the scores (perceptually uniform, readable by colour-blind readers
and in greyscale; dark purple = smooth, yellow = strong vibration), other layers over their
finite range; unknown cells light grey (hatched in 2D) so that "no data" never looks like
"smooth"; the driven path crimson; observed cells outlined in white. Labels, units and which
layers lie in [0, 1] come from :mod:`roughsense.core.layers`. The value -> RGB mapping is
:func:`roughsense.io.costmap_ply.layer_colors` (the PLY writer needs it too, and io sits below viz).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.core.layers import SCORE_LAYERS, UNFIT, UNIT_RANGE_LAYERS
from roughsense.errors import ArgumentError
from roughsense.io.costmap_ply import UNKNOWN_RGB, layer_colors

CMAP = "viridis"
UNKNOWN_COLOR = "#d9d9d9"  # 2D figures (under a hatch)
TRAJECTORY_RGB = (0.863, 0.078, 0.235)  # crimson, as in the 2D figures
OBSERVED_RGB = (1.0, 1.0, 1.0)
BACKGROUND_RGB = (1.0, 1.0, 1.0)
STATUS_VIEW = "status"


class StatusClass(IntEnum):
    """Classes of the status view, in order of precedence (index into :data:`STATUS_CLASSES`)."""

    OBSERVED = 0
    FILLED = 1
    PREDICTED = 2
    SPARSE = 3
    UNKNOWN = 4


#: status view: (label, RGB) of each :class:`StatusClass`
STATUS_CLASSES = (
    ("observed (IMU)", (0.122, 0.467, 0.706)),
    ("filled (coarse cell)", (1.0, 0.498, 0.055)),
    ("predicted (plane fit)", (0.173, 0.627, 0.173)),
    ("sparse / degenerate", (0.839, 0.153, 0.157)),
    ("unknown (no points)", UNKNOWN_RGB),
)


def views_of(costmap: CostMap) -> list[str]:
    """Views offered for a cost map: the scores present, the status view, then other layers."""
    out = [n for n in SCORE_LAYERS if n in costmap]
    out.append(STATUS_VIEW)
    skip = {"normal_x", "normal_y", "normal_z", "status"}
    out += [n for n in costmap.names if n not in out and n not in skip]
    return out


def check_view(costmap: CostMap, view: str) -> str:
    """``view`` if the cost map offers it, else :class:`ArgumentError` listing the views."""
    if view != STATUS_VIEW and view not in costmap:
        raise ArgumentError(f"cost map has no layer '{view}' (views: {', '.join(views_of(costmap))})")
    return view


def view_range(costmap: CostMap, view: str) -> tuple[float, float]:
    """Colour range: [0, 1] for the normalised scores, else the layer's finite min..max."""
    if view in UNIT_RANGE_LAYERS:
        return 0.0, 1.0
    a = costmap[view]
    k = a[np.isfinite(a)]
    if not k.size:
        return 0.0, 1.0
    lo, hi = float(k.min()), float(k.max())
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def status_classes(costmap: CostMap) -> np.ndarray:
    """:class:`StatusClass` of every cell (int8, ``[row, col]``)."""
    shape = costmap.geometry.shape
    cls = np.full(shape, StatusClass.UNKNOWN, np.int8)
    base = costmap["v_pc"] if "v_pc" in costmap else None  # noqa: SIM401 - CostMap has no get()
    if "status" in costmap:
        st = costmap["status"]
        cls[np.isin(st, UNFIT)] = StatusClass.SPARSE
    if base is not None:
        cls[np.isfinite(base)] = StatusClass.PREDICTED
    if "filled" in costmap:
        cls[costmap["filled"] == 1] = StatusClass.FILLED
    obs = np.zeros(shape, bool)
    if "observed" in costmap:
        obs |= costmap["observed"] > 0
    if "v_imu" in costmap:
        obs |= np.isfinite(costmap["v_imu"])
    cls[obs] = StatusClass.OBSERVED
    return cls


def cell_colors(costmap: CostMap, view: str, vmin=None, vmax=None, cmap: str = CMAP) -> np.ndarray:
    """RGB in [0, 1] of every cell, ``(ny, nx, 3)``, for a view (unknown -> grey)."""
    check_view(costmap, view)
    if view == STATUS_VIEW:
        lut = np.array([c for _, c in STATUS_CLASSES])
        return lut[status_classes(costmap)]
    lo, hi = view_range(costmap, view)
    lo = lo if vmin is None else vmin
    hi = hi if vmax is None else vmax
    a = costmap[view]
    return layer_colors(a.ravel(), lo, hi, cmap).reshape(a.shape + (3,))


__all__ = [
    "CMAP",
    "UNKNOWN_COLOR",
    "UNKNOWN_RGB",
    "TRAJECTORY_RGB",
    "OBSERVED_RGB",
    "BACKGROUND_RGB",
    "STATUS_VIEW",
    "StatusClass",
    "STATUS_CLASSES",
    "layer_colors",
    "views_of",
    "check_view",
    "view_range",
    "status_classes",
    "cell_colors",
]
