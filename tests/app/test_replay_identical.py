"""The fast replay (issue 15 item 4: maps binned at the next update only, superseded clouds never
binned, logs streamed to disk in chunks) gives exactly the outputs of the replay before it: every
cloud binned on arrival, every log kept in memory and formatted whole at the end — the same cost
map layers, bit for bit, and the same updates / predictions / trajectory CSV text."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest

from roughsense.app.pipeline import RunResult, run_bag, run_records
from roughsense.config import Config
from roughsense.core.estimator import Estimator
from roughsense.core.records import CloudMap, ImuBatch, Pose
from roughsense.io.bags import open_bag, write_bag
from roughsense.io.logspool import LogSpool
from tests.synth import make_map, make_run


class EagerEstimator(Estimator):
    """The estimator as it was: every map binned as soon as it arrives."""

    def feed(self, rec):
        u = super().feed(rec)
        if isinstance(rec, CloudMap):
            self.ingest_map()
        return u


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """A run whose growing map comes at 4 Hz (most clouds superseded before the next update,
    some replaced before the next pose too) while the rover drives ~12 m."""
    base = make_run(seed=3, length=6.0, pose_rate=20.0, n_clouds=1)
    pts = make_map(3, 7.0)
    pts = pts[np.argsort(pts[:, 0], kind="stable")]
    recs = [r for r in base if not isinstance(r, CloudMap)]
    poses = [r for r in base if isinstance(r, Pose)]
    t0, t1 = poses[0].t, poses[-1].t
    for k, t in enumerate(np.arange(t0 + 0.3, t1 + 0.5, 0.25)):
        n = int(len(pts) * min(1.0, 0.2 + 0.8 * (t - t0) / (t1 - t0)))
        recs.append(CloudMap(float(t), pts[:n] + 1e-4 * (k % 3)))
    recs.sort(key=lambda r: float(r.t[0]) if isinstance(r, ImuBatch) else r.t)
    d = tmp_path_factory.mktemp("identical")
    return write_bag(d / "run", recs, Config().bag, fmt="ros2")


def _reference(bag, out):
    """Every cloud passed on and binned on arrival, the logs in memory (the replay before)."""
    cfg = Config()
    with open_bag(bag, dataclasses.replace(cfg.bag, skip_superseded_clouds=False)) as b:
        recs = list(b.records(batch_imu=True))
    est = EagerEstimator(cfg)
    for r in recs:
        est.feed(r)
    assert est.maps_skipped == 0 and est.updates.spool is None
    res = RunResult(est, cfg, str(bag))
    res.write(out)
    return res


def _rows(path, drop_timing=True):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    keep = [i for i, c in enumerate(rows[0]) if not (drop_timing and c.endswith("_us"))]
    return [[r[i] for i in keep] for r in rows]


@pytest.fixture(scope="module")
def runs(bag, tmp_path_factory):
    d = tmp_path_factory.mktemp("outs")
    ref = _reference(bag, d / "ref")
    fast = run_bag(bag, Config(), outdir=d / "fast")  # the CLI's path: spool beside the outputs
    # the same with the logs handed over every 5 updates (many chunks)
    cfg = Config()
    with open_bag(bag, cfg.bag) as b:
        small = run_records(b.records(batch_imu=True), cfg, spool=LogSpool(d / "spool", chunk=5, remove=True))
    small.write(d / "small")
    return d, ref, fast, small


def test_clouds_were_skipped(runs):
    _, ref, fast, small = runs
    assert fast.estimator.maps_skipped > 5  # superseded before an update: never binned
    assert small.estimator.updates.spilled == len(small.estimator.updates) > 20
    assert len(ref.estimator.updates) == len(fast.estimator.updates) == len(small.estimator.updates)


@pytest.mark.parametrize("which", ["fast", "small"])
def test_outputs_identical_to_the_replay_before(runs, which):
    d, ref, fast, small = runs
    res = {"fast": fast, "small": small}[which]
    for name in ("updates.csv", "predictions.csv", "trajectory.csv", "cells.csv"):
        assert _rows(d / which / name) == _rows(d / "ref" / name), name
    a, b = ref.costmap.cropped_to_known(), res.costmap.cropped_to_known()
    assert a.geometry == b.geometry
    for layer in a.names:
        assert np.array_equal(a[layer], b[layer], equal_nan=True), layer
    za, zb = np.load(d / "ref" / "costmap.npz"), np.load(d / which / "costmap.npz")
    assert sorted(za.files) == sorted(zb.files)
    for k in za.files:
        if k != "header":
            assert np.array_equal(za[k], zb[k], equal_nan=za[k].dtype.kind == "f"), k
    # timing table: same blocks and counts (the times themselves differ run to run)
    assert [r[:2] for r in _rows(d / which / "timing.csv")] == [
        r[:2] for r in _rows(d / "ref" / "timing.csv")
    ]
    # the tables read back from the spool are those in memory
    for col in ("kx", "ky", "v_pc", "v_imu", "alpha", "beta"):
        assert np.array_equal(res.updates[col], ref.updates[col], equal_nan=True), col
