"""End to end on the loopback: a simulated run's bag played onto DDS with its original timing
into ``roughsense live``; the map it publishes against ``roughsense run`` on the same bag; the
bag it records replayed by ``roughsense run``; Ctrl-C and SIGTERM.

Tolerances. Every input with a header (IMU, TF, clouds, odometry) gets its header stamp as
time, live as in a bag, so with the speed from the odometry the live run is the bag replay,
bit for bit. The default speed source, ``geometry_msgs/Twist`` on /cmd_vel, has no header:
offline its time is the bag's record time, live the DDS source timestamp (the publisher's
write, 0.1-5 ms after its due time here). At 200 Hz that can move one IMU sample across a
speed change (here: the first /cmd_vel, before which the rover counts as standing), which
changes V_imu of the cell it falls in by ~1e-4: V_imu and V_corrected are compared to 0.01,
V_pc (which does not depend on timing) exactly; the known and observed cells are the same.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pandas as pd
import pytest

from roughsense.app.live import run_live
from roughsense.app.pipeline import run_bag
from roughsense.config import Config, load_config
from roughsense.io.bags import write_bag
from roughsense.io.costmap_file import load_costmap
from roughsense.io.export.nav2 import speed_mask
from roughsense.io.export.rosgrids import costmap_from_gridmap, occupancy_grid_msg
from roughsense.io.ros.messages import typestore
from roughsense.live.dds import Participant, wait_matched
from roughsense.live.player import Player, read_bag_messages
from roughsense.live.topics import profile
from tests.synth import make_run

CFG = Config()
TS = typestore(2)
INPUTS = [CFG.bag.imu_topic, CFG.bag.tf_topic, CFG.bag.cloud_topic, CFG.bag.cmd_vel_topic]
PLAY_S = 6.0  # the bag's length: 3 m at 0.5 m/s
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    recs = make_run(seed=3, length=3.0, speed=0.5)
    return write_bag(tmp_path_factory.mktemp("live") / "run", recs, CFG.bag, fmt="ros2")


@pytest.fixture(scope="module")
def offline(bag, tmp_path_factory):
    return run_bag(bag, CFG, outdir=tmp_path_factory.mktemp("offline"))


def _live(args, out):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0")
    return subprocess.Popen(
        [sys.executable, "-m", "roughsense", "live", "-o", str(out), *args],
        env=env,
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def _player(dp, bag, fraction=1.0):
    msgs = read_bag_messages(bag)
    if fraction < 1.0:
        t0, t1 = msgs[0].t_ns, msgs[-1].t_ns
        msgs = [m for m in msgs if m.t_ns <= t0 + fraction * (t1 - t0)]
    return Player(dp, msgs, cfg=CFG.bag)


def _take_all(reader, timeout=5.0):
    got, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        new = reader.take(1000)
        got += new
        if got and not new:
            break
        time.sleep(0.1)
    return got


def _same_cells(a, b, layer, tol):
    x, y = a[layer], b[layer].astype(np.float32)
    assert np.array_equal(np.isfinite(x), np.isfinite(y)), layer
    k = np.isfinite(x)
    assert np.abs(x[k] - y[k]).max(initial=0.0) <= tol, layer


def _same_run_folder(a, b):
    ca, cb = load_costmap(a / "costmap.npz"), load_costmap(b / "costmap.npz")
    assert ca.geometry == cb.geometry
    for n in cb.names:
        assert np.array_equal(ca[n], cb[n], equal_nan=True), n
    ua, ub = pd.read_csv(a / "updates.csv"), pd.read_csv(b / "updates.csv")
    drop = [c for c in ua if c.endswith("_us")]
    pd.testing.assert_frame_equal(ua.drop(columns=drop), ub.drop(columns=drop))


def test_live_publishes_the_map_of_run_and_records_a_bag_run_replays(loopback, bag, offline, tmp_path):
    out, rec = tmp_path / "live", tmp_path / "received.mcap"
    proc = _live(["--duration", str(PLAY_S + 3.0), "--record", str(rec)], out)
    try:
        with Participant(loopback) as dp:
            grid = dp.reader("/roughsense/grid_map", "grid_map_msgs/msg/GridMap", profile("latched", 100))
            occ = dp.reader("/roughsense/v_corrected", "nav_msgs/msg/OccupancyGrid", profile("latched", 100))
            cl = CFG.live
            smask = dp.reader(cl.speed_mask_topic, "nav_msgs/msg/OccupancyGrid", profile("latched", 100))
            sinfo = dp.reader(
                cl.filter_info_topic, "nav2_msgs/msg/CostmapFilterInfo", profile("latched", 100)
            )
            player = _player(dp, bag)
            assert player.wait_for_subscribers(180, topics=INPUTS), "roughsense live did not subscribe"
            assert wait_matched([grid, occ, smask, sinfo], 30)
            stats = player.play()
            assert stats.sent == len(player.messages) and stats.late_p95_ms < 50
            log, _ = proc.communicate(timeout=120)
            assert proc.returncode == 0, log
            maps, grids = _take_all(occ), _take_all(grid)
            masks, infos = _take_all(smask), _take_all(sinfo)
    finally:
        proc.kill() if proc.poll() is None else None
    assert "joined DDS domain" in log and "latency per update [ms]" in log
    s = json.loads((out / "summary.json").read_text())
    assert s["partial"] is False and s["live"]["stopped_by"].startswith("duration")
    assert s["updates"] == len(offline.updates) == 12
    lv = s["live"]
    assert (
        lv["dropped"]["dds"] == 0
        and lv["dropped"]["late"] == 0
        and lv["dropped"]["imu_missing_from_stamps"] == 0
    )
    assert lv["topics"][CFG.bag.imu_topic]["messages"] == offline.estimator.counts["imu"] == 1200
    assert lv["published"]["maps"] == len(grids) == len(maps) == len(masks) == len(infos) >= 2
    lat = pd.read_csv(out / "live_latency.csv")
    assert len(lat) == s["updates"] and (lat["latency_ms"] > 0).all()
    assert set(pd.read_csv(out / "live_timing.csv")["block"]) >= {"update", "publish", "latency"}

    # the last GridMap = the run folder's map = roughsense run's map (tolerances: module doc)
    live_map = costmap_from_gridmap(TS.deserialize_cdr(grids[-1][0], "grid_map_msgs/msg/GridMap"))
    ref = offline.costmap.cropped_to_known()
    assert live_map.geometry == ref.geometry
    _same_cells(live_map, ref, "v_pc", 0.0)
    _same_cells(live_map, ref, "observed", 0.0)
    _same_cells(live_map, ref, "v_imu", 0.01)
    _same_cells(live_map, ref, "v_corrected", 0.01)
    folder = load_costmap(out / "costmap.npz")
    assert np.array_equal(folder["v_corrected"], live_map["v_corrected"], equal_nan=True)
    grid_occ = TS.deserialize_cdr(maps[-1][0], "nav_msgs/msg/OccupancyGrid")
    want = occupancy_grid_msg(ref, "v_corrected", ts=TS)[0]
    assert (grid_occ.info.width, grid_occ.info.height) == (want.info.width, want.info.height)
    d = np.asarray(grid_occ.data, int) - np.asarray(want.data, int)
    assert np.array_equal(np.asarray(grid_occ.data) < 0, np.asarray(want.data) < 0) and np.abs(d).max() <= 1

    # the speed-filter mask of the same map, and its filter info
    mask = TS.deserialize_cdr(masks[-1][0], "nav_msgs/msg/OccupancyGrid")
    want_mask = speed_mask(live_map, "v_corrected", CFG.live.speed_min, CFG.live.speed_max)
    assert (mask.info.width, mask.info.height) == (live_map.geometry.nx, live_map.geometry.ny)
    assert np.array_equal(np.asarray(mask.data, np.int16).reshape(want_mask.mask.shape), want_mask.mask)
    info = TS.deserialize_cdr(infos[-1][0], "nav2_msgs/msg/CostmapFilterInfo")
    assert (info.type, info.filter_mask_topic) == (1, CFG.live.speed_mask_topic)
    assert (info.base, info.multiplier) == pytest.approx((100.0, -0.75))
    assert set(lv["published"]["topics"]) >= {CFG.live.speed_mask_topic, CFG.live.filter_info_topic}

    # what was received, recorded, replays into the same run, bit for bit
    assert lv["recorded"] == str(rec)
    again = tmp_path / "replayed"
    run_bag(rec, load_config(out / "config.yaml"), outdir=again)
    _same_run_folder(again, out)


def test_all_inputs_stamped_live_equals_run_exactly(loopback, bag, tmp_path):
    """Speed from the odometry (a header on every input): the live run is the bag replay, bit
    for bit (in one process, node in a thread)."""
    cfg = CFG.replace(bag={"speed_source": "odom"})
    ref = run_bag(bag, cfg, outdir=tmp_path / "offline")
    stop, box = threading.Event(), {}
    ready = threading.Event()

    def node():
        box["res"] = run_live(
            cfg,
            tmp_path / "live",
            duration=PLAY_S + 2.0,
            stop=stop,
            on_start=lambda n: ready.set(),
            plots=False,
        )

    th = threading.Thread(target=node)
    th.start()
    try:
        assert ready.wait(120)
        with Participant(loopback) as dp:
            player = _player(dp, bag)
            assert player.wait_for_subscribers(
                60, topics=[CFG.bag.imu_topic, CFG.bag.tf_topic, CFG.bag.cloud_topic, CFG.bag.odom_topic]
            )
            player.play()
            th.join(60)
    finally:
        stop.set()
        th.join(30)
    res = box["res"]
    assert not res.partial and len(res.updates) == len(ref.updates)
    a, b = res.costmap.cropped_to_known(), ref.costmap.cropped_to_known()
    assert a.geometry == b.geometry
    for n in b.names:
        assert np.array_equal(a[n], b[n], equal_nan=True), n
    # the logs streamed to a spool (flat memory over a long session), read back from the run
    # folder: the same predictions as the replay's; no hidden spool or staging folder left
    assert res.estimator.updates.spool is not None
    p, q = res.predictions, ref.predictions
    for col in ("kx", "ky", "v_corrected", "v_std", "v_hw95"):
        np.testing.assert_array_equal(p[col].to_numpy(), q[col].to_numpy(), err_msg=col)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["live", "offline"]


@pytest.mark.parametrize(
    "sig, reason",
    [
        (signal.SIGINT, "interrupted (Ctrl-C)"),
        (signal.SIGTERM, "terminated (SIGTERM)"),
        (signal.SIGHUP, "hung up (SIGHUP)"),
    ],
)
def test_signal_stops_cleanly_with_partial_outputs(loopback, bag, tmp_path, sig, reason):
    out, rec = tmp_path / "live", tmp_path / "received"
    proc = _live(["--record", str(rec), "--no-plots"], out)
    try:
        with Participant(loopback) as dp:
            player = _player(dp, bag, fraction=0.6)
            assert player.wait_for_subscribers(180, topics=INPUTS)
            player.play()
            time.sleep(0.5)
            proc.send_signal(sig)
            log, _ = proc.communicate(timeout=120)
    finally:
        proc.kill() if proc.poll() is None else None
    assert proc.returncode == 128 + sig, log  # 130 / 143 / 129, the outputs written
    assert f"stopped: {reason}" in log
    s = json.loads((out / "summary.json").read_text())
    assert s["partial"] is True and s["reason"] == reason
    assert s["files"] == sorted(p.name for p in out.iterdir())  # the live tables committed with the run
    assert 3 <= s["updates"] < 12
    for name in (
        "costmap.npz",
        "updates.csv",
        "predictions.csv",
        "timing.csv",
        "live_latency.csv",
        "config.yaml",
    ):
        assert (out / name).is_file(), name
    assert (rec / "metadata.yaml").is_file()  # a sqlite3 bag folder, finished
    again = tmp_path / "replayed"
    run_bag(rec, load_config(out / "config.yaml"), outdir=again)
    _same_run_folder(again, out)
