"""The vocabulary of a cost map, defined once: layer names, which layers are scores, their labels
and units, and the per-cell fit status.

Foundation module: it imports nothing from roughsense, so every layer (core, io, viz, app, cli)
may use it. Plots, the 3D viewer, exports and the notebook helpers take labels, units and value
ranges from here instead of spelling them out.

>>> from roughsense.core.layers import LAYERS, SCORE_LAYERS, Status
>>> LAYERS["v_pc_raw"].unit
'm'
>>> Status.SPARSE, Status(3).label
(<Status.SPARSE: 2>, 'degenerate')
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class Status(IntEnum):
    """Outcome of a cell's plane fit (the ``status`` layer holds these codes as float32)."""

    OK = 0  #: plane fitted
    EMPTY = 1  #: no points in the cell (after the height cut)
    SPARSE = 2  #: fewer points than ``roughness.min_points``
    DEGENERATE = 3  #: the points do not span a plane (collinear, or no valid RANSAC hypothesis)

    @property
    def label(self) -> str:
        """The lower-case name (``"ok"``, ``"empty"``, ``"sparse"``, ``"degenerate"``)."""
        return self.name.lower()


#: statuses without a plane of their own (a fill from the coarser cell may replace them)
NO_POINTS = (Status.EMPTY, Status.SPARSE)
#: statuses of cells that have points but no usable plane
UNFIT = (Status.SPARSE, Status.DEGENERATE)


@dataclass(frozen=True)
class Layer:
    """One named cost-map layer. All layers are float32 grids, NaN = unknown."""

    name: str
    label: str  #: axis / colour-bar label
    unit: str  #: physical unit; "score" = normalised, "" = dimensionless count, fraction or code
    score: bool = False  #: a normalised score in [0, 1] (vibration; exported as cost = 100 * value)
    unit_range: bool = False  #: values lie in [0, 1] (scores, fractions, flags): drawn on a fixed range
    categorical: bool = False  #: integer codes, not a quantity
    description: str = ""


def _layers(*items: Layer) -> dict[str, Layer]:
    return {item.name: item for item in items}


#: every layer the toolkit writes, in a stable order (a cost map holds any subset)
LAYERS: dict[str, Layer] = _layers(
    Layer("v_pc", "V_pc (predicted, normalised)", "score", True, True, description="predicted vibration"),
    Layer("v_pc_raw", "V_pc_hat: plane RMSE [m]", "m", description="RMSE of the point-to-plane residuals"),
    Layer("v_imu", "V_imu (observed, normalised)", "score", True, True, description="observed vibration"),
    Layer("v_imu_raw", "V_imu_hat [1/s]", "1/s", description="speed-normalised IMU acceleration std"),
    Layer(
        "v_corrected",
        "V_corrected (published correction)",
        "score",
        True,
        True,
        description="the published corrected prediction (correction.model; the self-checked choice by default)",
    ),
    Layer(
        "v_std",
        "std of V_corrected",
        "score",
        description="predictive standard deviation of V_corrected (same unit as the scores): "
        "V_corrected ± v_std is a 68 % interval",
    ),
    Layer(
        "v_hw95",
        "95 % half-width of V_corrected",
        "score",
        description="half-width of the 95 % interval of V_corrected (calibrated on its own: the "
        "errors are heavy-tailed, so it is more than 1.96 v_std)",
    ),
    Layer(
        "v_paper",
        "V_paper = alpha V_pc + beta (paper's RLS)",
        "score",
        unit_range=True,
        description="the paper's RLS line applied to V_pc, clipped to [0, 1] (v_corrected is the published score)",
    ),
    Layer(
        "fp_mean",
        "footprint mean of V_pc",
        "score",
        unit_range=True,
        description="mean of V_pc under the rover's wheels as it drives through the cell",
    ),
    Layer(
        "fp_max",
        "footprint max of V_pc",
        "score",
        unit_range=True,
        description="max of V_pc under the rover's wheels as it drives through the cell",
    ),
    Layer(
        "kr_paper",
        "kriged residual (paper model)",
        "score",
        description="kriged residual of the paper's line",
    ),
    Layer(
        "kr_full", "kriged residual (full model)", "score", description="kriged residual of the full model"
    ),
    Layer(
        "model",
        "correction model (code)",
        "",
        categorical=True,
        description="code of the correction model V_corrected came from (codes: roughsense.core.models)",
    ),
    Layer("observed", "observed by the rover", "", unit_range=True, description="1 = observed, else unknown"),
    Layer("alpha", "alpha (gain)", "", description="correction gain right after the cell's observation"),
    Layer(
        "beta", "beta (offset)", "score", description="correction offset right after the cell's observation"
    ),
    Layer("n_samples", "IMU samples per cell", "", description="IMU samples used for the cell's observation"),
    Layer(
        "n_points", "points per cell", "", description="points used by the plane fit (after the height cut)"
    ),
    Layer(
        "inlier_ratio",
        "RANSAC inlier ratio",
        "",
        unit_range=True,
        description="fraction of the cell's points within the inlier threshold",
    ),
    Layer("slope_deg", "slope [deg]", "deg", description="angle of the plane to the horizontal"),
    Layer("normal_x", "plane normal x", "", description="unit plane normal (nz >= 0), x"),
    Layer("normal_y", "plane normal y", "", description="unit plane normal (nz >= 0), y"),
    Layer("normal_z", "plane normal z", "", description="unit plane normal (nz >= 0), z"),
    Layer("z", "height [m]", "m", description="plane height at the cell centre"),
    Layer("status", "fit status", "", categorical=True, description="a Status code"),
    Layer(
        "filled", "filled from the coarser cell", "", unit_range=True, description="1 = from the coarser cell"
    ),
)

#: the normalised vibration scores in [0, 1]
SCORE_LAYERS: tuple[str, ...] = tuple(n for n, spec in LAYERS.items() if spec.score)
#: layers drawn on the fixed range [0, 1]
UNIT_RANGE_LAYERS: tuple[str, ...] = tuple(n for n, spec in LAYERS.items() if spec.unit_range)


def label(name: str) -> str:
    """The label of a layer (its name if it is not a known layer)."""
    spec = LAYERS.get(name)
    return spec.label if spec else name


__all__ = [
    "LAYERS",
    "NO_POINTS",
    "SCORE_LAYERS",
    "UNFIT",
    "UNIT_RANGE_LAYERS",
    "Layer",
    "Status",
    "label",
]
