"""Point-cloud files -> float64 (n, 3) arrays [m], via Open3D (PLY, PCD, XYZ, PTS, ...) or NumPy.

Non-finite points are dropped and counted (with a warning). Errors name the file and what was
expected: a missing file, an unsupported extension, a file Open3D cannot parse as a point cloud,
or a cloud with no points.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from roughsense.errors import InputFileError, PointCloudError

OPEN3D_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts")
NUMPY_SUFFIXES = (".npy",)
SUPPORTED = OPEN3D_SUFFIXES + NUMPY_SUFFIXES


@dataclass(frozen=True)
class CloudFile:
    """A loaded cloud: finite points [m] float64 (n, 3), and what was dropped."""

    path: Path
    points: np.ndarray
    n_read: int
    n_dropped: int


def read_cloud(path: str | os.PathLike) -> CloudFile:
    """Read a point-cloud file; raise InputFileError / PointCloudError with the reason."""
    p = Path(path)
    if not p.exists():
        raise InputFileError(f"point-cloud file {p} does not exist")
    if p.is_dir():
        raise InputFileError(f"{p} is a folder, expected a point-cloud file ({', '.join(SUPPORTED)})")
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED:
        raise InputFileError(
            f"{p}: unsupported point-cloud extension '{p.suffix}' (supported: {', '.join(SUPPORTED)})"
        )
    if p.stat().st_size == 0:
        raise InputFileError(f"point-cloud file {p} is empty (0 bytes)")
    if suffix in NUMPY_SUFFIXES:
        try:
            pts = np.load(p, allow_pickle=False)
        except Exception as e:
            raise InputFileError(f"{p} is not a readable .npy array: {e}") from None
        if pts.ndim != 2 or pts.shape[1] < 3:
            raise PointCloudError(f"{p}: expected an (n, 3) array of x, y, z, got shape {pts.shape}")
        pts = np.asarray(pts[:, :3], dtype=np.float64)
    else:
        pts = _read_open3d(p)
    return _finite(p, pts)


def _read_open3d(p: Path) -> np.ndarray:
    import open3d as o3d

    if p.suffix.lower() == ".ply":
        with open(p, "rb") as fh:
            if fh.read(3) != b"ply":
                raise InputFileError(f"{p} is not a PLY file (it does not start with 'ply')")
    prev = o3d.utility.get_verbosity_level()
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    try:
        pcd = o3d.io.read_point_cloud(p, remove_nan_points=False, remove_infinite_points=False)
    finally:
        o3d.utility.set_verbosity_level(prev)
    pts = np.asarray(pcd.points, dtype=np.float64)
    if pts.shape[0] == 0:
        if _declares_zero_points(p):
            raise PointCloudError(f"point cloud {p} has no points")
        raise InputFileError(
            f"{p} could not be read as a point cloud (Open3D found no points; is it a valid {p.suffix} file?)"
        )
    return pts


def _declares_zero_points(p: Path) -> bool:
    try:
        head = p.read_bytes()[:4096].decode("ascii", "ignore").lower()
    except OSError:
        return False
    return ("element vertex 0\n" in head) or ("\npoints 0\n" in head)


def _finite(p: Path, pts: np.ndarray) -> CloudFile:
    ok = np.isfinite(pts).all(axis=1)
    dropped = int((~ok).sum())
    if dropped:
        warnings.warn(f"{p}: dropped {dropped} of {len(pts)} points with NaN/inf coordinates", stacklevel=3)
        pts = pts[ok]
    if pts.shape[0] == 0:
        raise PointCloudError(f"point cloud {p} has no finite points ({dropped} NaN/inf dropped)")
    return CloudFile(p, np.ascontiguousarray(pts), int(ok.size), dropped)


def write_cloud(path: str | os.PathLike, points: np.ndarray, colors: np.ndarray | None = None) -> Path:
    """Write points (and optional RGB in [0, 1]) with Open3D, atomically; float64 is kept."""
    import open3d as o3d

    from roughsense.io.atomic import atomic_path

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=np.float64)))
    if colors is not None:
        pcd.colors = o3d.utility.Vector3dVector(np.asarray(colors, dtype=np.float64))
    p = Path(path)
    with atomic_path(p) as tmp:
        if not o3d.io.write_point_cloud(tmp, pcd):
            raise InputFileError(f"Open3D could not write {p}")
    return p
