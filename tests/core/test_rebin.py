"""CellCloud.rebinned (issue 15 item 4): a map whose first points are those of the previous map is
binned from the previous binning — the same sorted points, cell starts, sources and signatures,
bit for bit, as binning it from scratch, whatever changed after the shared points (growth,
insertions, moved points, removed points, a rectangle that grows or shrinks)."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.cells import CellCloud
from roughsense.core.predictor import LocalPredictor


def _cloud(rng, n, x0=0.0, x1=8.0):
    return np.c_[rng.uniform(x0, x1, n), rng.uniform(-2.0, 2.0, n), rng.normal(0.0, 0.02, n)]


def _same(a: CellCloud, b: CellCloud):
    assert a.geometry == b.geometry
    assert np.array_equal(a.points, b.points)
    assert np.array_equal(a.starts, b.starts)
    assert np.array_equal(a.src, b.src)
    for x, y in zip(a.signatures(), b.signatures(), strict=True):
        assert np.array_equal(x, y)


def _variants(rng):
    base = _cloud(rng, 6000)
    grown = np.vstack([base, _cloud(rng, 2000, 6.0, 12.0)])  # appended, the rectangle grows
    moved = grown.copy()
    moved[4000:, 2] += 1e-4  # the last part moved (centroid updates)
    shrunk = base[:4500]  # points removed at the end (a cell loses points)
    inserted = np.vstack([base[:3000], _cloud(rng, 500, -3.0, 1.0), base[3000:]])  # the rectangle grows left
    same = base.copy()
    return base, {"grown": grown, "moved": moved, "shrunk": shrunk, "inserted": inserted, "same": same}


@pytest.mark.parametrize("name", ["grown", "moved", "shrunk", "inserted", "same"])
@pytest.mark.parametrize("signed", [True, False])
def test_rebinned_equals_binning_from_scratch(name, signed):
    rng = np.random.default_rng(5)
    base, var = _variants(rng)
    new = var[name]
    prev = CellCloud(base, 0.25, keep_src=True)
    if signed:
        prev.signatures()
    got = CellCloud.rebinned(prev, base, new)
    assert got is not None
    _same(got, CellCloud(new, 0.25, keep_src=True))


def test_rebinned_declines_when_little_is_shared():
    rng = np.random.default_rng(6)
    base = _cloud(rng, 4000)
    prev = CellCloud(base, 0.25, keep_src=True)
    other = base.copy()
    other[100, 0] += 1e-6  # only 100 points shared
    assert CellCloud.rebinned(prev, base, other) is None
    assert CellCloud.rebinned(CellCloud(base, 0.25), base, base) is None  # no src kept


def test_predictor_uses_it_and_gives_the_same_windows():
    rng = np.random.default_rng(7)
    base, var = _variants(rng)
    path = [(x, 0.3) for x in np.arange(0.0, 8.0, 0.4)]

    def drive(p):
        return [p.predict(x, y, 0.0).layers() for x, y in path]

    a, b = LocalPredictor(Config()), LocalPredictor(Config())
    outs = []
    for cloud in (base, var["grown"], var["moved"], var["inserted"]):
        a.set_map(cloud)
        b.cloud = None  # b: every map from scratch
        b._input = None
        b.set_map(cloud)
        outs.append((drive(a), drive(b)))
    assert a.rebinned == 3 and b.rebinned == 0
    for da, db in outs:
        for la, lb in zip(da, db, strict=True):
            for k in la:
                assert np.array_equal(la[k], lb[k], equal_nan=True), k
