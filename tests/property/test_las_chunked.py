"""Property tests of the LAS / LAZ reader and of reading clouds by ranges (roughsense.io.las,
roughsense.io.chunked; issue 14 items 1 and 7): LAS / LAZ written by our writer read back to
the scale; any split into ranges gives the whole cloud, for LAS / LAZ, binary PLY / PCD and
.npy alike; damaged LAS / LAZ files read to exactly their header's count or raise a one-line
InputFileError / PointCloudError naming the file."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.errors import InputFileError, PointCloudError
from roughsense.io.chunked import chunked_cloud
from roughsense.io.las import las_info, read_las, write_las
from tests.property._settings import bounded
from tests.property.test_cloud_readers import clouds, mutated, write

pytest.importorskip("laspy")


def points(seed: int, n: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.round(rng.uniform(-500, 500, (n, 3)) + (4.3e5, 5.4e6, 100.0), 3)


@bounded(30)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 300), laz=st.booleans(), chunk=st.integers(1, 400))
def test_las_round_trip_and_any_chunking(tmp_path_factory, seed, n, laz, chunk):
    pts = points(seed, n)
    p = write_las(tmp_path_factory.mktemp("las") / ("c.laz" if laz else "c.las"), pts)
    got = read_las(p, chunk_points=chunk)
    np.testing.assert_allclose(got.points, pts, rtol=0, atol=0.0005 + 1e-9)
    cc = chunked_cloud(p)
    parts = [cc.read(a, b)[0] for a, b in cc.ranges(chunk)]
    np.testing.assert_array_equal(np.concatenate(parts), got.points)


@bounded(40)
@given(cloud=clouds(), chunk=st.integers(1, 50))
def test_ranges_of_ply_pcd_give_the_whole_cloud(tmp_path_factory, cloud, chunk):
    from roughsense.io.clouds import read_cloud

    p = write(tmp_path_factory.mktemp("rng"), cloud)
    whole = read_cloud(p).points
    cc = chunked_cloud(p)
    parts = [cc.read(a, b)[0] for a, b in cc.ranges(chunk)]
    np.testing.assert_array_equal(np.concatenate(parts), whole)


@bounded(80)
@given(seed=st.integers(0, 2**16), laz=st.booleans(), data=st.data())
def test_damaged_las_reads_to_its_header_count_or_is_refused(tmp_path_factory, seed, laz, data):
    tmp = tmp_path_factory.mktemp("lasd")
    src = write_las(tmp / ("src.laz" if laz else "src.las"), points(seed, 200))
    raw = src.read_bytes()
    p = tmp / ("d.laz" if laz else "d.las")
    p.write_bytes(data.draw(mutated(raw, 375)))  # 375: the LAS 1.4 header; half the damage after it
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            n = las_info(p).n_points
            got = read_las(p)
            cc = chunked_cloud(p)
            parts = [cc.read(a, b)[0] for a, b in cc.ranges(64)]
    except (InputFileError, PointCloudError) as e:
        assert str(p) in str(e) and "\n" not in str(e), str(e)
        event("refused")
        return
    event("read")
    assert got.n_read == n and np.isfinite(got.points).all()
    np.testing.assert_array_equal(np.concatenate(parts), got.points)
