"""Cost map from an exported, accumulated SLAM map (PLY/PCD/XYZ/...): the offline entry point.

>>> from roughsense.app.mapping import map_cloud
>>> result = map_cloud("site.ply")                 # whole map
>>> result = map_cloud("site.ply", pose=(3, 1, 0)) # the 5 m window around a rover pose
>>> result.costmap["v_pc"]                          # float32 (ny, nx), NaN = unknown
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field

import numpy as np

from roughsense.app.progress import bar, enabled
from roughsense.config import Config
from roughsense.core.cells import CellCloud
from roughsense.core.costmap import CostMap
from roughsense.core.roughness import RoughnessResult, compute_roughness
from roughsense.errors import PointCloudError


@dataclass
class MapResult:
    """A computed cost map with what it was computed from and how long it took."""

    costmap: CostMap
    roughness: RoughnessResult
    n_points: int
    n_dropped: int
    seconds: float
    source: str = ""
    info: dict = field(default_factory=dict)

    def summary(self) -> dict:
        s = self.costmap.summary("v_pc")
        s.update(
            points=self.n_points,
            dropped=self.n_dropped,
            seconds=round(self.seconds, 3),
            filled=self.roughness.stats.get("filled", 0),
            degenerate=self.roughness.stats.get("degenerate", 0),
        )
        return s


def map_cloud(
    source: str | os.PathLike | np.ndarray,
    cfg: Config | None = None,
    pose: tuple | None = None,
    engine: str | None = None,
    progress: bool | None = None,
) -> MapResult:
    """V_pc cost map of a cloud file or an (n, 3) array: whole map, or the window around ``pose``.
    ``progress``: a bar over the plane fits on stderr (None: when stderr is a terminal)."""
    from roughsense.io.clouds import read_cloud

    cfg = cfg or Config()
    t0 = time.perf_counter()
    if isinstance(source, np.ndarray):
        pts = np.asarray(source, dtype=np.float64)
        ok = np.isfinite(pts).all(axis=1)
        dropped, pts, name = int((~ok).sum()), pts[ok], "<array>"
        if dropped:
            import warnings

            warnings.warn(f"dropped {dropped} points with NaN/inf coordinates", stacklevel=2)
    else:
        cf = read_cloud(source)
        pts, dropped, name = cf.points, cf.n_dropped, str(cf.path)
    cloud = CellCloud(pts, cfg.grid.resolution, cfg.grid.frame)
    with bar(total=len(cloud), desc="plane fits", unit="pt", show=progress, unit_scale=True) as pb:
        rough = compute_roughness(
            cloud, cfg, pose=pose, engine=engine, progress=pb.update if enabled(progress) else None
        )
    st = rough.stats
    if st["known"] == 0:
        raise PointCloudError(
            f"{name}: no cell could be fitted ({st['cells']} cells: {st['sparse']} with fewer than "
            f"{cfg.grid.min_points} points, {st['degenerate']} degenerate (collinear points), {st['empty']} empty)"
        )
    meta = {
        "source": name,
        "mode": "window" if pose is not None else "whole",
        "pose": list(map(float, pose)) if pose is not None else None,
        "engine": engine or cfg.roughness.engine,
        "pc_max": cfg.roughness.pc_max,
    }
    cm = rough.to_costmap(meta)
    return MapResult(cm, rough, len(cloud), dropped, time.perf_counter() - t0, name)
