"""Propose the normalisation maxima (``roughness.pc_max``, ``imu.imu_max``) from a recorded run.

The paper picks both by hand from a barely traversable area and lists it as a limitation. Here
they are proposed from data: a high percentile (default 99th) of the raw values over the cells of
a run — V_pc_hat over every cell with a plane fit, V_imu_hat over the observed cells — optionally
restricted to a region the user marks (``region = (xmin, xmax, ymin, ymax)`` [m], e.g. the
roughest area the rover should still cross, which then scores about 1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.errors import ArgumentError, CostMapError


@dataclass(frozen=True)
class Calibration:
    pc_max: float | None
    imu_max: float | None
    percentile: float
    n_pc: int
    n_imu: int

    def overrides(self) -> dict:
        out: dict = {}
        if self.pc_max:
            out["roughness"] = {"pc_max": round(float(self.pc_max), 6)}
        if self.imu_max:
            out["imu"] = {"imu_max": round(float(self.imu_max), 6)}
        return out

    def to_yaml(self) -> str:
        import yaml

        head = (
            f"# Normalisation maxima proposed by `roughsense calibrate` ({self.percentile:g}th percentile of "
            f"{self.n_pc} cells' V_pc_hat and {self.n_imu} observed cells' V_imu_hat).\n"
            "# Use with --config; merge into your own config file if you have one.\n"
        )
        return head + yaml.safe_dump(self.overrides(), sort_keys=False)


def propose_maxima(costmap: CostMap, percentile: float = 99.0, region=None) -> Calibration:
    """Propose pc_max [m] and imu_max [1/s] from a run's cost map (layers v_pc_raw, v_imu_raw)."""
    if not 0 < percentile <= 100:
        raise ArgumentError(f"percentile = {percentile}: expected a number in (0, 100]")
    mask = np.ones(costmap.geometry.shape, bool)
    if region is not None:
        x0, x1, y0, y1 = region
        xc, yc = costmap.geometry.centers()
        mask = (xc >= x0) & (xc <= x1) & (yc >= y0) & (yc <= y1)
        if not mask.any():
            raise CostMapError(
                f"region {region} holds no cell of the cost map (extent {costmap.geometry.extent})"
            )

    def pick(layer):
        if layer not in costmap:
            return None, 0
        v = costmap[layer][mask]
        v = v[np.isfinite(v) & (v > 0)]
        return (float(np.percentile(v, percentile)) if v.size else None), int(v.size)

    pc, n_pc = pick("v_pc_raw")
    imu, n_imu = pick("v_imu_raw")
    if pc is None and imu is None:
        raise CostMapError("the cost map has no v_pc_raw or v_imu_raw values to calibrate from")
    return Calibration(pc, imu, percentile, n_pc, n_imu)
