"""The simulated bag of ``test_replay_golden.py`` (its golden outputs were computed from it by
the replay before issue 15 item 4's ingest work): a growing map published every 0.5 s like a
SLAM voxel map — points in x-major key order, newly seen points inserted among the old ones, the
points near the rover moving slightly between clouds (centroid updates) — over a 20 s drive with
IMU at 200 Hz and poses at 20 Hz. ``python -m tests.io.replay_golden_bag OUT.npz`` writes the
golden file of the roughsense on ``sys.path``."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from roughsense.core.records import CloudMap, ImuBatch
from tests.synth import make_map, make_run

T0 = 100.0
SPEED = 0.4
LENGTH = 8.0

#: layers and log columns that depend on the map and the IMU only (not on the correction
#: models: those are compared against the replay's own reference path in the test)
LAYERS = (
    "v_pc",
    "v_pc_raw",
    "v_imu",
    "v_imu_raw",
    "observed",
    "n_points",
    "z",
    "slope_deg",
    "inlier_ratio",
    "filled",
    "n_samples",
)
UPDATE_COLS = (
    "t",
    "x",
    "y",
    "z",
    "kx",
    "ky",
    "left_kx",
    "left_ky",
    "v_pc",
    "v_imu",
    "v_imu_raw",
    "n_samples",
)
PRED_COLS = ("update", "t", "kx", "ky", "v_pc")


def records(seed: int = 7) -> list:
    base = make_run(seed=seed, length=LENGTH, speed=SPEED, n_clouds=1, t0=T0)
    recs = [r for r in base if not isinstance(r, CloudMap)]
    pts = make_map(seed, LENGTH + 2.0)
    pts = pts[np.lexsort((pts[:, 2], pts[:, 1], np.floor(pts[:, 0] / 0.02)))]  # x-major key order
    dur = LENGTH / SPEED
    for k, t in enumerate(np.arange(T0 + 0.2, T0 + dur, 0.5)):
        xr = (t - T0) * SPEED
        seen = pts[:, 0] < xr + 3.0 - np.abs(pts[:, 1])  # a wedge ahead: insertions among old points
        p = pts[seen].copy()
        near = np.abs(p[:, 0] - xr) < 1.5
        p[near, 2] += 1e-4 * ((k % 4) - 1.5)  # centroid updates near the rover
        recs.append(CloudMap(float(t), p))
    recs.sort(key=lambda r: float(r.t[0]) if isinstance(r, ImuBatch) else r.t)
    return recs


def write(folder: Path) -> Path:
    from roughsense.config import Config
    from roughsense.io.bags import write_bag

    return write_bag(folder / "run", records(), Config().bag, fmt="ros2")


def outputs(bag: Path) -> dict[str, np.ndarray]:
    """The golden arrays of a replay of ``bag`` (``roughsense run``'s path, no output folder)."""
    from roughsense.app.pipeline import run_bag

    res = run_bag(bag)
    cm = res.costmap.cropped_to_known()
    out = {f"layer_{n}": cm[n] for n in LAYERS}
    out["geometry"] = np.array([*cm.geometry.index0, *cm.geometry.shape], np.int64)
    u, p = res.updates, res.predictions
    out.update({f"upd_{c}": u[c].to_numpy(np.float64) for c in UPDATE_COLS})
    out.update({f"pred_{c}": p[c].to_numpy(np.float64) for c in PRED_COLS})
    out["trajectory"] = res.trajectory.to_numpy(np.float64)
    return out


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        got = outputs(write(Path(d)))
    np.savez_compressed(sys.argv[1], **got)
    print(f"wrote {sys.argv[1]}: {len(got['upd_t'])} updates, {len(got['pred_t'])} predictions")
