"""The fast TF reader (roughsense.io.bags.fasttf) reads what rosbags reads from every message it
accepts, and leaves to rosbags every message rosbags rejects: real messages of ROS 2 bags
(sqlite3 and mcap; two transforms a message), then seeded truncations, byte flips and
insertions of them; the replay's records are those of rosbags' reader."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.config import Config
from roughsense.core.records import CloudMap, ImuBatch, ImuSample, Pose
from roughsense.io.bags import open_bag, write_bag
from roughsense.io.bags.fasttf import TF, decode_tf_le, tf_decoder
from roughsense.io.ros.messages import stamp_ns
from tests.synth import make_run


@pytest.fixture(scope="module", params=["ros2", "ros2-mcap"])
def raws(request, tmp_path_factory):
    recs = [r for r in make_run(seed=4, length=1.5, n_clouds=1) if isinstance(r, Pose)]
    p = write_bag(tmp_path_factory.mktemp("tf") / "run", recs, Config().bag, fmt=request.param)
    with open_bag(p, Config().bag, need=("pose",)) as b:
        r = b._reader
        assert tf_decoder(r) is decode_tf_le
        conns = [c for c in r.connections if c.msgtype == TF]
        yield r, [bytes(raw) for _, _, raw in r.messages(connections=conns)]


def _values(m):
    out = []
    for ts in m.transforms:
        t, q = ts.transform.translation, ts.transform.rotation
        out.append(
            (
                stamp_ns(ts.header.stamp),
                ts.header.frame_id,
                ts.child_frame_id,
                (t.x, t.y, t.z),
                (q.x, q.y, q.z, q.w),
            )
        )
    return out


def _agree(reader, raw) -> str:
    fast = decode_tf_le(raw)
    try:
        slow = reader.deserialize(raw, TF)
    except Exception:  # noqa: BLE001 - rosbags rejects it: so must the fast path
        assert fast is None
        return "rejected"
    if fast is None:
        return "left to rosbags"
    assert _values(fast) == _values(slow)
    return "same"


def test_real_messages_read_alike(raws):
    reader, msgs = raws
    assert len(msgs) > 20
    assert {_agree(reader, m) for m in msgs} == {"same"}
    assert {len(reader.deserialize(m, TF).transforms) for m in msgs} == {2}  # map -> odom -> base


def test_damaged_messages_accepted_only_when_rosbags_accepts_them(raws):
    reader, msgs = raws
    rng = np.random.default_rng(1)
    seen = set()
    for k in range(1500):
        raw = bytearray(msgs[k % len(msgs)])
        op = k % 4
        if op == 0:
            raw = raw[: int(rng.integers(0, len(raw)))]
        elif op == 1:
            i = int(rng.integers(0, min(len(raw), 40)))  # encapsulation, count, stamp, strings
            raw[i] = int(rng.integers(0, 256))
        elif op == 2:
            raw += bytes(rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8))
        else:
            i = int(rng.integers(0, len(raw)))
            raw[i] = int(rng.integers(0, 256))
        seen.add(_agree(reader, bytes(raw)))
    assert "rejected" in seen and "same" in seen


@pytest.mark.parametrize("batch", [True, False])
def test_replay_records_unchanged_by_the_fast_paths(tmp_path, monkeypatch, batch):
    """The fast TF and IMU paths (decoders, the IMU sample queued as a tuple) against rosbags'
    deserialiser and the adapters: the same records, counts and warnings, batched or not."""
    import roughsense.io.bags.replay as replay

    recs = make_run(seed=6, length=3.0, n_clouds=2)
    p = write_bag(tmp_path / "run", recs, Config().bag, fmt="ros2")

    def read():
        with open_bag(p, Config().bag) as b:
            return list(b.records(batch_imu=batch)), (b.report.warnings(), dict(b.report.counts))

    fast, wf = read()
    monkeypatch.setattr(replay, "tf_decoder", lambda reader: None)
    monkeypatch.setattr(replay, "imu_decoder", lambda reader: None)
    slow, ws = read()
    assert wf == ws and len(fast) == len(slow)
    assert any(isinstance(r, ImuBatch if batch else ImuSample) for r in fast)
    for a, b in zip(fast, slow, strict=True):
        assert type(a) is type(b)
        if isinstance(a, ImuBatch):
            assert np.array_equal(a.t, b.t) and np.array_equal(a.acc, b.acc)
        elif isinstance(a, CloudMap):
            assert a.t == b.t and np.array_equal(a.points, b.points)
        else:
            assert a == b
