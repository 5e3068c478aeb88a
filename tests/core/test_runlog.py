"""UpdateLog with a spool: records handed over in chunks (memory bounded), the tables read back
equal to those of the whole log in memory; Track: poses in a growable array."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.estimator import Estimator
from roughsense.core.runlog import Track
from roughsense.io.logspool import LogSpool
from tests.synth import make_run


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    recs = make_run(seed=2, length=5.0, n_clouds=2)
    mem = Estimator(Config())
    disk = Estimator(Config(), spool=LogSpool(tmp_path_factory.mktemp("spool"), chunk=4, remove=True))
    for r in recs:
        mem.feed(r)
        disk.feed(r)
        assert len(disk.updates._mem) < 4  # never more than a chunk in memory
    return mem, disk


def test_tables_equal_the_log_in_memory(pair):
    mem, disk = pair
    n = len(mem.updates)
    assert n == len(disk.updates) > 8 and disk.updates.spilled >= n - 3
    for a, b in (
        (mem.update_table(), disk.update_table()),
        (mem.prediction_table(), disk.prediction_table()),
    ):
        assert list(a.columns) == list(b.columns) and len(a) == len(b) > 0
        for c in a.columns:
            if c.endswith("_us"):
                continue
            va, vb = a[c].to_numpy(), b[c].to_numpy()
            if va.dtype.kind in "fc" or vb.dtype.kind in "fc":  # read back at the logged precision
                assert np.array_equal(va.astype(float), vb.astype(va.dtype).astype(float), equal_nan=True), c
            else:
                assert (va == vb).all(), c
    ta, tb = mem.timing_table(), disk.timing_table()
    assert ta["n"].tolist() == tb["n"].tolist() and ta["n"].iloc[-1] == n - 1  # the first update left no cell


def test_spilled_records_are_gone_from_memory(pair):
    _, disk = pair
    log = disk.updates
    log.flush()
    assert log.spilled == len(log)
    with pytest.raises(IndexError, match="spool"):
        log[0]
    with pytest.raises(IndexError, match="spool"):
        list(log)


def test_track():
    tr = Track(capacity=2)
    rows = [(float(i), 2.0 * i, -1.0 * i, 0.5) for i in range(100)]
    for r in rows:
        tr.append(r)
    assert len(tr) == 100 and tuple(tr[-1]) == rows[-1]
    assert np.array_equal(np.asarray(tr), np.array(rows))
    _, x, y, _ = tr[10]
    assert (x, y) == (20.0, -10.0)
