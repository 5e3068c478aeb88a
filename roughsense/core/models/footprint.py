"""The footprint: a rover feels the ground under all its wheels, not one 0.25 m cell.

For a target cell and the heading the rover will drive through it, the wheels sit at
``centre + R(heading) [±wheelbase/2, ±track/2]``; while the rover's centre crosses the cell they
roll over a stretch one cell long. The footprint value of the cell is the mean (and the max) of
V_pc at those wheel positions, sampled at the wheel offsets shifted by ``-res/2, 0, +res/2``
along the heading (12 samples; a sample reads the cell it falls in, unknown cells are skipped).

Because every cell shares the same offsets, the aggregation is a handful of shifted views of the
V_pc array: :func:`footprint_offsets` gives the integer cell shifts (with multiplicity),
:func:`footprint_layers` applies them to a region of the map.
"""

from __future__ import annotations

import math

import numpy as np


def footprint_offsets(heading: float, wheelbase: float, track: float, resolution: float) -> np.ndarray:
    """Integer cell shifts ``(dx, dy)`` of the 12 wheel samples for a rover heading [rad] (n, 2)."""
    c, s = math.cos(heading), math.sin(heading)
    out = []
    for sx in (-0.5 * wheelbase, 0.5 * wheelbase):
        for sy in (-0.5 * track, 0.5 * track):
            for a in (-0.5 * resolution, 0.0, 0.5 * resolution):
                px = c * (sx + a) - s * sy
                py = s * (sx + a) + c * sy
                # the sample is at cell centre + p: the cell it falls in, relative to the target
                out.append((math.floor(0.5 + px / resolution), math.floor(0.5 + py / resolution)))
    return np.array(out, dtype=np.int64)


def footprint_layers(
    v: np.ndarray, offsets: np.ndarray, rows: slice, cols: slice
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and max of ``v`` (2-D, NaN = unknown) over the footprint samples, for the cells
    ``v[rows, cols]``; NaN where the target cell is unknown or no sample is known."""
    ny, nx = v.shape
    r0, r1, c0, c1 = rows.start, rows.stop, cols.start, cols.stop
    h, w = r1 - r0, c1 - c0
    tot = np.zeros((h, w), np.float64)
    cnt = np.zeros((h, w), np.float64)
    mx = np.full((h, w), -np.inf)
    for dx, dy in offsets:
        # source rows/cols for target (r, c): (r + dy, c + dx)
        sr0, sr1 = r0 + dy, r1 + dy
        sc0, sc1 = c0 + dx, c1 + dx
        tr0, tc0 = max(0, -sr0), max(0, -sc0)
        tr1, tc1 = h - max(0, sr1 - ny), w - max(0, sc1 - nx)
        if tr1 <= tr0 or tc1 <= tc0:
            continue
        src = v[sr0 + tr0 : sr0 + tr1, sc0 + tc0 : sc0 + tc1]
        ok = np.isfinite(src)
        tot[tr0:tr1, tc0:tc1] += np.where(ok, src, 0.0)
        cnt[tr0:tr1, tc0:tc1] += ok
        np.fmax(mx[tr0:tr1, tc0:tc1], np.where(ok, src, -np.inf), out=mx[tr0:tr1, tc0:tc1])
    known = (cnt > 0) & np.isfinite(v[rows, cols])
    mean = np.where(known, tot / np.maximum(cnt, 1.0), np.nan)
    mx = np.where(known, mx, np.nan)
    return mean.astype(np.float32), mx.astype(np.float32)


def heading_of(trajectory, min_distance: float = 0.3) -> float | None:
    """Heading [rad] of travel: from the latest pose back to the last one at least
    ``min_distance`` away; None if the rover has not moved that far."""
    if len(trajectory) < 2:
        return None
    _, x1, y1, _ = trajectory[-1]
    for i in range(len(trajectory) - 2, max(-1, len(trajectory) - 2000), -1):
        _, x0, y0, _ = trajectory[i]
        if math.hypot(x1 - x0, y1 - y0) >= min_distance:
            return math.atan2(y1 - y0, x1 - x0)
    return None
