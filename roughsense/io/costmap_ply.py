"""Cost map -> PLY for Open3D: a triangle mesh of the known cells (each a square at the cell's
plane height, or z = 0 without a height layer), vertex-coloured by a layer."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roughsense.core.layers import SCORE_LAYERS
from roughsense.core.mesh import cell_quads, quad_triangles
from roughsense.errors import CostMapError
from roughsense.io.atomic import atomic_path

UNKNOWN_RGB = (0.75, 0.75, 0.75)


def layer_colors(
    values: np.ndarray, vmin: float = 0.0, vmax: float = 1.0, cmap: str = "viridis"
) -> np.ndarray:
    """RGB in [0, 1] (n, 3) for values; NaN -> UNKNOWN_RGB."""
    from matplotlib import colormaps

    v = np.asarray(values, dtype=np.float64)
    t = np.clip((v - vmin) / (vmax - vmin if vmax > vmin else 1.0), 0.0, 1.0)
    rgb = colormaps[cmap](np.nan_to_num(t))[:, :3]
    rgb[~np.isfinite(v)] = UNKNOWN_RGB
    return rgb


def costmap_mesh(costmap, layer: str = "v_pc", include_unknown: bool = True, vmin=None, vmax=None):
    """An Open3D TriangleMesh of the cells (2 triangles each), coloured by ``layer``. Cells
    without a height are left out; cells with a height but an unknown value are grey."""
    import open3d as o3d

    a = costmap[layer].astype(np.float64)
    z = costmap["z"].astype(np.float64) if "z" in costmap else np.zeros_like(a)
    g = costmap.geometry
    keep = np.isfinite(z) & (np.isfinite(a) | include_unknown)
    if not keep.any():
        raise CostMapError(f"cost map has no cell with a height and a '{layer}' value to draw")
    xc, yc = g.centers()
    val = a[keep]
    verts, tris = quad_triangles(cell_quads(xc[keep], yc[keep], z[keep], g.resolution / 2.0))
    if vmin is None:
        vmin, vmax = (0.0, 1.0) if layer in SCORE_LAYERS else (np.nanmin(val), np.nanmax(val))
    cols = np.repeat(layer_colors(val, vmin, vmax), 4, axis=0)
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(verts), o3d.utility.Vector3iVector(tris))
    mesh.vertex_colors = o3d.utility.Vector3dVector(cols)
    mesh.compute_vertex_normals()
    return mesh


def write_costmap_ply(costmap, path, layer: str = "v_pc", **kw) -> Path:
    """Write the coloured cell mesh as PLY (atomic); open it with open3d.io.read_triangle_mesh."""
    import open3d as o3d

    mesh = costmap_mesh(costmap, layer, **kw)
    p = Path(path)
    with atomic_path(p) as tmp:
        if not o3d.io.write_triangle_mesh(tmp, mesh, write_ascii=False):
            raise CostMapError(f"Open3D could not write {p}")
    return p
