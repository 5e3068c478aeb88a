"""Cost of a simulated run: terrain, rover/IMU, LiDAR (raycasting + voxel map), bag writing.

    .venv/bin/python benchmarks/bench_simulate.py [--quick] [--terrains lunalab,mine] [--speeds 0.1,0.3,0.5]

One row per terrain and speed: wall time of each stage of ``simulate_run`` and of ``write_run``
(ROS 2 sqlite3 bag + stationary bag + truth), scans, raw and map points, bag size, peak RSS.
The demo's bar is "well under a minute on 2 cores including the bag". ``--quick``: lunalab at
0.3 m/s only. Results: printed table and ``benchmarks/results/simulate.csv``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import tempfile
import time
from pathlib import Path

from roughsense.io.atomic import atomic_write_text
from roughsense.simulate import simulate_run, write_run

RESULTS = Path(__file__).resolve().parent / "results" / "simulate.csv"


def _size(p: Path) -> int:
    if p.is_file():
        return p.stat().st_size
    return sum(f.stat().st_size for f in p.rglob("*") if f.is_file())


def run(quick: bool = False, terrains=("lunalab", "lakeshore", "mine"), speeds=(0.1, 0.3, 0.5)) -> list[dict]:
    if quick:
        terrains, speeds = ("lunalab",), (0.3,)
    rows = []
    for k in terrains:
        for v in speeds:
            t = time.perf_counter()
            r = simulate_run(k, speed=v, seed=0, progress=False)
            t_sim = time.perf_counter() - t
            out = Path(tempfile.mkdtemp(prefix="rs-bench-sim-"))
            try:
                t = time.perf_counter()
                paths = write_run(r, out, fmt="ros2")
                t_write = time.perf_counter() - t
                size = _size(paths["bag"])
            finally:
                shutil.rmtree(out, ignore_errors=True)
            tm = r.meta["timings_s"]
            st = r.meta["lidar_stats"]
            rows.append(
                {
                    "terrain": k,
                    "speed": v,
                    "run_s": round(r.duration, 1),
                    "driven_m": round(r.meta["driven_length_m"], 1),
                    "terrain_s": round(tm["terrain"], 2),
                    "rover_imu_s": round(tm["rover_imu"], 2),
                    "lidar_s": round(tm["lidar"], 2),
                    "simulate_s": round(t_sim, 2),
                    "write_s": round(t_write, 2),
                    "total_s": round(t_sim + t_write, 2),
                    "scans": st["scans"],
                    "raw_points": st["raw_points"],
                    "map_points": st["map_points"],
                    "clouds": len(r.clouds),
                    "bag_mb": round(size / 1e6, 1),
                    "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 0),
                }
            )
            print(" ".join(f"{a}={b}" for a, b in rows[-1].items()), flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--terrains", default="lunalab,lakeshore,mine")
    ap.add_argument("--speeds", default="0.1,0.3,0.5")
    a = ap.parse_args()
    rows = run(a.quick, tuple(a.terrains.split(",")), tuple(float(s) for s in a.speeds.split(",")))
    cols = list(rows[0])
    text = "# " + f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores\n"
    text += ",".join(cols) + "\n" + "\n".join(",".join(str(r[c]) for c in cols) for r in rows) + "\n"
    atomic_write_text(RESULTS, text)
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()
