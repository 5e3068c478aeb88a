"""3D views of cost maps with Open3D: an interactive window, offscreen PNGs, a null viewer.

A :class:`Scene` is what is drawn: the terrain coloured by one *view* (a layer such as ``v_pc``,
``v_imu``, ``v_corrected``, ``z``, or the categorical ``status`` view), the driven trajectory, and
outlines of the cells the rover observed. The terrain is either

- the map cloud (``cloud=``, e.g. the exported SLAM map), each point coloured by the value of the
  cell it falls in — the most faithful picture of the ground; or
- the cost map's own cells: one square per cell lying on the cell's fitted plane (``z`` plus the
  ``normal_x/y/z`` layers when present, else flat at ``z``) — light, and it needs nothing else.

Colours are exactly those of the 2D figures (:mod:`roughsense.viz.figures`): ``viridis`` over [0, 1] for
the scores (dark purple = smooth, yellow = strong vibration), unknown cells light grey, the
trajectory crimson, observed cells outlined in white. Everything is drawn unlit so a colour on
screen reads directly against the colour bar.

    >>> scene = Scene.from_source(load_costmap_source("runs/demo"), layer="v_corrected")
    >>> render_png(scene, "demo.png", 1280, 960)       # headless: Open3D OffscreenRenderer
    >>> show_window(scene)                              # interactive: keys 1-4 switch layers

The offscreen renderer needs a GPU driver or software Vulkan (``libvulkan1`` +
``mesa-vulkan-drivers`` on Debian/Ubuntu). Each offscreen render runs in a short-lived worker
process (``python -m roughsense.viz.scene3d --render-worker``, about 1.5 s): Open3D aborts the whole
process when its renderer cannot start (the worker's failure becomes a :class:`RenderError`
saying what to install), allows one renderer at a time, and on software Vulkan the later frames
of a long-lived renderer can take minutes. ``ROUGHSENSE_RENDER_INPROCESS=1`` renders in-process
(checked first by a probe subprocess; ``ROUGHSENSE_RENDER_PROBE=0`` skips it).
"""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.errors import CostMapError, InputFileError, RenderError
from roughsense.io.atomic import atomic_path
from roughsense.io.costmap_ply import UNKNOWN_RGB, layer_colors
from roughsense.viz.figures import CMAP, LAYER_LABELS, UNIT_LAYERS

STATUS_VIEW = "status"
#: keys of the interactive window -> view
VIEW_KEYS = {"1": "v_pc", "2": "v_imu", "3": "v_corrected", "4": STATUS_VIEW}
VIEW_TITLES = {
    "v_pc": "V_pc (point-cloud prediction)",
    "v_imu": "V_imu (IMU observation)",
    "v_corrected": "V_corrected (RLS-corrected prediction)",
    STATUS_VIEW: "cell status / unknown",
}
TRAJECTORY_RGB = (0.863, 0.078, 0.235)  # crimson, as in the 2D figures
OBSERVED_RGB = (1.0, 1.0, 1.0)
BACKGROUND_RGB = (1.0, 1.0, 1.0)
#: status view: (label, RGB), in order of precedence
STATUS_CLASSES = (
    ("observed (IMU)", (0.122, 0.467, 0.706)),
    ("filled (coarse cell)", (1.0, 0.498, 0.055)),
    ("predicted (plane fit)", (0.173, 0.627, 0.173)),
    ("sparse / degenerate", (0.839, 0.153, 0.157)),
    ("unknown (no points)", UNKNOWN_RGB),
)
TRAJECTORY_LIFT = 0.04  # m above the terrain
OBSERVED_LIFT = 0.02
TOP_FOV_DEG = 2.0
HOLE_FILL_CELLS = 2  # unknown cells this close to cells with a height are drawn (grey)


# --------------------------------------------------------------------------------------------
# sources: a cost map file or a run folder
@dataclass
class CostmapSource:
    """A cost map and what was found beside it: the trajectory [m] (n, 3) and the folder."""

    costmap: CostMap
    costmap_path: Path
    trajectory: np.ndarray | None = None
    folder: Path | None = None
    cloud_path: Path | None = None


def read_trajectory(path: str | os.PathLike) -> np.ndarray:
    """x, y, z [m] (n, 3) of a trajectory CSV with columns t, x, y[, z] (z = NaN if absent)."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"trajectory file {p} does not exist")
    try:
        df = pd.read_csv(p)
    except Exception as e:  # pandas parser errors on a damaged file
        raise InputFileError(f"{p} is not a readable CSV: {e}") from None
    missing = [c for c in ("x", "y") if c not in df.columns]
    if missing:
        raise InputFileError(f"{p}: missing column(s) {', '.join(missing)} (expected t, x, y, z)")
    z = df["z"].to_numpy(np.float64) if "z" in df.columns else np.full(len(df), np.nan)
    return np.column_stack([df["x"].to_numpy(np.float64), df["y"].to_numpy(np.float64), z])


def load_costmap_source(path: str | os.PathLike) -> CostmapSource:
    """A cost map ``.npz`` or a folder holding one (a run folder: ``costmap.npz`` and
    ``trajectory.csv``; a ``roughsense map`` folder: ``*_costmap.npz``). A ``map.ply`` /
    ``map.pcd`` in the folder is offered as the cloud (used only if asked for)."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"{p} does not exist (expected a cost map .npz or a run folder)")
    folder = None
    if p.is_dir():
        folder = p
        cand = [p / "costmap.npz"] if (p / "costmap.npz").is_file() else sorted(p.glob("*costmap*.npz"))
        if not cand:
            raise InputFileError(f"folder {p} holds no cost map (expected costmap.npz or *_costmap.npz)")
        if len(cand) > 1:
            raise InputFileError(
                f"folder {p} holds several cost maps ({', '.join(c.name for c in cand)}): name the one to use"
            )
        p = cand[0]
    cm = CostMap.load(p)
    traj = None
    cloud = None
    if folder is not None:
        if (folder / "trajectory.csv").is_file():
            traj = read_trajectory(folder / "trajectory.csv")
        for name in ("map.ply", "map.pcd", "cloud_map.ply"):
            if (folder / name).is_file():
                cloud = folder / name
                break
    return CostmapSource(cm, p, traj, folder, cloud)


# --------------------------------------------------------------------------------------------
# the scene
def views_of(costmap: CostMap) -> list[str]:
    """Views offered for a cost map: the scores present, the status view, then other layers."""
    out = [n for n in ("v_pc", "v_imu", "v_corrected") if n in costmap]
    out.append(STATUS_VIEW)
    skip = {"normal_x", "normal_y", "normal_z", "status"}
    out += [n for n in costmap.names if n not in out and n not in skip]
    return out


def check_view(costmap: CostMap, view: str) -> str:
    if view != STATUS_VIEW and view not in costmap:
        raise CostMapError(f"cost map has no layer '{view}' (views: {', '.join(views_of(costmap))})")
    return view


def view_range(costmap: CostMap, view: str) -> tuple[float, float]:
    """Colour range: [0, 1] for the normalised scores, else the layer's finite min..max."""
    if view in UNIT_LAYERS:
        return 0.0, 1.0
    a = costmap[view]
    k = a[np.isfinite(a)]
    if not k.size:
        return 0.0, 1.0
    lo, hi = float(k.min()), float(k.max())
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def status_classes(costmap: CostMap) -> np.ndarray:
    """Index into :data:`STATUS_CLASSES` of every cell (int8, ``[row, col]``)."""
    shape = costmap.geometry.shape
    cls = np.full(shape, 4, np.int8)
    base = costmap["v_pc"] if "v_pc" in costmap else None
    if "status" in costmap:
        st = costmap["status"]
        cls[(st == 2) | (st == 3)] = 3
    if base is not None:
        cls[np.isfinite(base)] = 2
    if "filled" in costmap:
        cls[costmap["filled"] == 1] = 1
    obs = np.zeros(shape, bool)
    if "observed" in costmap:
        obs |= costmap["observed"] > 0
    if "v_imu" in costmap:
        obs |= np.isfinite(costmap["v_imu"])
    cls[obs] = 0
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


@dataclass
class Scene:
    """What a 3D view shows. ``cloud`` [m] (n, 3) optional; ``trajectory`` [m] (n, 2|3) optional."""

    costmap: CostMap
    view: str = ""
    cloud: np.ndarray | None = None
    trajectory: np.ndarray | None = None
    show_trajectory: bool = True
    show_observed: bool = True
    vmin: float | None = None
    vmax: float | None = None
    cmap: str = CMAP
    point_size: float = 2.0
    max_points: int = 2_000_000
    title: str | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        if not self.view:
            self.view = self.costmap.default_layer()
        check_view(self.costmap, self.view)
        if self.cloud is not None:
            c = np.asarray(self.cloud, np.float64)
            if c.ndim != 2 or c.shape[1] < 3:
                raise CostMapError(f"scene cloud: expected (n, 3) points, got shape {c.shape}")
            c = c[np.isfinite(c[:, :3]).all(axis=1), :3]
            if len(c) > self.max_points:
                c = c[np.sort(np.random.default_rng(0).choice(len(c), self.max_points, replace=False))]
            self.cloud = c
        if self.trajectory is not None:
            t = np.asarray(self.trajectory, np.float64)
            if t.ndim != 2 or t.shape[1] not in (2, 3):
                raise CostMapError(
                    f"scene trajectory: expected (n, 2) or (n, 3) positions, got shape {t.shape}"
                )
            self.trajectory = t

    @classmethod
    def from_source(cls, src: CostmapSource, layer: str | None = None, cloud=None, **kw) -> Scene:
        """A scene of a loaded source; ``cloud`` is a path or an (n, 3) array (``True``: the
        folder's map.ply)."""
        if cloud is True:
            cloud = src.cloud_path
            if cloud is None:
                raise InputFileError(f"no map cloud (map.ply / map.pcd) beside {src.costmap_path}")
        if cloud is not None and not isinstance(cloud, np.ndarray):
            from roughsense.io.clouds import read_cloud

            cloud = read_cloud(cloud).points
        return cls(src.costmap, layer or "", cloud=cloud, trajectory=src.trajectory, **kw)

    @property
    def views(self) -> list[str]:
        return views_of(self.costmap)

    def with_view(self, view: str) -> Scene:
        return replace(self, view=check_view(self.costmap, view), cloud=self.cloud)

    def color_range(self) -> tuple[float, float]:
        lo, hi = view_range(self.costmap, self.view) if self.view != STATUS_VIEW else (0.0, 1.0)
        return (lo if self.vmin is None else self.vmin, hi if self.vmax is None else self.vmax)

    def heading(self) -> str:
        if self.title:
            return self.title
        s = self.costmap.summary(self.view) if self.view != STATUS_VIEW else None
        name = VIEW_TITLES.get(self.view, LAYER_LABELS.get(self.view, self.view))
        return name if s is None else f"{name}\n{s['known']} of {s['cells']} cells known"

    def legend_heading(self) -> str:
        """Two short lines for the legend strip: the view and how many cells are known."""
        name = self.title or {
            "v_pc": "V_pc (predicted)",
            "v_imu": "V_imu (observed)",
            "v_corrected": "V_corrected",
            STATUS_VIEW: "cell status",
        }.get(self.view, self.view)
        layer = self.view if self.view != STATUS_VIEW else self.costmap.default_layer()
        if layer not in self.costmap:
            return name
        s = self.costmap.summary(layer)
        return f"{name}\n{s['known']} / {s['cells']} cells known"

    # -- geometry -------------------------------------------------------------------------
    def cell_heights(self) -> np.ndarray:
        cm = self.costmap
        return cm["z"].astype(np.float64) if "z" in cm else np.zeros(cm.geometry.shape)

    def terrain(self):
        """The terrain geometry: the coloured cloud, or the mesh of cell planes."""
        import open3d as o3d

        lo, hi = self.color_range()
        cols = cell_colors(self.costmap, self.view, lo, hi, self.cmap)
        g = self.costmap.geometry
        if self.cloud is not None:
            r, c = g.index_of(self.cloud[:, 0], self.cloud[:, 1])
            inside = g.inside(r, c)
            rgb = np.tile(np.asarray(UNKNOWN_RGB), (len(self.cloud), 1))
            rgb[inside] = cols[r[inside], c[inside]]
            pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(self.cloud))
            pcd.colors = o3d.utility.Vector3dVector(rgb)
            # normals make Open3D's renderer several times faster (unlit: they do not change colours)
            pcd.normals = o3d.utility.Vector3dVector(np.tile([0.0, 0.0, 1.0], (len(self.cloud), 1)))
            return pcd
        return cell_plane_mesh(self.costmap, cols)

    def trajectory_ribbon(self):
        if self.trajectory is None or len(self.trajectory) < 2:
            return None
        t = self.trajectory
        z = t[:, 2].copy() if t.shape[1] == 3 else np.full(len(t), np.nan)
        g = self.costmap.geometry
        zc = self.cell_heights()
        r, c = g.index_of(t[:, 0], t[:, 1])
        inside = g.inside(r, c)
        ground = np.full(len(t), np.nan)
        ground[inside] = zc[r[inside], c[inside]]
        z = np.where(np.isfinite(ground), ground, z)
        if not np.isfinite(z).any():
            z[:] = 0.0
        z = _fill_nan(z)
        pts = np.column_stack([t[:, 0], t[:, 1], z + TRAJECTORY_LIFT])
        return ribbon_mesh(pts, self.trajectory_width(), TRAJECTORY_RGB)

    def trajectory_width(self) -> float:
        """Width [m] of the drawn path: a third of a cell, at least 1/250 of the map's diagonal."""
        lo, hi = self.bounds()
        return max(self.costmap.geometry.resolution / 3.0, float(np.hypot(*(hi - lo)[:2])) / 250.0)

    def observed_mask(self) -> np.ndarray:
        cm = self.costmap
        if "observed" in cm:
            return cm["observed"] > 0
        if "v_imu" in cm:
            return np.isfinite(cm["v_imu"])
        return np.zeros(cm.geometry.shape, bool)

    def observed_outlines(self):
        obs = self.observed_mask()
        if not obs.any():
            return None
        g = self.costmap.geometry
        xc, yc = g.centers()
        zc = self.cell_heights()
        z = np.where(np.isfinite(zc), zc, np.nanmedian(zc) if np.isfinite(zc).any() else 0.0)
        h = 0.42 * g.resolution  # inset so neighbouring outlines stay apart
        w = 0.1 * g.resolution
        cx, cy, cz = xc[obs], yc[obs], z[obs] + OBSERVED_LIFT
        # four thin quads per cell: bottom, right, top, left sides of the outline
        sides = np.array(
            [
                [[-h, -h], [h, -h], [h, -h + w], [-h, -h + w]],
                [[h - w, -h], [h, -h], [h, h], [h - w, h]],
                [[-h, h - w], [h, h - w], [h, h], [-h, h]],
                [[-h, -h], [-h + w, -h], [-h + w, h], [-h, h]],
            ]
        )
        quads = np.empty((cx.size, 4, 4, 3))
        quads[..., 0] = cx[:, None, None] + sides[None, :, :, 0]
        quads[..., 1] = cy[:, None, None] + sides[None, :, :, 1]
        quads[..., 2] = cz[:, None, None]
        return quads_mesh(quads.reshape(-1, 4, 3), OBSERVED_RGB)

    def geometries(self) -> list[tuple[str, object, str]]:
        """(name, Open3D geometry, kind) with kind 'points' | 'mesh'."""
        out = [("terrain", self.terrain(), "points" if self.cloud is not None else "mesh")]
        if self.show_observed:
            ob = self.observed_outlines()
            if ob is not None:
                out.append(("observed", ob, "mesh"))
        if self.show_trajectory:
            tr = self.trajectory_ribbon()
            if tr is not None:
                out.append(("trajectory", tr, "mesh"))
        return out

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(min xyz, max xyz) [m] of what is drawn: the cells with a height (the whole grid if
        none has one), the cloud and the trajectory."""
        g = self.costmap.geometry
        zc = self.cell_heights()
        has = np.isfinite(zc)
        if has.any():
            rows, cols = np.nonzero(has)
            x0 = (g.index0[0] + cols.min()) * g.resolution
            x1 = (g.index0[0] + cols.max() + 1) * g.resolution
            y0 = (g.index0[1] + rows.min()) * g.resolution
            y1 = (g.index0[1] + rows.max() + 1) * g.resolution
            zk = zc[has]
            lo, hi = np.array([x0, y0, zk.min()]), np.array([x1, y1, zk.max()])
        else:
            x0, x1, y0, y1 = g.extent
            lo, hi = np.array([x0, y0, 0.0]), np.array([x1, y1, 0.0])
        extra = []
        if self.cloud is not None and len(self.cloud):
            extra += [self.cloud.min(axis=0), self.cloud.max(axis=0)]
        if self.show_trajectory and self.trajectory is not None and len(self.trajectory):
            t = self.trajectory[:, :2]
            extra += [np.r_[t.min(axis=0), lo[2]], np.r_[t.max(axis=0), hi[2]]]
        for e in extra:
            lo, hi = np.minimum(lo, e), np.maximum(hi, e)
        return lo, hi


def _fill_nan(z: np.ndarray) -> np.ndarray:
    ok = np.isfinite(z)
    if ok.all():
        return z
    idx = np.arange(len(z))
    return np.interp(idx, idx[ok], z[ok])


def quads_mesh(quads: np.ndarray, rgb) -> object:
    """A uniformly coloured TriangleMesh of quads ``(m, 4, 3)`` (corners counter-clockwise seen
    from above). Paths and outlines are drawn as such thin quads rather than Open3D line sets,
    whose on-screen width depends on the camera projection."""
    import open3d as o3d

    m = len(quads)
    base = np.arange(m)[:, None] * 4
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(quads.reshape(-1, 3)), o3d.utility.Vector3iVector(tris.astype(np.int32))
    )
    mesh.vertex_colors = o3d.utility.Vector3dVector(np.tile(np.asarray(rgb, float), (4 * m, 1)))
    mesh.vertex_normals = o3d.utility.Vector3dVector(np.tile([0.0, 0.0, 1.0], (4 * m, 1)))
    return mesh


def _decimate(p: np.ndarray, step: float) -> np.ndarray:
    """Keep the points of a polyline at least ``step`` [m] (in x, y) after the last kept one,
    and the last point: a 30 Hz trajectory has far more points than a drawing needs (and many
    tiny overlapping quads make software rendering very slow)."""
    if len(p) < 3:
        return p
    keep = [0]
    last = p[0, :2]
    for i in range(1, len(p) - 1):
        if np.hypot(*(p[i, :2] - last)) >= step:
            keep.append(i)
            last = p[i, :2]
    keep.append(len(p) - 1)
    return p[keep]


def ribbon_mesh(pts: np.ndarray, width: float, rgb) -> object:
    """A flat ribbon ``width`` [m] wide along a polyline ``(n, 3)``: one quad per segment plus a
    square at each joint so that bends have no gaps."""
    p = _decimate(np.asarray(pts, np.float64), width)
    d = np.diff(p[:, :2], axis=0)
    L = np.hypot(d[:, 0], d[:, 1])
    keep = L > 1e-9
    a, b, d, L = p[:-1][keep], p[1:][keep], d[keep], L[keep]
    if not len(a):
        return None
    nrm = np.column_stack([-d[:, 1], d[:, 0]]) / L[:, None] * (width / 2.0)
    q = np.empty((len(a), 4, 3))
    q[:, 0, :2], q[:, 1, :2] = a[:, :2] - nrm, b[:, :2] - nrm
    q[:, 2, :2], q[:, 3, :2] = b[:, :2] + nrm, a[:, :2] + nrm
    q[:, 0, 2] = q[:, 3, 2] = a[:, 2]
    q[:, 1, 2] = q[:, 2, 2] = b[:, 2]
    h = width / 2.0
    j = p[1:-1] if len(p) > 2 else p[:0]
    sq = np.empty((len(j), 4, 3))
    for k, (ox, oy) in enumerate(((-h, -h), (h, -h), (h, h), (-h, h))):
        sq[:, k, 0], sq[:, k, 1], sq[:, k, 2] = j[:, 0] + ox, j[:, 1] + oy, j[:, 2]
    return quads_mesh(np.concatenate([q, sq]), rgb)


def fill_heights(z: np.ndarray, cells: int) -> np.ndarray:
    """Heights of cells without one within ``cells`` of cells with one: the mean of the 3 x 3
    neighbours, grown one ring at a time (the rest stays NaN)."""
    from scipy.ndimage import uniform_filter

    z = z.copy()
    for _ in range(int(cells)):
        ok = np.isfinite(z)
        if ok.all():
            break
        s = uniform_filter(np.where(ok, z, 0.0), size=3, mode="constant")
        n = uniform_filter(ok.astype(np.float64), size=3, mode="constant")
        grow = ~ok & (n > 1e-9)
        z[grow] = s[grow] / n[grow]
    return z


def cell_plane_mesh(costmap: CostMap, colors: np.ndarray):
    """A TriangleMesh of one square per cell with a height, lying on the cell's fitted plane
    (``normal_x/y/z`` layers) or flat at ``z``; ``colors`` is ``(ny, nx, 3)``. Cells without a
    height (no points at all) are left out — on a rover's map that is most of the rectangle —
    except holes and borders up to ``HOLE_FILL_CELLS`` cells from a cell with a height, drawn
    (grey, unknown) at their neighbours' mean height; cells with a height but no value show grey. Without a ``z`` layer every cell is
    drawn flat at 0."""
    import open3d as o3d

    g = costmap.geometry
    z = costmap["z"].astype(np.float64) if "z" in costmap else np.zeros(g.shape)
    if not np.isfinite(z).any():
        raise CostMapError("cost map has no cell with a height ('z') to draw; pass the map cloud instead")
    z = fill_heights(z, HOLE_FILL_CELLS)
    keep = np.isfinite(z)
    xc, yc = g.centers()
    h = g.resolution / 2.0 * 1.03  # a little overlap hides the cracks between tilted neighbours
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    sx = np.zeros(g.shape)
    sy = np.zeros(g.shape)
    if all(n in costmap for n in ("normal_x", "normal_y", "normal_z")):
        nx_, ny_, nz_ = (costmap[n].astype(np.float64) for n in ("normal_x", "normal_y", "normal_z"))
        ok = np.isfinite(nx_) & np.isfinite(ny_) & np.isfinite(nz_) & (np.abs(nz_) > 0.2)
        sx[ok] = -nx_[ok] / nz_[ok]  # dz/dx of the plane n . p = d
        sy[ok] = -ny_[ok] / nz_[ok]
    xc, yc, z, sx, sy, colors = xc[keep], yc[keep], z[keep], sx[keep], sy[keep], colors[keep]
    n = int(keep.sum())
    verts = np.empty((n, 4, 3))
    verts[:, :, 0] = xc.reshape(-1, 1) + corners[None, :, 0]
    verts[:, :, 1] = yc.reshape(-1, 1) + corners[None, :, 1]
    verts[:, :, 2] = (
        z.reshape(-1, 1) + sx.reshape(-1, 1) * corners[None, :, 0] + sy.reshape(-1, 1) * corners[None, :, 1]
    )
    base = np.arange(n)[:, None] * 4
    tris = np.concatenate([base + [0, 1, 2], base + [0, 2, 3]], axis=1).reshape(-1, 3)
    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(verts.reshape(-1, 3)), o3d.utility.Vector3iVector(tris.astype(np.int32))
    )
    mesh.vertex_colors = o3d.utility.Vector3dVector(np.repeat(colors.reshape(-1, 3), 4, axis=0))
    # explicit unit normals (the plane's): without normals Open3D's renderer takes ~30 ms per
    # triangle, and normals computed by Open3D on tiny or flat faces can hold denormals / NaN
    # that make software rasterisers 100 times slower
    nrm = np.column_stack([-sx, -sy, np.ones_like(sx)])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    mesh.vertex_normals = o3d.utility.Vector3dVector(np.repeat(nrm, 4, axis=0))
    return mesh


# --------------------------------------------------------------------------------------------
# materials, cameras (shared by the window and the offscreen renderer)
def _material(kind: str, scene: Scene):
    return _material_kind(kind, scene.point_size)


def _material_kind(kind: str, point_size: float = 2.0):
    from open3d.visualization import rendering

    m = rendering.MaterialRecord()
    m.shader = "defaultUnlit"
    m.point_size = float(point_size)
    return m


def _unlit_setup(o3d_scene) -> None:
    """Background, no tone mapping (exact colours), and no lights or shadows: everything is
    unlit, and the sun's shadow maps would cost software renderers seconds per frame."""
    o3d_scene.set_background([*BACKGROUND_RGB, 1.0])
    o3d_scene.view.set_post_processing(False)
    o3d_scene.scene.enable_sun_light(False)
    o3d_scene.scene.enable_indirect_light(False)
    o3d_scene.view.set_shadowing(False)


def add_to_scene(o3d_scene, scene: Scene) -> None:
    """Add the scene's geometries to an ``open3d.visualization.rendering.Open3DScene``."""
    for name, geom, kind in scene.geometries():
        o3d_scene.add_geometry(name, geom, _material(kind, scene))


@dataclass(frozen=True)
class TopView:
    """The top-down camera: the world rectangle [x0, x1] x [y0, y1] at the map's mid height fills
    the image (a 2-degree perspective from far above: nearly orthographic)."""

    x0: float
    x1: float
    y0: float
    y1: float
    width: int
    height: int

    def pixel(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(column, row) pixel of world points (row 0 = top = largest y)."""
        u = (np.asarray(x) - self.x0) / (self.x1 - self.x0) * self.width
        v = (self.y1 - np.asarray(y)) / (self.y1 - self.y0) * self.height
        return u, v


def top_view(scene: Scene, width: int, height: int, margin: float = 0.03) -> TopView:
    lo, hi = scene.bounds()
    cx, cy = (lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0
    hw, hh = (hi[0] - lo[0]) / 2.0 * (1 + margin), (hi[1] - lo[1]) / 2.0 * (1 + margin)
    aspect = width / height
    if hw / hh > aspect:
        hh = hw / aspect
    else:
        hw = hh * aspect
    return TopView(cx - hw, cx + hw, cy - hh, cy + hh, width, height)


def camera_params(scene: Scene, width: int, height: int, camera: str = "oblique") -> dict:
    """The camera as plain numbers: 'top' (nearly orthographic, x right, y up, like the 2D figures)
    or 'oblique' (perspective, from the south-west, 40 degrees above the horizon)."""
    lo, hi = scene.bounds()
    center = (lo + hi) / 2.0
    if camera == "top":
        tv = top_view(scene, width, height)
        hh = (tv.y1 - tv.y0) / 2.0
        cx, cy = (tv.x0 + tv.x1) / 2.0, (tv.y0 + tv.y1) / 2.0
        # a narrow perspective from far above (nearly orthographic: exact at the map's mid
        # height, off by dz / dist elsewhere, 0.3 % per metre on a 12 m map); Filament on
        # software Vulkan renders some flat scenes very slowly in a true orthographic projection
        fov = TOP_FOV_DEG
        dist = hh / np.tan(np.radians(fov / 2.0))
        zr = float(hi[2] - lo[2])
        cz = float(center[2])
        return {
            "projection": "perspective",
            "fov": fov,
            "aspect": width / height,
            "near": max(dist - zr - 1.0, 0.1),
            "far": dist + zr + 1.0,
            "center": [cx, cy, cz],
            "eye": [cx, cy, cz + dist],
            "up": [0.0, 1.0, 0.0],
        }
    if camera == "oblique":
        radius = float(np.linalg.norm(hi - lo)) / 2.0 or 1.0
        fov = 40.0
        dist = radius / np.tan(np.radians(fov / 2.0)) * 0.8
        d = np.array([-0.45, -0.75, 0.0])
        d = d / np.linalg.norm(d) * np.cos(np.radians(40.0))
        d[2] = np.sin(np.radians(40.0))
        eye = center + d * dist
        return {
            "projection": "perspective",
            "fov": fov,
            "aspect": width / height,
            "near": 0.05,
            "far": dist * 4.0,
            "center": center.tolist(),
            "eye": eye.tolist(),
            "up": [0.0, 0.0, 1.0],
        }
    raise CostMapError(f"camera '{camera}': expected 'top' or 'oblique'")


def apply_camera(o3d_scene, params: dict) -> None:
    from open3d.visualization import rendering

    cam = o3d_scene.camera
    if params["projection"] == "ortho":
        cam.set_projection(rendering.Camera.Projection.Ortho, *params["frustum"])
    else:
        cam.set_projection(
            params["fov"], params["aspect"], params["near"], params["far"], rendering.Camera.FovType.Vertical
        )
    cam.look_at(params["center"], params["eye"], params["up"])


def setup_camera(o3d_scene, scene: Scene, width: int, height: int, camera: str = "oblique") -> None:
    """Point the camera of an Open3DScene (see :func:`camera_params`)."""
    apply_camera(o3d_scene, camera_params(scene, width, height, camera))


# --------------------------------------------------------------------------------------------
# offscreen rendering
_PROBE_OK: bool | None = None
_PROBE_CODE = """
import sys
import numpy as np
import open3d as o3d
o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
r = o3d.visualization.rendering.OffscreenRenderer(16, 16)
img = np.asarray(r.render_to_image())
r.scene.clear_geometry()
del r
sys.stderr.write("ROUGHSENSE_RENDER_OK %s\\n" % (img.shape,))
"""

INSTALL_HINT = (
    "Headless rendering needs a Vulkan driver — on Debian/Ubuntu: sudo apt-get install libvulkan1 "
    "mesa-vulkan-drivers (software Vulkan, no GPU needed) — or a working EGL/OpenGL driver "
    "(libegl1 libgl1-mesa-dri); with a GPU, its vendor driver."
)


def check_offscreen() -> None:
    """Raise :class:`RenderError` if Open3D's offscreen renderer cannot start (checked once per
    process in a subprocess, because a failed start aborts the process)."""
    global _PROBE_OK
    if _PROBE_OK or os.environ.get("ROUGHSENSE_RENDER_PROBE", "1") == "0":
        return
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE_CODE], capture_output=True, text=True, timeout=180
        )
    except subprocess.TimeoutExpired:
        raise RenderError("Open3D's offscreen renderer did not start within 180 s. " + INSTALL_HINT) from None
    if proc.returncode != 0 or "ROUGHSENSE_RENDER_OK" not in proc.stderr:
        lines = [ln.strip() for ln in (proc.stderr + proc.stdout).splitlines() if ln.strip()]
        why = "; ".join(lines[-3:]) if lines else f"exit status {proc.returncode}"
        raise RenderError(
            f"Open3D's offscreen renderer cannot start on this machine ({why}). " + INSTALL_HINT
        )
    _PROBE_OK = True


class _QuietStdout:
    """Silence C-level stdout (Filament prints its engine banner there) while a renderer starts."""

    def __enter__(self):
        try:
            sys.stdout.flush()
            self.fd = os.dup(1)
            self.null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(self.null, 1)
        except (OSError, ValueError, AttributeError):
            self.fd = None
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.dup2(self.fd, 1)
            os.close(self.fd)
            os.close(self.null)
        return False


def render_image(scene: Scene, width: int = 1280, height: int = 960, camera: str = "oblique") -> np.ndarray:
    """Render the 3D scene offscreen: uint8 RGB ``(height, width, 3)``.

    Each render runs in a short-lived worker process (about 1.5 s of start-up): Open3D's
    renderer aborts the whole process when it cannot start, allows only one renderer at a time,
    and on software Vulkan later frames of a long-lived renderer can take minutes. Set
    ``ROUGHSENSE_RENDER_INPROCESS=1`` to render in this process instead (a GPU machine).
    """
    if width < 16 or height < 16:
        raise CostMapError(f"render size {width} x {height}: expected at least 16 x 16 pixels")
    cam = camera_params(scene, int(width), int(height), camera)
    if os.environ.get("ROUGHSENSE_RENDER_INPROCESS", "0") == "1":
        check_offscreen()
        return _render_now(scene.geometries, cam, int(width), int(height), scene.point_size)
    return _render_in_worker(scene.geometries(), cam, int(width), int(height), scene.point_size)


def _render_now(make_geoms, cam: dict, width: int, height: int, point_size: float) -> np.ndarray:
    """Render in this process. ``make_geoms()`` builds the Open3D geometries *after* the
    renderer exists: meshes built before it render up to 50 times slower on software Vulkan."""
    import open3d as o3d
    from open3d.visualization import rendering

    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    with _QuietStdout():
        r = rendering.OffscreenRenderer(width, height)
    try:
        _unlit_setup(r.scene)
        for name, geom, kind in make_geoms():
            r.scene.add_geometry(name, geom, _material_kind(kind, point_size))
        apply_camera(r.scene, cam)
        img = np.asarray(r.render_to_image()).copy()
    finally:
        r.scene.clear_geometry()  # Filament aborts if materials outlive their renderables
        del r
    return img[..., :3]


def _render_in_worker(geoms, cam: dict, width: int, height: int, point_size: float) -> np.ndarray:
    import json
    import tempfile

    arrays = {}
    kinds = []
    for i, (name, g, kind) in enumerate(geoms):
        kinds.append([name, kind])
        if kind == "points":
            arrays[f"p{i}"] = np.asarray(g.points, np.float64)
            arrays[f"c{i}"] = np.asarray(g.colors, np.float64)
        else:
            arrays[f"p{i}"] = np.asarray(g.vertices, np.float64)
            arrays[f"t{i}"] = np.asarray(g.triangles, np.int32)
            arrays[f"c{i}"] = np.asarray(g.vertex_colors, np.float64)
            arrays[f"n{i}"] = np.asarray(g.vertex_normals, np.float64)
    header = {"kinds": kinds, "camera": cam, "width": width, "height": height, "point_size": point_size}
    with tempfile.TemporaryDirectory(prefix="roughsense-render-") as tmp:
        src, dst = Path(tmp) / "scene.npz", Path(tmp) / "image.npy"
        np.savez(src, header=np.array(json.dumps(header)), **arrays)
        try:
            proc = subprocess.run(
                [sys.executable, "-m", "roughsense.viz.scene3d", "--render-worker", str(src), str(dst)],
                capture_output=True,
                text=True,
                timeout=900,
            )
        except subprocess.TimeoutExpired:
            raise RenderError(
                "Open3D's offscreen renderer did not finish within 900 s. " + INSTALL_HINT
            ) from None
        if proc.returncode != 0 or not dst.is_file():
            lines = [
                ln.strip()
                for ln in (proc.stderr + proc.stdout).splitlines()
                if ln.strip() and "GLFW" not in ln
            ]
            why = "; ".join(lines[-3:]) if lines else f"exit status {proc.returncode}"
            raise RenderError(
                f"Open3D's offscreen renderer failed (exit status {proc.returncode}: {why}). " + INSTALL_HINT
            )
        return np.load(dst)


def _worker_main(src: str, dst: str) -> int:
    """Entry of the render worker: scene arrays in, image array out."""
    import json

    import open3d as o3d

    with np.load(src) as z:
        header = json.loads(str(z["header"]))
        arrays = {k: z[k] for k in z.files if k != "header"}

    def make_geoms():
        geoms = []
        for i, (name, kind) in enumerate(header["kinds"]):
            z = arrays
            if kind == "points":
                g = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(z[f"p{i}"]))
                g.colors = o3d.utility.Vector3dVector(z[f"c{i}"])
                g.normals = o3d.utility.Vector3dVector(np.tile([0.0, 0.0, 1.0], (len(g.points), 1)))
            else:
                g = o3d.geometry.TriangleMesh(
                    o3d.utility.Vector3dVector(z[f"p{i}"]), o3d.utility.Vector3iVector(z[f"t{i}"])
                )
                g.vertex_colors = o3d.utility.Vector3dVector(z[f"c{i}"])
                g.vertex_normals = o3d.utility.Vector3dVector(z[f"n{i}"])
            geoms.append((name, g, kind))
        return geoms

    img = _render_now(make_geoms, header["camera"], header["width"], header["height"], header["point_size"])
    with open(dst, "wb") as fh:
        np.save(fh, img)
    return 0


def legend_width(width: int, height: int) -> int:
    return int(min(max(180, height // 4), width // 3))


def legend_image(scene: Scene, width: int, height: int) -> np.ndarray:
    """The legend strip (uint8 RGB ``(height, width, 3)``): heading, colour bar or class
    patches, and the unknown / trajectory / observed keys."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib import cm as mcm
    from matplotlib import colors as mcolors
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dpi = 100
    fig = plt.figure(figsize=(width / dpi, height / dpi), dpi=dpi, facecolor="white")
    fs = max(6.0, min(10.0, height / 60.0))
    fig.text(0.5, 0.985, scene.legend_heading(), ha="center", va="top", fontsize=fs, linespacing=1.3)
    handles = []
    if scene.view == STATUS_VIEW:
        handles += [Patch(facecolor=c, edgecolor="grey", label=lab) for lab, c in STATUS_CLASSES]
        legend_top = 0.88
    else:
        lo, hi = scene.color_range()
        cax = fig.add_axes([0.12, 0.34, 0.16, 0.50])
        sm = mcm.ScalarMappable(norm=mcolors.Normalize(lo, hi), cmap=scene.cmap)
        cb = fig.colorbar(sm, cax=cax)
        cb.ax.tick_params(labelsize=fs * 0.9)
        cb.set_label(LAYER_LABELS.get(scene.view, scene.view), fontsize=fs)
        handles.append(Patch(facecolor=UNKNOWN_RGB, edgecolor="grey", label="unknown"))
        legend_top = 0.30
    if scene.show_trajectory and scene.trajectory is not None:
        handles.append(Line2D([], [], color=TRAJECTORY_RGB, lw=2, label="driven path"))
    if scene.show_observed and scene.observed_mask().any():
        handles.append(Patch(facecolor="#555555", edgecolor=OBSERVED_RGB, lw=1.5, label="observed cell"))
    if handles:
        fig.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=(0.02, legend_top),
            fontsize=fs * 0.85,
            frameon=False,
            handlelength=1.4,
        )
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    if img.shape[:2] != (height, width):  # guard against backend rounding
        out = np.full((height, width, 3), 255, np.uint8)
        h, w = min(height, img.shape[0]), min(width, img.shape[1])
        out[:h, :w] = img[:h, :w]
        img = out
    return img


def render_composite(
    scene: Scene, width: int = 1280, height: int = 960, camera: str = "oblique", legend: bool = True
) -> np.ndarray:
    """The 3D render with the legend strip on its right: uint8 RGB exactly ``(height, width, 3)``."""
    lw = legend_width(width, height) if legend else 0
    img = render_image(scene, width - lw, height, camera)
    if lw:
        img = np.concatenate([img, legend_image(scene, lw, height)], axis=1)
    return img


def png_bytes(img: np.ndarray) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(img, np.uint8), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def render_png(
    scene: Scene,
    path: str | os.PathLike,
    width: int = 1280,
    height: int = 960,
    camera: str = "oblique",
    legend: bool = True,
) -> Path:
    """Render the scene offscreen to a ``width`` x ``height`` PNG (legend strip on the right)."""
    data = png_bytes(render_composite(scene, width, height, camera, legend))
    p = Path(path)
    with atomic_path(p) as tmp:
        tmp.write_bytes(data)
    return p


# --------------------------------------------------------------------------------------------
# interactive window
KEY_HELP = (
    "1 V_pc   2 V_imu   3 V_corrected   4 status/unknown\n"
    "N / Space next layer   T trajectory   O observed cells\n"
    "V top / oblique view   R reset view   Q / Esc quit"
)


def has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def show_window(scene: Scene, width: int = 1400, height: int = 900, title: str = "RoughSense") -> None:
    """Open an interactive Open3D window (blocks until it is closed).

    The 3D view on the left (mouse: rotate / pan / zoom), a panel on the right with the legend,
    a layer selector and toggles; keys: 1-4 switch V_pc / V_imu / V_corrected / status, N or
    Space cycles through all layers, T and O toggle the trajectory and the observed cells, V
    switches top-down / oblique, R resets the view, Q or Esc closes.
    """
    if not has_display():
        raise RenderError(
            "no display (DISPLAY / WAYLAND_DISPLAY unset): render offscreen instead, "
            "e.g. roughsense view ... --png view.png"
        )
    import open3d as o3d
    from open3d.visualization import gui, rendering

    app = gui.Application.instance
    try:
        app.initialize()
    except Exception as e:  # Open3D raises RuntimeError without a usable windowing system
        raise RenderError(f"Open3D cannot open a window: {e}. " + INSTALL_HINT) from None
    state = {"scene": scene, "camera": "oblique"}
    win = app.create_window(title, width, height)
    em = win.theme.font_size
    widget = gui.SceneWidget()
    widget.scene = rendering.Open3DScene(win.renderer)
    _unlit_setup(widget.scene)
    panel = gui.Vert(0.4 * em, gui.Margins(0.6 * em, 0.6 * em, 0.6 * em, 0.6 * em))
    lw, lh = 240, 340
    legend = gui.ImageWidget(o3d.geometry.Image(legend_image(scene, lw, lh)))
    combo = gui.Combobox()
    views = scene.views
    for v in views:
        combo.add_item(v)
    combo.selected_index = views.index(scene.view) if scene.view in views else 0
    cb_traj = gui.Checkbox("driven path (T)")
    cb_traj.checked = scene.show_trajectory
    cb_obs = gui.Checkbox("observed cells (O)")
    cb_obs.checked = scene.show_observed
    panel.add_child(gui.Label("layer"))
    panel.add_child(combo)
    panel.add_child(cb_traj)
    panel.add_child(cb_obs)
    panel.add_child(legend)
    panel.add_child(gui.Label(KEY_HELP))
    win.add_child(widget)
    win.add_child(panel)

    def rebuild(new: Scene, reset_camera: bool = False):
        state["scene"] = new
        widget.scene.clear_geometry()
        add_to_scene(widget.scene, new)
        legend.update_image(o3d.geometry.Image(legend_image(new, lw, lh)))
        if reset_camera:
            r = win.content_rect
            setup_camera(widget.scene, new, max(r.width - 20 * em, 16), max(r.height, 16), state["camera"])
        win.post_redraw()

    def set_view(v: str):
        if v in views:
            combo.selected_index = views.index(v)
            rebuild(state["scene"].with_view(v))

    def on_layout(ctx):
        r = win.content_rect
        pw = min(22 * em, r.width // 3)
        widget.frame = gui.Rect(r.x, r.y, r.width - pw, r.height)
        panel.frame = gui.Rect(r.get_right() - pw, r.y, pw, r.height)

    def toggle(attr: str, box):
        s = state["scene"]
        new = replace(s, **{attr: not getattr(s, attr)})
        box.checked = getattr(new, attr)
        rebuild(new)

    def on_key(ev):
        if ev.type != gui.KeyEvent.Type.DOWN:
            return gui.Widget.EventCallbackResult.IGNORED
        k = ev.key
        names = {gui.KeyName.ONE: "1", gui.KeyName.TWO: "2", gui.KeyName.THREE: "3", gui.KeyName.FOUR: "4"}
        if k in names:
            set_view(VIEW_KEYS[names[k]])
        elif k in (gui.KeyName.N, gui.KeyName.SPACE):
            set_view(views[(views.index(state["scene"].view) + 1) % len(views)])
        elif k == gui.KeyName.T:
            toggle("show_trajectory", cb_traj)
        elif k == gui.KeyName.O:
            toggle("show_observed", cb_obs)
        elif k == gui.KeyName.V:
            state["camera"] = "top" if state["camera"] == "oblique" else "oblique"
            rebuild(state["scene"], reset_camera=True)
        elif k == gui.KeyName.R:
            rebuild(state["scene"], reset_camera=True)
        elif k in (gui.KeyName.Q, gui.KeyName.ESCAPE):
            win.close()
        else:
            return gui.Widget.EventCallbackResult.IGNORED
        return gui.Widget.EventCallbackResult.HANDLED

    combo.set_on_selection_changed(lambda text, idx: set_view(text))
    cb_traj.set_on_checked(lambda c: rebuild(replace(state["scene"], show_trajectory=c)))
    cb_obs.set_on_checked(lambda c: rebuild(replace(state["scene"], show_observed=c)))
    widget.set_on_key(on_key)
    win.set_on_layout(on_layout)
    rebuild(scene, reset_camera=True)
    app.run()


# --------------------------------------------------------------------------------------------
# viewers: the display is optional
class NullViewer:
    """A viewer that shows nothing (the default when no display is wanted)."""

    def update(self, costmap: CostMap, trajectory=None, cloud=None) -> None:
        pass

    def show(self) -> None:
        pass

    def close(self) -> None:
        pass


class PngViewer(NullViewer):
    """Renders the latest cost map offscreen to ``path`` on ``show()`` / ``close()``."""

    def __init__(
        self, path, layer: str | None = None, width: int = 1280, height: int = 960, camera: str = "oblique"
    ):
        self.path, self.layer, self.size, self.camera = Path(path), layer, (width, height), camera
        self.scene: Scene | None = None
        self.written: Path | None = None

    def update(self, costmap: CostMap, trajectory=None, cloud=None) -> None:
        self.scene = Scene(costmap, self.layer or "", cloud=cloud, trajectory=trajectory)

    def show(self) -> None:
        if self.scene is not None:
            self.written = render_png(self.scene, self.path, *self.size, camera=self.camera)

    close = show


class WindowViewer(PngViewer):
    """Opens the interactive window on ``show()`` with the latest cost map."""

    def __init__(self, layer: str | None = None, width: int = 1400, height: int = 900):
        super().__init__(Path(os.devnull), layer, width, height)

    def show(self) -> None:
        if self.scene is not None:
            show_window(self.scene, *self.size)

    def close(self) -> None:
        pass


VIEWERS = {"none": NullViewer, "png": PngViewer, "window": WindowViewer}


def make_viewer(kind: str = "none", **kw):
    """'none' (NullViewer), 'png' (PngViewer(path=...)) or 'window' (WindowViewer)."""
    try:
        return VIEWERS[kind](**kw)
    except KeyError:
        raise CostMapError(f"viewer '{kind}': expected one of {', '.join(VIEWERS)}") from None


__all__ = [
    "Scene",
    "CostmapSource",
    "load_costmap_source",
    "read_trajectory",
    "views_of",
    "cell_colors",
    "status_classes",
    "render_image",
    "render_composite",
    "render_png",
    "legend_image",
    "show_window",
    "top_view",
    "TopView",
    "NullViewer",
    "PngViewer",
    "WindowViewer",
    "make_viewer",
    "RenderError",
    "check_offscreen",
    "STATUS_VIEW",
    "VIEW_KEYS",
]


if __name__ == "__main__":  # the render worker: python -m roughsense.viz.scene3d --render-worker IN OUT
    if len(sys.argv) == 4 and sys.argv[1] == "--render-worker":
        sys.exit(_worker_main(sys.argv[2], sys.argv[3]))
    sys.exit("usage: python -m roughsense.viz.scene3d --render-worker SCENE.npz IMAGE.npy")
