"""Quads to triangles, in plain numpy: the one builder behind every drawn or written mesh.

A quad is four corners ``(4, 3)`` [m], counter-clockwise seen from above; it becomes the two
triangles (0, 1, 2) and (0, 2, 3). Cost-map cells become quads with :func:`cell_quads` (a square
per cell on the cell's plane); paths and outlines are thin quads built by their drawers.
"""

from __future__ import annotations

import numpy as np

#: the corners of a cell square, in units of its half side: counter-clockwise from (-, -)
CELL_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def cell_quads(
    x: np.ndarray,
    y: np.ndarray,
    z: np.ndarray,
    half: float,
    slope_x: np.ndarray | None = None,
    slope_y: np.ndarray | None = None,
) -> np.ndarray:
    """Corners ``(n, 4, 3)`` [m] of squares of half side ``half`` [m] centred on ``(x, y, z)``
    (each ``(n,)``), flat, or on the plane ``z + slope_x * dx + slope_y * dy`` when the slopes
    (dz/dx, dz/dy) are given."""
    cx, cy = CELL_CORNERS[:, 0] * half, CELL_CORNERS[:, 1] * half
    q = np.empty((len(x), 4, 3))
    q[:, :, 0] = np.reshape(x, (-1, 1)) + cx[None, :]
    q[:, :, 1] = np.reshape(y, (-1, 1)) + cy[None, :]
    if slope_x is None or slope_y is None:
        q[:, :, 2] = np.reshape(z, (-1, 1))
    else:
        q[:, :, 2] = (
            np.reshape(z, (-1, 1))
            + np.reshape(slope_x, (-1, 1)) * cx[None, :]
            + np.reshape(slope_y, (-1, 1)) * cy[None, :]
        )
    return q


def quad_triangles(quads: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices ``(4 m, 3)`` (float64) and triangles ``(2 m, 3)`` (int32, two per quad) of quads
    ``(m, 4, 3)``."""
    q = np.asarray(quads, np.float64)
    base = np.arange(len(q))[:, None] * 4
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    return q.reshape(-1, 3), tris.astype(np.int32)


__all__ = ["CELL_CORNERS", "cell_quads", "quad_triangles"]
