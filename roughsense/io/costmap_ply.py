"""Cost map -> PLY for Open3D: a triangle mesh of the known cells (each a square at the cell's
plane height, or z = 0 without a height layer), vertex-coloured by a layer.

The binary PLY is written with NumPy (a header and one packed structured array per element), in
the layout Open3D's ``write_triangle_mesh`` uses (double x, y, z, nx, ny, nz, uchar red, green,
blue; faces as ``list uchar uint``): ``open3d.io.read_triangle_mesh`` reads it back exactly, and
writing it needs no Open3D (whose import alone costs more than the fit of a 4M-point map).
:func:`costmap_mesh` builds the Open3D mesh for the 3D views.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from roughsense.core.layers import SCORE_LAYERS
from roughsense.core.mesh import cell_quads, quad_triangles
from roughsense.errors import CostMapError
from roughsense.io.atomic import atomic_path

UNKNOWN_RGB = (0.75, 0.75, 0.75)

#: one vertex of the PLY: position [m], unit normal, colour (0-255)
VERTEX_DTYPE = np.dtype(
    [(n, "<f8") for n in ("x", "y", "z", "nx", "ny", "nz")] + [(n, "u1") for n in ("red", "green", "blue")]
)
#: one face of the PLY: its vertex count (3) and vertex indices
FACE_DTYPE = np.dtype([("n", "u1"), ("v", "<u4", (3,))])


class CellMesh(NamedTuple):
    """The cell mesh as arrays: vertices (4 m, 3) [m], unit vertex normals (4 m, 3), RGB in
    [0, 1] (4 m, 3) and triangles (2 m, 3) int32 (two per cell quad)."""

    vertices: np.ndarray
    normals: np.ndarray
    colors: np.ndarray
    triangles: np.ndarray


def layer_colors(
    values: np.ndarray, vmin: float = 0.0, vmax: float = 1.0, cmap: str = "viridis"
) -> np.ndarray:
    """RGB in [0, 1] (n, 3) for values; NaN -> UNKNOWN_RGB (the colour map from
    :mod:`roughsense.io.colormap`: no matplotlib for viridis)."""
    from roughsense.io.colormap import colormap_rgb

    v = np.asarray(values, dtype=np.float64)
    t = np.clip((v - vmin) / (vmax - vmin if vmax > vmin else 1.0), 0.0, 1.0)
    rgb = colormap_rgb(np.nan_to_num(t), cmap)
    rgb[~np.isfinite(v)] = UNKNOWN_RGB
    return rgb


def quad_normals(quads: np.ndarray) -> np.ndarray:
    """Unit normals (m, 3) of quads (m, 4, 3): the normalised sum of the unit normals of their two
    triangles (0, 1, 2) and (0, 2, 3) (Open3D's ``compute_vertex_normals`` for a vertex shared by
    no other quad); ``+z`` for a flat counter-clockwise quad."""
    q = np.asarray(quads, np.float64)
    e1, e2, e3 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0], q[:, 3] - q[:, 0]
    total = np.zeros((len(q), 3))
    for a, b in ((e1, e2), (e2, e3)):
        n = np.cross(a, b)
        length = np.linalg.norm(n, axis=1, keepdims=True)
        total += np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    length = np.linalg.norm(total, axis=1, keepdims=True)
    return np.divide(total, length, out=np.zeros_like(total), where=length > 0)


def cell_mesh(costmap, layer: str = "v_pc", include_unknown: bool = True, vmin=None, vmax=None) -> CellMesh:
    """The cells as quads (2 triangles each), coloured by ``layer``. Cells without a height are
    left out; cells with a height but an unknown value are grey."""
    a = costmap[layer].astype(np.float64)
    z = costmap["z"].astype(np.float64) if "z" in costmap else np.zeros_like(a)
    g = costmap.geometry
    keep = np.isfinite(z) & (np.isfinite(a) | include_unknown)
    if not keep.any():
        raise CostMapError(f"cost map has no cell with a height and a '{layer}' value to draw")
    xc, yc = g.centers()
    val = a[keep]
    quads = cell_quads(xc[keep], yc[keep], z[keep], g.resolution / 2.0)
    verts, tris = quad_triangles(quads)
    if vmin is None:
        vmin, vmax = (0.0, 1.0) if layer in SCORE_LAYERS else (np.nanmin(val), np.nanmax(val))
    cols = np.repeat(layer_colors(val, vmin, vmax), 4, axis=0)
    normals = np.zeros_like(verts)
    normals[:, 2] = 1.0  # flat counter-clockwise squares: quad_normals gives exactly +z
    return CellMesh(verts, normals, cols, tris)


def costmap_mesh(costmap, layer: str = "v_pc", include_unknown: bool = True, vmin=None, vmax=None):
    """An Open3D TriangleMesh of the cells (:func:`cell_mesh`), with its vertex normals."""
    import open3d as o3d

    m = cell_mesh(costmap, layer, include_unknown, vmin, vmax)
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(m.vertices), o3d.utility.Vector3iVector(m.triangles)
    )
    mesh.vertex_colors = o3d.utility.Vector3dVector(m.colors)
    mesh.vertex_normals = o3d.utility.Vector3dVector(m.normals)
    return mesh


def color_bytes(rgb: np.ndarray) -> np.ndarray:
    """RGB in [0, 1] -> uint8 as Open3D writes them: ``round(clip(c, 0, 1) * 255)``, halves away
    from zero."""
    return np.floor(np.clip(np.asarray(rgb, np.float64), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def ply_bytes(mesh: CellMesh) -> list[bytes | memoryview]:
    """The binary little-endian PLY of a mesh: header, vertex block, face block."""
    nv, nf = len(mesh.vertices), len(mesh.triangles)
    if nv >= 2**32:
        raise CostMapError(f"{nv} vertices do not fit the PLY's uint vertex indices")
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment Created by RoughSense\n"
        f"element vertex {nv}\n"
        + "".join(f"property double {n}\n" for n in ("x", "y", "z", "nx", "ny", "nz"))
        + "".join(f"property uchar {n}\n" for n in ("red", "green", "blue"))
        + f"element face {nf}\nproperty list uchar uint vertex_indices\nend_header\n"
    )
    v = np.empty(nv, VERTEX_DTYPE)
    for i, n in enumerate(("x", "y", "z")):
        v[n] = mesh.vertices[:, i]
    for i, n in enumerate(("nx", "ny", "nz")):
        v[n] = mesh.normals[:, i]
    c = color_bytes(mesh.colors)
    for i, n in enumerate(("red", "green", "blue")):
        v[n] = c[:, i]
    f = np.empty(nf, FACE_DTYPE)
    f["n"] = 3
    f["v"] = mesh.triangles
    return [header.encode("ascii"), v.view(np.uint8).data, f.view(np.uint8).data]


def write_costmap_ply(costmap, path, layer: str = "v_pc", **kw) -> Path:
    """Write the coloured cell mesh (:func:`cell_mesh`) as a binary PLY (atomic); open it with
    ``open3d.io.read_triangle_mesh``."""
    mesh = cell_mesh(costmap, layer, **kw)
    p = Path(path)
    with atomic_path(p) as tmp, open(tmp, "wb") as fh:
        for part in ply_bytes(mesh):
            fh.write(part)
    return p


__all__ = [
    "UNKNOWN_RGB",
    "CellMesh",
    "layer_colors",
    "quad_normals",
    "cell_mesh",
    "costmap_mesh",
    "color_bytes",
    "ply_bytes",
    "write_costmap_ply",
]
