"""Cost map from an exported, accumulated SLAM map (PLY/PCD/XYZ/...): the offline entry point.

>>> from roughsense.app.mapping import map_cloud
>>> result = map_cloud("site.ply")                 # whole map
>>> result = map_cloud("site.ply", pose=(3, 1, 0)) # the 5 m window around a rover pose
>>> result.costmap["v_pc"]                          # float32 (ny, nx), NaN = unknown

Memory follows the points and the occupied cells, never the bounding box: when the dense grid of
the cloud's rectangle would exceed the budget of :func:`roughsense.core.cells.dense_fits` (more
than 4e6 cells and more than ``MAP_CELLS_PER_POINT`` = 4 cells a point: a few far points, a long
strip, distant parts), the whole map is made block-sparse
(:func:`roughsense.core.blocks.compute_block_roughness`: ``result.sparse``, ``result.costmap`` is a
:class:`~roughsense.core.blocks.BlockCostMap` with the same cell values as the dense map), and a
window (``pose``) is fitted from the points of its cells only. Points with a coordinate beyond
:data:`~roughsense.core.cells.MAX_COORD_M` (1e8 m: not a location on Earth, e.g. a bit-flipped
float) are dropped like NaN points, counted in ``n_dropped`` and named in a warning.
"""

from __future__ import annotations

import contextlib
import os
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from roughsense.app.progress import bar, enabled
from roughsense.config import Config
from roughsense.core.blocks import BlockCostMap, compute_block_roughness
from roughsense.core.cells import MAP_CELLS_PER_POINT, MAX_COORD_M, CellCloud, dense_fits, implausible
from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry, cell_keys
from roughsense.core.kernels.binning import key_bounds
from roughsense.core.roughness import RoughnessResult, compute_roughness
from roughsense.errors import PointCloudError

if TYPE_CHECKING:
    from roughsense.io.clouds import CloudFile


@dataclass
class MapResult:
    """A computed cost map with what it was computed from and how long it took. ``costmap`` is a
    dense :class:`CostMap`, or a :class:`BlockCostMap` when the map is block-sparse (then
    ``roughness`` is None: the per-cell results are the blocks' layers)."""

    costmap: CostMap | BlockCostMap
    roughness: RoughnessResult | None
    n_points: int
    n_dropped: int
    seconds: float
    source: str = ""
    info: dict = field(default_factory=dict)

    @property
    def sparse(self) -> bool:
        return isinstance(self.costmap, BlockCostMap)

    def summary(self) -> dict:
        s = self.costmap.summary("v_pc")
        st = self.roughness.stats if self.roughness is not None else self.costmap.meta
        s.update(
            points=self.n_points,
            dropped=self.n_dropped,
            seconds=round(self.seconds, 3),
            filled=st.get("filled", 0),
            degenerate=st.get("degenerate", 0),
        )
        return s


def map_cloud(
    source: str | os.PathLike | np.ndarray | CloudFile,
    cfg: Config | None = None,
    pose: tuple | None = None,
    engine: str | None = None,
    progress: bool | None = None,
    started: float | None = None,
) -> MapResult:
    """V_pc cost map of a cloud file (a path, or a :class:`~roughsense.io.clouds.CloudFile` read
    already) or an (n, 3) array: whole map, or the window around ``pose``. ``progress``: a bar
    over the plane fits on stderr (None: when stderr is a terminal); ``started``: the
    ``time.perf_counter()`` the result's seconds count from (default: now)."""
    from roughsense.io.clouds import CloudFile, read_cloud

    cfg = cfg or Config()
    t0 = time.perf_counter() if started is None else started
    if isinstance(source, CloudFile):
        pts, dropped, name = source.points, source.n_dropped, str(source.path)
    elif isinstance(source, np.ndarray):
        pts = np.asarray(source, dtype=np.float64)
        ok = np.isfinite(pts).all(axis=1)
        dropped, pts, name = int((~ok).sum()), pts[ok], "<array>"
        if dropped:
            import warnings

            warnings.warn(f"dropped {dropped} points with NaN/inf coordinates", stacklevel=2)
    else:
        cf = read_cloud(source)
        pts, dropped, name = cf.points, cf.n_dropped, str(cf.path)
    pts, far = drop_implausible(pts, name)
    dropped += far
    g = cfg.grid
    geo = extent_geometry(pts, g.resolution, g.frame)
    meta = {
        "source": name,
        "mode": "window" if pose is not None else "whole",
        "pose": list(map(float, pose)) if pose is not None else None,
        "engine": engine or cfg.roughness.engine,
        "pc_max": cfg.roughness.pc_max,
    }
    if geo is not None and not dense_fits(geo, pts.shape[0], MAP_CELLS_PER_POINT):
        if pose is None:
            with _fit_bar(pts.shape[0], progress) as pb:
                bcm = compute_block_roughness(pts, cfg, engine=engine, progress=pb.update if pb else None)
            _check_known(bcm.meta, name, cfg)
            bcm.meta.update(meta)
            return MapResult(bcm, None, pts.shape[0], dropped, time.perf_counter() - t0, name)
        n_all, pts = pts.shape[0], window_points(pts, pose, cfg)
    else:
        n_all = pts.shape[0]
    cloud = CellCloud(pts, g.resolution, g.frame)
    with _fit_bar(len(cloud), progress) as pb:
        rough = compute_roughness(cloud, cfg, pose=pose, engine=engine, progress=pb.update if pb else None)
    _check_known(rough.stats, name, cfg)
    cm = rough.to_costmap(meta)
    return MapResult(cm, rough, n_all, dropped, time.perf_counter() - t0, name)


def _fit_bar(total: int, progress: bool | None):
    """The plane fits' progress bar; a stand-in without importing tqdm (~0.08 s) when it is off."""
    if not enabled(progress):
        return contextlib.nullcontext(None)
    return bar(total=total, desc="plane fits", unit="pt", show=progress, unit_scale=True)


def _check_known(st: dict, name: str, cfg: Config) -> None:
    if st["known"] == 0:
        raise PointCloudError(
            f"{name}: no cell could be fitted ({st['cells']} cells: {st['sparse']} with fewer than "
            f"{cfg.grid.min_points} points, {st['degenerate']} degenerate (collinear points), {st['empty']} empty)"
        )


def drop_implausible(pts: np.ndarray, name: str) -> tuple[np.ndarray, int]:
    """``pts`` without the points beyond :data:`MAX_COORD_M` (a warning names how many and the
    first), and their count."""
    bad = implausible(pts)
    n = int(bad.sum())
    if not n:
        return pts, 0
    import warnings

    first = ", ".join(f"{v:.3g}" for v in pts[np.flatnonzero(bad)[0]])
    warnings.warn(
        f"{name}: dropped {n} of {pts.shape[0]} points with a coordinate beyond ±{MAX_COORD_M:.0e} m "
        f"(not a location on Earth: a corrupt value, e.g. a bit-flipped float; the first: ({first}))",
        stacklevel=3,
    )
    return pts[~bad], n


def extent_geometry(pts: np.ndarray, resolution: float, frame: str) -> GridGeometry | None:
    """The dense grid of the points' rectangle (None for no point)."""
    if pts.shape[0] == 0:
        return None
    kx0, ky0, kx1, ky1, _ = key_bounds(np.ascontiguousarray(pts), resolution)
    return GridGeometry.from_keys(kx0, ky0, kx1, ky1, resolution, frame)


def window_points(pts: np.ndarray, pose: tuple, cfg: Config) -> np.ndarray:
    """The points of the cells the window around ``pose`` fits from: its cells and, with the
    coarse fill, the whole coarse cells they lie in (file order kept: the same fit as from all)."""
    g = cfg.grid
    w = GridGeometry.window_around(pose[0], pose[1], g.resolution, g.window, g.frame)
    f = int(g.coarse_factor) if g.fill_from_coarse else 1
    kx0, ky0 = (w.index0[0] // f) * f, (w.index0[1] // f) * f
    kx1 = ((w.index0[0] + w.nx - 1) // f + 1) * f - 1
    ky1 = ((w.index0[1] + w.ny - 1) // f + 1) * f - 1
    kx, ky = cell_keys(pts[:, 0], pts[:, 1], g.resolution)
    sel = pts[(kx >= kx0) & (kx <= kx1) & (ky >= ky0) & (ky <= ky1)]
    if sel.shape[0] == 0:
        raise PointCloudError(
            f"no point of the cloud ({pts.shape[0]} points) falls in the {g.window} m window around "
            f"({pose[0]:.2f}, {pose[1]:.2f})"
        )
    return sel
