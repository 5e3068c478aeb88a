"""Typed records passed between stages (sources -> estimator -> outputs).

Units are SI and in the field names' docstrings: seconds, metres, m/s, m/s^2. Times are float
seconds (bag stamps are converted from nanoseconds by the readers).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ImuSample:
    """One IMU sample: time [s] and linear acceleration [m/s^2] in the sensor frame."""

    t: float
    ax: float
    ay: float
    az: float


@dataclass(frozen=True)
class ImuBatch:
    """Many IMU samples: ``t`` [s] shape (n,), ``acc`` [m/s^2] shape (n, 3)."""

    t: np.ndarray
    acc: np.ndarray

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Pose:
    """Rover base pose in the map frame: time [s], position [m], orientation quaternion (x,y,z,w)."""

    t: float
    x: float
    y: float
    z: float
    qx: float = 0.0
    qy: float = 0.0
    qz: float = 0.0
    qw: float = 1.0

    @property
    def yaw(self) -> float:
        """Heading about +z [rad]."""
        return float(
            np.arctan2(
                2.0 * (self.qw * self.qz + self.qx * self.qy),
                1.0 - 2.0 * (self.qy * self.qy + self.qz * self.qz),
            )
        )


@dataclass(frozen=True)
class Speed:
    """Rover forward speed magnitude [m/s] at time [s] (from /cmd_vel, odometry or wheels)."""

    t: float
    v: float


@dataclass(frozen=True)
class CloudMap:
    """An accumulated map-frame point cloud: time [s], points [m] float64 shape (n, 3)."""

    t: float
    points: np.ndarray
    frame: str = "map"
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.points.shape[0])
