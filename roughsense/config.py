"""Typed, validated settings with the paper's defaults.

Each section is a frozen dataclass; every field has a default, a unit and a one-line description
(``setting(...)``). ``configs/default.yaml`` documents every key and overrides nothing; a user's
YAML file overrides only the keys it names. Unknown keys and impossible values raise
:class:`~roughsense.errors.ConfigError` naming the key (``grid.resolution``).

    >>> cfg = load_config("configs/lunalab.yaml")      # or Config() for the paper's defaults
    >>> cfg.grid.resolution
    0.25
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import yaml

from roughsense.errors import ConfigError

Check = Callable[[Any], "str | None"]


def setting(default: Any, unit: str, doc: str, check: Check | None = None, choices: tuple = ()):
    """A config field: default value, unit ('-' if none), one-line doc, optional validity check."""
    meta = {"unit": unit, "doc": doc, "check": check, "choices": choices}
    if isinstance(default, (list, dict)):
        return field(default_factory=lambda d=default: _copy(d), metadata=meta)
    return field(default=default, metadata=meta)


def _copy(v):
    return [_copy(x) for x in v] if isinstance(v, list) else dict(v) if isinstance(v, dict) else v


def positive(v):
    return None if _is_num(v) and v > 0 else "must be a number > 0"


def non_negative(v):
    return None if _is_num(v) and v >= 0 else "must be a number >= 0"


def fraction(v):
    return None if _is_num(v) and 0 <= v <= 1 else "must be a number in [0, 1]"


def fraction_below_one(v):
    return None if _is_num(v) and 0 <= v < 1 else "must be a number in [0, 1)"


def int_at_least(n):
    def check(v):
        return (
            None
            if isinstance(v, int) and not isinstance(v, bool) and v >= n
            else f"must be an integer >= {n}"
        )

    return check


def int_between(lo, hi):
    def check(v):
        return (
            None
            if isinstance(v, int) and not isinstance(v, bool) and lo <= v <= hi
            else f"must be an integer in [{lo}, {hi}]"
        )

    return check


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _pair(v) -> bool:
    return isinstance(v, (list, tuple)) and len(v) == 2 and all(_is_num(x) for x in v)


def bounds(v):
    return None if _pair(v) and v[0] <= v[1] else "must be [low, high] with low <= high"


def notch_bands(v):
    if not isinstance(v, (list, tuple)) or not all(_pair(b) for b in v):
        return "must be a list of [centre_hz, width_hz] pairs, e.g. [[27.5, 5.0]]"
    for c, w in v:
        if c <= 0 or w <= 0:
            return f"band [{c}, {w}]: centre and width must be > 0 Hz"
    return None


# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GridConfig:
    """Grid geometry and the point selection for each cell."""

    resolution: float = setting(0.25, "m", "edge length of a square grid cell", positive)
    window: float = setting(5.0, "m", "edge of the local prediction window centred on the rover", positive)
    height_cut: float = setting(
        1.0,
        "m",
        "ignore points higher than this above the rover (whole-map mode: above the cell's lowest point)",
        positive,
    )
    min_points: int = setting(
        10, "points", "a cell with fewer points gets no value of its own (unknown)", int_at_least(3)
    )
    fill_from_coarse: bool = setting(
        True, "-", "give sparse cells the value of the coarser cell they lie in, flagged"
    )
    coarse_factor: int = setting(
        4, "cells", "edge of the coarser fill cell, in fine cells (at most 16)", int_at_least(2)
    )
    frame: str = setting("map", "-", "frame id of the map the cells live in")


@dataclass(frozen=True)
class RoughnessConfig:
    """Per-cell RANSAC plane fit and the point-cloud vibration proxy V_pc."""

    engine: str = setting(
        "batched",
        "-",
        "plane-fit engine: 'batched' (fast, compiled) or 'open3d' (segment_plane reference)",
        choices=("batched", "open3d"),
    )
    iterations: int = setting(
        100, "hypotheses", "RANSAC iterations (plane hypotheses) per cell", int_at_least(1)
    )
    inlier_threshold: float = setting(0.05, "m", "max point-to-plane distance of a RANSAC inlier", positive)
    score_points: int = setting(
        64,
        "points",
        "batched engine: points of a cell used to score each hypothesis (all if fewer)",
        int_at_least(3),
    )
    refine: bool = setting(True, "-", "refit the best plane by least squares on its inliers before the RMSE")
    pc_max: float = setting(
        0.05, "m", "RMSE that maps to V_pc = 1 (fixed min-max normalisation, min = 0)", positive
    )
    seed: int = setting(
        0,
        "-",
        "seed of the RANSAC sampling (per cell, independent of computation order)",
        int_between(0, 2**32 - 1),
    )
    threads: int = setting(
        1,
        "threads",
        "batched engine, whole-map passes: threads (0 = every core); results are "
        "bit-identical for any number",
        int_at_least(0),
    )


@dataclass(frozen=True)
class ImuConfig:
    """Proprioceptive observation V_imu from linear acceleration."""

    sample_rate: float = setting(200.0, "Hz", "nominal IMU sample rate", positive)
    notch_bands: list = setting(
        [[27.5, 5.0]],
        "Hz",
        "rover-induced bands removed before the norm: [[centre, width], ...]",
        notch_bands,
    )
    notch_order: int = setting(
        2, "-", "Butterworth band-stop order per band (second-order sections)", int_at_least(1)
    )
    window: int = setting(100, "samples", "sliding window k of the standard deviation", int_at_least(2))
    speed_eps: float = setting(0.05, "m/s", "floor epsilon of the speed in the speed normalisation", positive)
    standstill_speed: float = setting(
        0.05,
        "m/s",
        "below this speed the rover stands still: N, V_imu_hat and V_imu are undefined (NaN) and the "
        "sample does not enter the window (0 = the paper's max(|v|, eps) at every speed)",
        non_negative,
    )
    imu_max: float = setting(5.0, "1/s", "V_imu_hat that maps to V_imu = 1 ((m/s^2)/(m/s))", positive)
    rate_tolerance: float = setting(
        0.1,
        "-",
        "a measured rate deviating from sample_rate by more than this fraction is rejected (the notch bands "
        "would land on the wrong frequencies; usually a wrong sample_rate or imu_csv.time_unit)",
        fraction,
    )
    max_gap: float = setting(
        0.1, "s", "a step between stamps longer than this is a gap (filter state is reset)", positive
    )
    gravity: str = setting(
        "keep",
        "-",
        "'keep': norm of the filtered acceleration as measured, gravity included (the paper's input; "
        "the window std removes the constant |g| only while the speed is constant, as with the paper's constant "
        "speed commands: a varying speed makes |g|/v vary and the score measure speed changes); 'highpass': remove "
        "gravity and slow tilt per axis with a causal Butterworth high-pass at highpass_hz before the norm "
        "(use it when the speed varies, e.g. wheel odometry)",
        choices=("keep", "highpass"),
    )
    highpass_hz: float = setting(
        0.5, "Hz", "corner of the per-axis high-pass used when gravity = 'highpass'", positive
    )
    highpass_order: int = setting(2, "-", "Butterworth order of that high-pass", int_at_least(1))
    imu_max_percentile: float = setting(
        99.0,
        "%",
        "percentile of V_imu_hat (samples taken while moving) proposed as imu_max by the calibration helper",
        lambda v: None if _is_num(v) and 0 < v <= 100 else "must be a number in (0, 100]",
    )
    spectrum_segment: float = setting(
        2.0, "s", "Welch segment length of the resonance finder (resolution 1/segment Hz)", positive
    )
    spectrum_prominence: float = setting(
        10.0,
        "dB",
        "a spectral peak must stand this far above its surroundings (scipy find_peaks prominence)",
        positive,
    )
    spectrum_tolerance: float = setting(
        1.0,
        "Hz",
        "peaks of the stationary and moving spectra closer than this are the same (rover-induced) line",
        positive,
    )
    spectrum_min_width: float = setting(
        5.0,
        "Hz",
        "narrowest notch band written for a found line (the paper's 5 Hz); wider if the line is wider",
        positive,
    )
    spectrum_fmin: float = setting(
        2.0,
        "Hz",
        "peaks below this are ignored (body motion and driving dynamics, not a resonance to notch)",
        non_negative,
    )


@dataclass(frozen=True)
class ImuCsvConfig:
    """Column names and units of IMU / speed CSV files."""

    time_column: str = setting("time", "-", "IMU CSV column holding the time stamp")
    time_unit: str = setting("s", "-", "unit of the time column", choices=("s", "ms", "us", "ns"))
    accel_columns: list = setting(["ax", "ay", "az"], "-", "IMU CSV columns of linear acceleration x, y, z")
    accel_unit: str = setting("m/s^2", "-", "unit of the acceleration columns", choices=("m/s^2", "g"))
    speed_time_column: str = setting("time", "-", "speed CSV column holding the time stamp")
    speed_time_unit: str = setting(
        "s", "-", "unit of the speed CSV time column", choices=("s", "ms", "us", "ns")
    )
    speed_columns: list = setting(
        ["v"], "-", "speed CSV column(s); several are averaged in absolute value (wheels)"
    )


@dataclass(frozen=True)
class RlsConfig:
    """Online correction V_corrected = alpha * V_pc + beta by recursive least squares."""

    forgetting: float = setting(
        0.995,
        "-",
        "forgetting factor lambda",
        lambda v: None if _is_num(v) and 0 < v <= 1 else "must be a number in (0, 1]",
    )
    theta0: list = setting(
        [1.0, 0.0],
        "-",
        "initial [alpha, beta] (identity mapping)",
        lambda v: None if _pair(v) else "must be [alpha, beta]",
    )
    p0: float = setting(10.0, "-", "initial covariance P = p0 * I", positive)
    denom_floor: float = setting(1e-6, "-", "floor of the gain denominator lambda + x^T P x", positive)
    gate: float = setting(
        0.5, "score", "skip an update whose |V_imu - x^T theta| exceeds this (residual gating)", positive
    )
    gate_sigmas: float = setting(
        4.0,
        "sigma",
        "innovation gate: also skip only beyond this many expected residual std (0: fixed gate)",
        non_negative,
    )
    gate_sigma0: float = setting(
        0.1, "score", "residual std assumed before any observation (innovation gate)", positive
    )
    gate_patience: int = setting(
        10,
        "updates",
        "after this many consecutive gated residuals the change is taken as real: P is reset to "
        "p0 * I and the update is accepted (0 disables gating)",
        int_at_least(0),
    )
    alpha_bounds: list = setting([0.0, 5.0], "-", "alpha is clipped to [low, high]", bounds)
    beta_bounds: list = setting([-1.0, 1.0], "-", "beta is clipped to [low, high]", bounds)
    inflation: float = setting(
        1e-6,
        "-",
        "added to the diagonal of P when it stops being symmetric positive definite "
        "(P is reset to p0 * I if that does not restore it)",
        positive,
    )
    p_max: float = setting(
        1e6,
        "-",
        "P is reset to p0 * I when its trace exceeds this (covariance wind-up under poor excitation)",
        positive,
    )
    clip_output: bool = setting(
        True, "-", "clip the corrected score alpha * V_pc + beta to the score range [0, 1]"
    )


@dataclass(frozen=True)
class BagConfig:
    """Topics and frames read from a bag (the paper's defaults)."""

    imu_topic: str = setting("/livox/imu", "-", "sensor_msgs/Imu topic")
    cloud_topic: str = setting(
        "/cloud_map", "-", "sensor_msgs/PointCloud2 topic: accumulated SLAM map or raw scans (cloud_kind)"
    )
    pose_source: str = setting("tf", "-", "where the rover pose comes from", choices=("tf", "odom"))
    tf_topic: str = setting("/tf", "-", "tf2_msgs/TFMessage topic")
    odom_topic: str = setting(
        "/odom", "-", "nav_msgs/Odometry topic (pose if pose_source=odom; speed if speed_source=odom)"
    )
    speed_source: str = setting(
        "cmd_vel",
        "-",
        "where the speed comes from: cmd_vel, the odometry twist, or wheel joint velocities x wheel_radius",
        choices=("cmd_vel", "odom", "joint_states"),
    )
    cmd_vel_topic: str = setting("/cmd_vel", "-", "geometry_msgs/Twist (or TwistStamped) topic")
    joint_states_topic: str = setting(
        "/joint_states", "-", "sensor_msgs/JointState topic (speed if speed_source=joint_states)"
    )
    wheel_joints: list = setting(
        [], "-", "joints whose mean |velocity| is the wheel speed ([]: every joint with 'wheel' in its name)"
    )
    wheel_radius: float = setting(
        0.065, "m", "wheel radius: joint velocity [rad/s] x radius = speed (Leo Rover; Husky 0.165)", positive
    )
    auto_topics: bool = setting(
        True,
        "-",
        "a configured topic missing from the bag is replaced by the bag's only topic of the needed type "
        "(and said so); speed and pose sources fall back the same way",
    )
    cloud_kind: str = setting(
        "auto",
        "-",
        "the cloud topic holds an accumulated map (used as it is) or raw scans (accumulated here with the "
        "pose at each scan's stamp); auto: scans when the cloud's frame moves with the rover (not the map "
        "frame nor an ancestor of the base frame)",
        choices=("auto", "map", "scans"),
    )
    scan_voxel: float = setting(0.1, "m", "edge of the voxels scans are accumulated into", positive)
    scan_points_per_voxel: int = setting(
        10, "points", "raw points kept per voxel (later points of a full voxel are dropped)", int_at_least(1)
    )
    scan_extent: float = setting(
        20.0,
        "m",
        "accumulated points farther than this (horizontally) from the latest scan origin are dropped",
        positive,
    )
    scan_range: list = setting(
        [0.5, 100.0], "m", "scan points closer or farther than [min, max] from the sensor are dropped", bounds
    )
    scan_publish_period: float = setting(
        1.0, "s", "the accumulated scans are handed to the estimator this often (scan time)", positive
    )
    deskew: bool = setting(
        True,
        "-",
        "move each scan point with the pose at its own time when the scan has a per-point time field "
        "(Ouster t, Velodyne time, Livox timestamp / offset_time, Hesai timestamp)",
    )
    tf_buffer: float = setting(
        10.0, "s", "TF history kept per edge for the interpolated lookups of scans", positive
    )
    map_frame: str = setting("map", "-", "fixed frame of the map and the poses")
    base_frame: str = setting("base_footprint", "-", "rover body frame")
    tf_static_topic: str = setting(
        "/tf_static", "-", "tf2_msgs/TFMessage topic of static transforms (optional)"
    )
    stamp_source: str = setting(
        "header",
        "-",
        "time of a record: 'header' (message stamp; bag time if the stamp is zero or the message "
        "has no header) or 'bag' (receive time of every message)",
        choices=("header", "bag"),
    )
    reorder_window: float = setting(
        0.5,
        "s",
        "records are sorted by stamp within this window across topics; a record later than that is "
        "dropped (a late cloud is re-stamped instead) and reported",
        non_negative,
    )
    max_time_jump: float = setting(
        1.0,
        "s",
        "a forward step between stamps of the IMU or pose stream longer than this is reported as a time jump",
        positive,
    )
    max_pose_gap: float = setting(
        0.5, "s", "no pose for longer than this is reported as a pose gap", positive
    )
    skip_superseded_clouds: bool = setting(
        True,
        "-",
        "replay: a map cloud replaced by a newer one before the next pose is not passed on (it could "
        "not be used; the results are the same), the first cloud always is",
    )
    max_extent: float = setting(
        1000.0,
        "m",
        "cloud points farther than this (x, y) from the median of their cloud are dropped and reported "
        "(a far or bit-flipped coordinate would make the grid follow the bounding box); 0 keeps all",
        non_negative,
    )


@dataclass(frozen=True)
class EstimatorConfig:
    """When an update runs and what it observes."""

    hysteresis: float = setting(
        0.05, "m", "the rover must be this far inside a new cell before it counts as entered", non_negative
    )
    min_samples: int = setting(
        20,
        "samples",
        "a cell is observed only from at least this many IMU samples taken while moving",
        int_at_least(1),
    )
    min_speed: float = setting(
        0.02, "m/s", "samples taken slower than this are not used for observation", non_negative
    )
    log_radius: int = setting(
        12,
        "cells",
        "predictions of cells up to this many cells away are logged at each update",
        int_at_least(0),
    )


#: correction models (codes of the ``model`` layer); ``roughsense.core.models`` defines them
CORRECTION_MODELS = ("pc", "paper", "footprint", "regression", "kriging", "full", "roughsense")
REGRESSORS = ("v_pc", "fp_mean", "fp_max", "slope", "speed")


def _regressors(v):
    if not isinstance(v, (list, tuple)) or not v or any(r not in REGRESSORS for r in v):
        return f"must be a non-empty list of {', '.join(REGRESSORS)} (the intercept is always included)"
    if len(set(v)) != len(v):
        return "lists a regressor twice"
    return None


def _edges(v):
    if not isinstance(v, (list, tuple)) or not all(_is_num(x) and x > 0 for x in v):
        return "must be a list of distances > 0 [m], e.g. [1.0, 2.0]"
    if list(v) != sorted(v) or len(set(v)) != len(v):
        return "must be strictly increasing"
    return None


@dataclass(frozen=True)
class CorrectionConfig:
    """Which correction is published as V_corrected, and the parts of the RoughSense model.

    ``model: paper`` is the paper's global line (``rls`` section); ``roughsense`` (default) runs
    every part below side by side and publishes, per distance band, the one with the lowest
    discounted error so far (the self-check), starting from V_pc alone."""

    model: str = setting(
        "roughsense",
        "-",
        "published correction: pc (V_pc alone), paper (alpha V_pc + beta), footprint, regression, "
        "kriging, full, or roughsense (self-checked choice among all of them)",
        choices=CORRECTION_MODELS,
    )
    footprint: bool = setting(True, "-", "footprint part: V_pc aggregated under the rover's wheels")
    wheelbase: float = setting(0.30, "m", "distance between front and rear wheel axles (Leo Rover)", positive)
    track: float = setting(0.36, "m", "distance between left and right wheels (Leo Rover)", positive)
    regression: bool = setting(True, "-", "regression part: RLS on several regressors")
    regressors: list = setting(
        ["v_pc", "fp_mean", "fp_max"],
        "-",
        "regressors of the regression part (plus an intercept): v_pc, fp_mean, fp_max, slope, speed",
        _regressors,
    )
    coef_bounds: list = setting(
        [-5.0, 5.0], "-", "regression coefficients are clipped to [low, high]", bounds
    )
    forgetting: float = setting(
        0.995,
        "-",
        "forgetting factor of the footprint and regression RLS",
        lambda v: None if _is_num(v) and 0 < v <= 1 else "must be a number in (0, 1]",
    )
    robust: str = setting(
        "huber",
        "-",
        "outliers in the footprint and regression RLS: gate (skip, like the paper's RLS), huber "
        "(clip the residual at huber * expected std) or none",
        choices=("gate", "huber", "none"),
    )
    huber: float = setting(
        0.5,
        "sigma",
        "residual clip of robust: huber, in expected residual std (0.5: close to least absolute deviations, which fit the median error the evaluation scores)",
        positive,
    )
    kriging: bool = setting(True, "-", "spatial part: residuals of observed cells kriged to nearby cells")
    kriging_points: int = setting(
        48,
        "cells",
        "at most this many observed cells (nearest the rover) condition the kriging",
        int_at_least(2),
    )
    kriging_refit: int = setting(
        20,
        "updates",
        "the residual variogram (length scale, variance, nugget) is refitted this often",
        int_at_least(1),
    )
    kriging_max_lag: float = setting(3.0, "m", "largest distance of the empirical variogram", positive)
    length_scale0: float = setting(
        1.0, "m", "kriging length scale until the variogram has enough pairs", positive
    )
    selfcheck: bool = setting(
        True,
        "-",
        "self-check: publish per distance band the mix the evidence supports (false: model roughsense "
        "publishes its richest part, e.g. full, from the first update)",
    )
    band_edges: list = setting(
        [1.0, 2.0],
        "m",
        "self-check distance bands (rover to cell centre) are split at these distances",
        _edges,
    )
    discount: float = setting(
        0.98,
        "-",
        "self-check: weight of the past per scored observation (memory 1/(1-discount))",
        lambda v: None if _is_num(v) and 0 < v <= 1 else "must be a number in (0, 1]",
    )
    min_scored: float = setting(
        20.0,
        "observations",
        "self-check: a band keeps V_pc alone until this many (discounted) observations scored predictions in it",
        non_negative,
    )
    prior_pc: float = setting(
        0.9,
        "-",
        "self-check: weight of V_pc alone before any evidence (the other models share the rest); the "
        "published mix stays within log(1/prior_pc)/blend_rate observations' error of V_pc",
        lambda v: None if _is_num(v) and 0 < v < 1 else "must be a number in (0, 1)",
    )
    share: float = setting(
        0.0,
        "-",
        "self-check: fixed share of the exponential weights (each observation returns this fraction of "
        "the mix to the prior), so that V_pc is back within a few observations when the terrain "
        "changes under a model that led (0: plain exponential weights)",
        fraction_below_one,
    )
    interval_rate: float = setting(
        0.05,
        "-",
        "intervals: step of the quantile levels of v_std / v_hw95 per scoring observation "
        "(adaptive conformal inference: up after a miss, down after a cover, so that the coverage "
        "stays nominal while the errors drift); 0: fixed 68.27 % / 95 % levels",
        fraction_below_one,
    )
    significance: float = setting(
        0.0,
        "sigma",
        "self-check: a model replaces V_pc alone only where its paired error difference to V_pc is "
        "below zero by this many standard errors (0: no test)",
        non_negative,
    )
    early_z: float = setting(
        0.0,
        "sigma",
        "self-check: before min_scored, a band may already publish the models whose paired error "
        "difference to V_pc is below zero by this many standard errors after at least "
        "early_min observations (0: V_pc alone until min_scored)",
        non_negative,
    )
    early_min: float = setting(
        5.0, "observations", "self-check: observations before early_z may let a model in", non_negative
    )
    margin: float = setting(
        0.0,
        "-",
        "self-check: a model replaces V_pc alone only if its error is lower by this fraction",
        fraction,
    )
    blend: bool = setting(
        True, "-", "self-check: exponential-weights blend of the models instead of the single best"
    )
    blend_rate: float = setting(
        4.0,
        "1/(error*observation)",
        "self-check: exponential weights: each observation that scores a band lowers a model's "
        "log-weight by rate * (its mean error - that of V_pc)",
        positive,
    )


LIVE_QOS = ("sensor_data", "default", "latched")


@dataclass(frozen=True)
class LiveConfig:
    """roughsense live: the ROS 2 graph (DDS) it joins, the QoS it reads with, the maps it publishes."""

    domain_id: int = setting(
        -1,
        "-",
        "DDS domain id (ROS_DOMAIN_ID); -1: the ROS_DOMAIN_ID environment variable, else 0",
        lambda v: None if isinstance(v, int) and -1 <= v <= 232 else "must be -1 or a domain id 0..232",
    )
    imu_qos: str = setting(
        "sensor_data",
        "-",
        "QoS the IMU topic is read with (best effort matches any publisher)",
        choices=LIVE_QOS,
    )
    imu_depth: int = setting(
        2000,
        "messages",
        "IMU messages the reader holds while the loop is busy (10 s at 200 Hz)",
        int_at_least(1),
    )
    cloud_qos: str = setting(
        "auto",
        "-",
        "QoS the cloud topic is read with; auto: latched (reliable, transient local) for a map, "
        "sensor_data for raw scans (bag.cloud_kind: scans)",
        choices=("auto", *LIVE_QOS),
    )
    tf_qos: str = setting(
        "default", "-", "QoS of the TF topic (tf2_ros: reliable, volatile, depth 100)", choices=LIVE_QOS
    )
    speed_qos: str = setting(
        "sensor_data",
        "-",
        "QoS of the odometry / cmd_vel / joint_states topics (best effort matches reliable publishers too)",
        choices=LIVE_QOS,
    )
    cmd_vel_type: str = setting(
        "geometry_msgs/msg/Twist",
        "-",
        "message type of bag.cmd_vel_topic on the graph",
        choices=("geometry_msgs/msg/Twist", "geometry_msgs/msg/TwistStamped"),
    )
    reorder_window: float = setting(
        0.2,
        "s",
        "live records are re-sorted by stamp within this window across topics (bag.reorder_window offline); "
        "a larger window tolerates later messages and adds latency",
        non_negative,
    )
    publish_rate: float = setting(
        5.0, "Hz", "the corrected map is published after an update, at most this often", positive
    )
    topic_prefix: str = setting(
        "/roughsense", "-", "OccupancyGrid topics are PREFIX/<layer> (one per occupancy_layers entry)"
    )
    occupancy_layers: list = setting(
        ["v_corrected"], "-", "layers published as nav_msgs/OccupancyGrid (cost 0..100, -1 unknown)"
    )
    gridmap_topic: str = setting("/roughsense/grid_map", "-", "grid_map_msgs/GridMap topic ('' for none)")
    gridmap_layers: list = setting(
        ["v_pc", "v_imu", "v_corrected", "v_std", "observed", "filled", "z", "n_points"],
        "-",
        "layers of the GridMap (float32, NaN unknown; [] for every layer)",
    )
    speed_mask_topic: str = setting(
        "/speed_filter_mask",
        "-",
        "Nav2 speed-filter mask (nav_msgs/OccupancyGrid, as `export --filter speed`) topic ('' for none)",
    )
    filter_info_topic: str = setting(
        "/costmap_filter_info",
        "-",
        "nav2_msgs/CostmapFilterInfo of the mask (the speed filter's filter_info_topic; '' for none)",
    )
    speed_mask_layer: str = setting("v_corrected", "-", "layer the speed-filter mask is made of")
    speed_min: float = setting(
        25.0, "% or m/s", "speed limit at V = 1 (speed_unit; percent: 0 < speed_min <= speed_max)"
    )
    speed_max: float = setting(100.0, "% or m/s", "speed limit at V = 0 (speed_unit; percent: at most 100)")
    speed_unit: str = setting(
        "percent",
        "-",
        "unit of speed_min / speed_max: percent of the maximum speed (filter type 1) or m/s (type 2)",
        choices=("percent", "m/s"),
    )

    def __post_init__(self):
        _validate_section("live", self)
        lo, hi = self.speed_min, self.speed_max
        top, why = (
            (100.0, " <= 100 (Nav2 reads a percentage outside (0, 100] as no limit)")
            if self.speed_unit == "percent"
            else (math.inf, " (a limit of 0 means no limit to Nav2)")
        )
        if not (0.0 < lo <= hi <= top):
            raise ConfigError(
                f"live.speed_min = {lo}, live.speed_max = {hi}: expected 0 < speed_min <= speed_max{why}"
            )


@dataclass(frozen=True)
class Config:
    """All settings. ``Config()`` is the paper's defaults."""

    grid: GridConfig = field(default_factory=GridConfig)
    roughness: RoughnessConfig = field(default_factory=RoughnessConfig)
    imu: ImuConfig = field(default_factory=ImuConfig)
    imu_csv: ImuCsvConfig = field(default_factory=ImuCsvConfig)
    rls: RlsConfig = field(default_factory=RlsConfig)
    bag: BagConfig = field(default_factory=BagConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    correction: CorrectionConfig = field(default_factory=CorrectionConfig)
    live: LiveConfig = field(default_factory=LiveConfig)

    def __post_init__(self):
        for sec in fields(self):
            _validate_section(sec.name, getattr(self, sec.name))
        if self.grid.window < self.grid.resolution:
            raise ConfigError(
                f"grid.window = {self.grid.window} m is smaller than one cell "
                f"(grid.resolution = {self.grid.resolution} m)"
            )
        # capped: a window of 1e308 m or a resolution of 1e-308 m must not overflow the estimate
        side = 2 * math.floor(min(self.grid.window / (2.0 * self.grid.resolution), 1e15) + 1e-9) + 1
        if side * side > MAX_WINDOW_CELLS:
            raise ConfigError(
                f"grid.resolution = {self.grid.resolution} m: the {self.grid.window} m window alone would "
                f"need {side}x{side} = {float(side) * side:.3g} cells (~{float(side) * side * 200 / 1e9:.3g} GB); "
                f"expected at most {MAX_WINDOW_CELLS:.0e} cells: a resolution >= "
                f"{self.grid.window / math.sqrt(MAX_WINDOW_CELLS):.3g} m"
            )

        f = self.grid.coarse_factor
        if f > MAX_COARSE_FACTOR:
            c = float(min(f, 10**9)) ** 2  # a huge integer: the estimate of 1e9 says enough
            raise ConfigError(
                f"grid.coarse_factor = {_short(f)}: expected at most {MAX_COARSE_FACTOR} (a coarse fill cell of "
                f"{'>' if f > 10**9 else ''}{c:.3g} cells, which a sparse map stores whole around each lone point: "
                f"~{c * 44 * 1e6 / 1e9:.3g} GB for 1e6 scattered points)"
            )
        r = self.grid.resolution
        if r < MIN_RESOLUTION:
            raise ConfigError(
                f"grid.resolution = {r} m: expected >= {MIN_RESOLUTION} m (a cell finer than a LiDAR's ~1 cm "
                f"range noise fits noise, not terrain; one square metre would be {1 / r**2:.3g} cells, "
                f"~{240 / r**2 / 1e9:.3g} GB on the dense grid of a run)"
            )

    def replace(self, **sections: dict) -> Config:
        """A copy with some keys changed: ``cfg.replace(grid={"resolution": 0.5})``."""
        return from_dict(_merge(to_dict(self), sections))


def _short(v) -> str:
    """``repr(v)`` bounded (at most 2 levels, a few items, 60 characters a string or number): a
    value from a file may be huge, or an alias bomb that would expand without end."""
    import reprlib

    r = reprlib.Repr()
    r.maxlevel, r.maxlist, r.maxtuple, r.maxdict, r.maxset = 2, 6, 6, 4, 4
    r.maxstring, r.maxlong, r.maxother = 60, 40, 60
    return r.repr(v)


#: Most cells of the local window (grid.window / grid.resolution squared) a config may ask for.
MAX_WINDOW_CELLS = 4_000_000
#: Largest grid.coarse_factor: a sparse map's blocks are at least coarse_factor^2 cells.
MAX_COARSE_FACTOR = 16
#: Finest grid.resolution [m] a config may ask for (keys of coordinates within 1e8 m stay < 2**37).
MIN_RESOLUTION = 1e-3


def _validate_section(name: str, sec: Any) -> None:
    for f in fields(sec):
        v = getattr(sec, f.name)
        key = f"{name}.{f.name}"
        expected = f.type if isinstance(f.type, str) else f.type.__name__
        if expected == "float" and not _is_num(v):
            raise ConfigError(f"{key} = {_short(v)}: expected a finite number")
        if expected == "int" and (not isinstance(v, int) or isinstance(v, bool)):
            raise ConfigError(f"{key} = {_short(v)}: expected an integer")
        if expected == "bool" and not isinstance(v, bool):
            raise ConfigError(f"{key} = {_short(v)}: expected true or false")
        if expected == "str" and not isinstance(v, str):
            raise ConfigError(f"{key} = {_short(v)}: expected a string")
        if expected == "list" and not isinstance(v, (list, tuple)):
            raise ConfigError(f"{key} = {_short(v)}: expected a list")
        choices = f.metadata.get("choices")
        if choices and v not in choices:
            raise ConfigError(f"{key} = {_short(v)}: expected one of {', '.join(map(repr, choices))}")
        check = f.metadata.get("check")
        if check is not None:
            msg = check(v)
            if msg:
                raise ConfigError(f"{key} = {_short(v)}: {msg}")


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(base.get(k, {}), v) if isinstance(v, dict) and isinstance(base.get(k), dict) else v
    return out


def to_dict(cfg: Config) -> dict:
    """Plain nested dict of a config (lists, not tuples)."""
    return {
        s.name: {f.name: _copy(getattr(getattr(cfg, s.name), f.name)) for f in fields(getattr(cfg, s.name))}
        for s in fields(cfg)
    }


def from_dict(d: dict | None, source: str = "config") -> Config:
    """Build a validated Config from a (partial) nested dict; unknown keys are rejected."""
    d = d or {}
    if not isinstance(d, dict):
        raise ConfigError(
            f"{source}: expected a mapping of sections (grid:, roughness:, ...), got {type(d).__name__}"
        )
    sections = {s.name: s for s in fields(Config)}
    kwargs = {}
    for name, values in d.items():
        if name not in sections:
            raise ConfigError(f"{source}: unknown section {_short(name)} (known: {', '.join(sections)})")
        if values is None:
            continue
        if not isinstance(values, dict):
            raise ConfigError(f"{source}: section '{name}' must be a mapping of keys")
        cls = sections[name].default_factory
        known = {f.name: f for f in fields(cls)}
        for k in values:
            if k not in known:
                raise ConfigError(
                    f"{source}: unknown key {_short(f'{name}.{k}')} (known: {', '.join(known)})"
                )
        vals = {}
        for k, v in values.items():
            ftype = known[k].type if isinstance(known[k].type, str) else known[k].type.__name__
            if ftype == "float" and isinstance(v, int) and not isinstance(v, bool):
                if abs(v) > 1e300:  # float() of a 400-digit integer is an OverflowError
                    raise ConfigError(f"{source}: {name}.{k} = {_short(v)}: expected a finite number")
                v = float(v)
            vals[k] = v
        try:
            kwargs[name] = cls(**vals)
        except ConfigError as e:  # a section's own checks (live: __post_init__): name the file too
            raise ConfigError(f"{source}: {e}") from None
        except TypeError as e:  # pragma: no cover - guarded by the key check above
            raise ConfigError(f"{source}: section '{name}': {e}") from None
    try:
        return Config(**kwargs)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


#: Limits of a config file: its size, the nesting depth and the alias uses of its YAML.
MAX_CONFIG_BYTES = 1 << 20
MAX_YAML_DEPTH = 20
MAX_YAML_ALIASES = 50


class _ConfigLoader(yaml.SafeLoader):
    """PyYAML's safe loader that reads ``1.0e6`` / ``1e6`` as numbers (YAML 1.2; PyYAML's 1.1
    resolver wants a sign after the ``e`` and a dot) and refuses deep nesting and alias bombs."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0
        self._aliases = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_YAML_ALIASES:
                raise ConfigError(f"more than {MAX_YAML_ALIASES} YAML aliases (*name): refused")
        self._depth += 1
        try:
            if self._depth > MAX_YAML_DEPTH:
                raise ConfigError(f"YAML nested deeper than {MAX_YAML_DEPTH} levels: refused")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        # a key given twice: PyYAML keeps the last one silently (YAML forbids duplicates)
        if isinstance(node, yaml.MappingNode):
            seen: dict = {}
            for key_node, _ in node.value:
                if isinstance(key_node, yaml.ScalarNode):
                    if key_node.value in seen:
                        raise ConfigError(
                            f"key {key_node.value[:40]!r} given twice (lines {seen[key_node.value]} and "
                            f"{key_node.start_mark.line + 1})"
                        )
                    seen[key_node.value] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep)


_ConfigLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def read_yaml(p: Path):
    """The YAML document of config file ``p``; a one-line ConfigError naming the file when it is
    too large, not UTF-8, not YAML, nested too deep or uses too many aliases."""
    try:
        raw = p.read_bytes()
    except OSError as e:
        raise ConfigError(f"config file {p} cannot be read: {e.strerror or e}") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"config file {p}: {len(raw)} bytes, expected at most {MAX_CONFIG_BYTES}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ConfigError(
            f"config file {p} is not UTF-8 text (byte {e.start}: {raw[e.start : e.start + 1]!r})"
        ) from None
    try:
        return yaml.load(text, Loader=_ConfigLoader) or {}  # a SafeLoader subclass
    except ConfigError as e:
        raise ConfigError(f"config file {p}: {e}") from None
    except yaml.YAMLError as e:
        msg = " ".join(str(e).split())
        raise ConfigError(f"config file {p} is not valid YAML: {msg[:300]}") from None
    except RecursionError:
        raise ConfigError(f"config file {p}: YAML nested too deep: refused") from None


def load_config(path: str | os.PathLike | None = None, overrides: dict | None = None) -> Config:
    """Defaults, overridden by a YAML file (if given), then by ``overrides``."""
    data: dict = {}
    src = "config"
    if path is not None:
        p = Path(path)
        src = str(p)
        if not p.is_file():
            raise ConfigError(f"config file {p} {'is a folder' if p.is_dir() else 'does not exist'}")
        data = read_yaml(p)
        if not isinstance(data, dict):
            raise ConfigError(f"config file {p}: expected a mapping of sections, got {type(data).__name__}")
    if overrides:
        data = _merge(data, overrides)
    return from_dict(data, src)


def describe(cfg: Config | None = None) -> str:
    """The config as commented YAML: every key with its unit and description."""
    cfg = cfg or Config()
    lines = [
        "# RoughSense configuration. Every key, its unit and meaning; values are the paper's defaults.",
        "# A config file needs only the keys it changes. Unknown keys are an error.",
        "",
    ]
    for s in fields(cfg):
        sec = getattr(cfg, s.name)
        lines.append(f"{s.name}:  # {type(sec).__doc__.strip().splitlines()[0]}")
        for f in fields(sec):
            v = getattr(sec, f.name)
            dumped = yaml.safe_dump(_copy(v), default_flow_style=True).strip()
            if dumped.endswith("..."):
                dumped = dumped[:-3].strip()
            unit = f.metadata.get("unit", "-")
            doc = f.metadata.get("doc", "")
            choices = f.metadata.get("choices")
            extra = f" (one of: {', '.join(choices)})" if choices else ""
            lines.append(f"  {f.name}: {dumped}  # [{unit}] {doc}{extra}")
        lines.append("")
    return "\n".join(lines)


def field_docs() -> dict[str, tuple[str, str]]:
    """``{"grid.resolution": ("m", "edge length ..."), ...}`` for help texts."""
    out = {}
    for s in fields(Config):
        for f in fields(s.default_factory):
            out[f"{s.name}.{f.name}"] = (f.metadata.get("unit", "-"), f.metadata.get("doc", ""))
    return out


__all__ = [
    "Config",
    "GridConfig",
    "RoughnessConfig",
    "ImuConfig",
    "ImuCsvConfig",
    "RlsConfig",
    "BagConfig",
    "EstimatorConfig",
    "LiveConfig",
    "load_config",
    "from_dict",
    "to_dict",
    "describe",
    "field_docs",
]
