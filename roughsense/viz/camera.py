"""Cameras of the 3D view: the named cameras (:data:`CAMERAS`), the top view's world-to-pixel
map, and pointing an Open3D scene's camera."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from roughsense.errors import ArgumentError

if TYPE_CHECKING:
    from roughsense.viz.scene import Scene

TOP_FOV_DEG = 2.0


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
    """The top camera's view of a scene: its bounds plus ``margin``, widened to the image aspect."""
    lo, hi = scene.bounds()
    cx, cy = (lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0
    hw, hh = (hi[0] - lo[0]) / 2.0 * (1 + margin), (hi[1] - lo[1]) / 2.0 * (1 + margin)
    aspect = width / height
    if hw / hh > aspect:
        hh = hw / aspect
    else:
        hw = hh * aspect
    return TopView(cx - hw, cx + hw, cy - hh, cy + hh, width, height)


def top_camera(scene: Scene, width: int, height: int) -> dict:
    """Top-down, x right, y up, like the 2D figures: a narrow perspective from far above (nearly
    orthographic: exact at the map's mid height, off by dz / dist elsewhere, 0.3 % per metre on
    a 12 m map); Filament on software Vulkan renders some flat scenes very slowly in a true
    orthographic projection."""
    lo, hi = scene.bounds()
    tv = top_view(scene, width, height)
    hh = (tv.y1 - tv.y0) / 2.0
    cx, cy = (tv.x0 + tv.x1) / 2.0, (tv.y0 + tv.y1) / 2.0
    fov = TOP_FOV_DEG
    dist = hh / np.tan(np.radians(fov / 2.0))
    zr = float(hi[2] - lo[2])
    cz = float((lo[2] + hi[2]) / 2.0)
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


def oblique_camera(scene: Scene, width: int, height: int) -> dict:
    """Perspective from the south-west, 40 degrees above the horizon."""
    lo, hi = scene.bounds()
    center = (lo + hi) / 2.0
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


#: camera name -> camera parameters of a scene for an image size (the first is the default)
CAMERAS: dict[str, Callable[[Scene, int, int], dict]] = {"oblique": oblique_camera, "top": top_camera}


def camera_params(scene: Scene, width: int, height: int, camera: str = "oblique") -> dict:
    """The camera as plain numbers (see :data:`CAMERAS`); :class:`ArgumentError` for an unknown name."""
    try:
        make = CAMERAS[camera]
    except KeyError:
        raise ArgumentError(f"camera '{camera}': expected one of {', '.join(CAMERAS)}") from None
    return make(scene, width, height)


def apply_camera(o3d_scene, params: dict) -> None:
    """Point the camera of an Open3D scene by :func:`camera_params` numbers (a perspective)."""
    from open3d.visualization import rendering

    cam = o3d_scene.camera
    cam.set_projection(
        params["fov"], params["aspect"], params["near"], params["far"], rendering.Camera.FovType.Vertical
    )
    cam.look_at(params["center"], params["eye"], params["up"])


def setup_camera(o3d_scene, scene: Scene, width: int, height: int, camera: str = "oblique") -> None:
    """Point the camera of an Open3DScene (see :func:`camera_params`)."""
    apply_camera(o3d_scene, camera_params(scene, width, height, camera))


__all__ = ["CAMERAS", "TOP_FOV_DEG", "TopView", "top_view", "camera_params", "apply_camera", "setup_camera"]
