"""Reading what a view or an export starts from: a cost map file, or a folder holding one with
the driven trajectory (and maybe the map cloud) beside it (names: :mod:`roughsense.io.runfolder`)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.errors import InputFileError
from roughsense.io import runfolder
from roughsense.io.costmap_file import load_costmap


@dataclass
class CostmapSource:
    """A cost map and what was found beside it: the trajectory [m] (n, 3) and the folder."""

    costmap: CostMap
    costmap_path: Path
    trajectory: np.ndarray | None = None
    folder: Path | None = None
    cloud_path: Path | None = None


def load_costmap_source(path: str | os.PathLike) -> CostmapSource:
    """A cost map ``.npz`` or a folder holding one (a run folder: ``costmap.npz`` and
    ``trajectory.csv``; a ``roughsense map`` folder: ``*_costmap.npz``). A ``map.ply`` /
    ``map.pcd`` in the folder is offered as the cloud (used only if asked for)."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"{p} does not exist (expected a cost map .npz or a run folder)")
    if not p.is_dir():
        return CostmapSource(load_costmap(p), p)
    cm_path = runfolder.find_costmap(p)
    traj = p / runfolder.TRAJECTORY
    return CostmapSource(
        load_costmap(cm_path),
        cm_path,
        runfolder.read_trajectory(traj) if traj.is_file() else None,
        p,
        runfolder.find_cloud(p),
    )


__all__ = ["CostmapSource", "load_costmap_source"]
