"""Issue 15 item 4: the replay's ingest work (maps binned only where they changed, superseded
clouds never binned, the IMU fast path) gives exactly the outputs of the replay before it. The
golden file ``data/replay_golden.npz`` was written by the replay of commit 6c10241 (before the
work: ``python -m tests.io.replay_golden_bag``) from the bag of :mod:`tests.io.replay_golden_bag`:
the layers and log columns that depend on the map and the IMU, bit for bit. Everything else (the
correction layers, every log column) is compared with the replay's own reference path: every
cloud passed on, decoded and binned whole on arrival."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from roughsense.app.pipeline import run_bag
from roughsense.config import Config
from roughsense.core.estimator import Estimator
from roughsense.core.records import CloudMap
from roughsense.io.bags import open_bag
from tests.io import replay_golden_bag as gb

GOLDEN = Path(__file__).parent / "data" / "replay_golden.npz"


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return gb.write(tmp_path_factory.mktemp("golden"))


def test_outputs_equal_the_replay_before(bag):
    want = np.load(GOLDEN)
    got = gb.outputs(bag)
    assert sorted(got) == sorted(want.files)
    for k in want.files:
        assert got[k].shape == want[k].shape, k
        assert np.array_equal(got[k], want[k], equal_nan=True), k


class FullEstimator(Estimator):
    """Every map binned whole as soon as it arrives (no reuse of the previous cloud)."""

    def feed(self, rec):
        u = super().feed(rec)
        if isinstance(rec, CloudMap):
            self.predictor.cloud = None  # nothing to carry over: a fresh binning
            self.ingest_map()
        return u


def test_every_output_equals_the_full_ingest(bag):
    cfg = Config()
    fast = run_bag(bag, cfg)
    with open_bag(bag, dataclasses.replace(cfg.bag, skip_superseded_clouds=False)) as b:
        recs = list(b.records(batch_imu=True))
    ref = FullEstimator(cfg)
    for r in recs:
        ref.feed(r)
    a, b2 = ref.costmap, fast.costmap
    assert a.geometry == b2.geometry
    for n in a.names:
        assert np.array_equal(a[n], b2[n], equal_nan=True), n
    cols = [c for c in fast.updates.columns if not c.endswith("_us")]
    assert ref.update_table()[cols].equals(fast.updates[cols])
    assert ref.prediction_table().equals(fast.predictions)
