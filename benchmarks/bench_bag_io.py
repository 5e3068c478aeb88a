"""Throughput of writing and reading bags (roughsense.io.bags) in the three formats.

    .venv/bin/python benchmarks/bench_bag_io.py [seconds_of_run]

A synthetic run: IMU at 200 Hz, poses (TF map->odom->base + odometry) at 20 Hz, cmd_vel at 10 Hz,
and an accumulated cloud map at 1 Hz growing by 20 000 points per second. Printed: write and read
time per format, and read rates (IMU messages/s, cloud points/s) — to compare with real time.
"""

from __future__ import annotations

import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from roughsense.core.records import CloudMap, ImuSample, Pose, Speed
from roughsense.io.bags import open_bag, write_bag
from roughsense.io.ros.tf_tree import yaw_quaternion


def run(seconds: float):
    rng = np.random.default_rng(0)
    recs = [ImuSample(i / 200, *rng.normal(0, 1, 3)) for i in range(int(seconds * 200))]
    for i in range(int(seconds * 20)):
        phi = 0.05 * i
        recs.append(
            Pose(i / 20, 10 * math.cos(phi), 10 * math.sin(phi), 0.0, *yaw_quaternion(phi + math.pi / 2))
        )
    recs += [Speed(i / 10, 0.5) for i in range(int(seconds * 10))]
    pts = rng.uniform(-20, 20, (int(seconds) * 20_000, 3))
    recs += [CloudMap(float(k), pts[: (k + 1) * 20_000]) for k in range(int(seconds))]
    return recs


def main(seconds: float = 30.0) -> None:
    recs = run(seconds)
    n_imu = int(seconds * 200)
    n_pts = sum(len(r) for r in recs if isinstance(r, CloudMap))
    print(f"synthetic run: {seconds:.0f} s, {len(recs)} records, {n_pts} cloud points in total")
    with tempfile.TemporaryDirectory() as d:
        for fmt, name in (("ros2", "sqlite"), ("ros2-mcap", "mcap"), ("ros1", "run.bag")):
            t0 = time.perf_counter()
            p = write_bag(Path(d) / name, recs, fmt=fmt)
            tw = time.perf_counter() - t0
            t0 = time.perf_counter()
            with open_bag(p) as bag:
                n = sum(1 for _ in bag.records(batch_imu=True))
            tr = time.perf_counter() - t0
            print(
                f"{fmt:10s} write {tw:6.2f} s   read {tr:6.2f} s ({n} records; {seconds / tr:6.1f}x real time; "
                f"{n_imu / tr:8.0f} IMU msg/s overall, {n_pts / tr / 1e6:6.1f} M cloud points/s)"
            )


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0)
