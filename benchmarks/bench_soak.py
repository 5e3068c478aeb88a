"""Memory over a long replay (issue 14 item 6): flat after warm-up, logs streamed to disk.

    .venv/bin/python benchmarks/bench_soak.py [--hours 1.0] [--trace] [--no-write]

What is measured: the record stream of a simulated run (``simulate_run("lunalab", 1.0 m/s,
seed 0)``, 200 Hz IMU, 30 Hz poses, 10 Hz speed, its final LiDAR map) driven lap after lap for
``--hours`` of simulated time, fed through :func:`roughsense.app.pipeline.run_records` (the
pipeline of ``roughsense run`` less the bag decoding: the records come from the simulator, not
from a bag of that length). The rover drives the same 22 m path again each lap (a pose jump back
to its start), so the map stops growing after the first lap and any growth after it is the
replay's own. The map is republished (the same points) at the start of every lap, as a SLAM node
republishes its map.

Printed: peak RSS (``ru_maxrss``) and current RSS at 10 % and at 100 % of the records, their
difference (target: within 50 MB), updates, the replay's speed against real time, and then the
peak while writing the run's outputs (``RunResult.write``; logs included). The simulated run is
made once in a child process and cached (``$ROUGHSENSE_BENCH_CACHE``, default
``/tmp/roughsense-bench``), so that the simulator's own memory is not in the peaks.

``--trace``: tracemalloc snapshots at 10 % and 100 %, and the 15 largest growths between them
(file:line), to find what grows (slow: about 3x).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CACHE = Path(os.environ.get("ROUGHSENSE_BENCH_CACHE", Path(tempfile.gettempdir()) / "roughsense-bench"))
SIM = {"terrain": "lunalab", "speed": 1.0, "seed": 0}
SIM_VERSION = 1


def sim_file() -> Path:
    """The simulated run's records as arrays (made once, in a child process)."""
    p = CACHE / f"soak_v{SIM_VERSION}_{SIM['terrain']}_{SIM['speed']}_{SIM['seed']}.npz"
    if not p.exists():
        subprocess.run([sys.executable, __file__, "--make", str(p)], check=True)
    return p


def make(path: Path) -> None:
    from roughsense.simulate import simulate_run

    r = simulate_run(SIM["terrain"], speed=SIM["speed"], seed=SIM["seed"], progress=False)
    poses = np.array([[p.t, p.x, p.y, p.z, p.qx, p.qy, p.qz, p.qw] for p in r.poses])
    speeds = np.array([[s.t, s.v] for s in r.speeds])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, imu_t=r.imu.t, imu_acc=r.imu.acc, poses=poses, speeds=speeds, cloud=r.clouds[-1].points)
    os.replace(tmp, path)


def rss_mb() -> tuple[float, float]:
    """(peak, current) resident set size [MB]."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    with open("/proc/self/statm") as f:
        cur = int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    return peak, cur


def lap_events(d) -> tuple[list, float]:
    """One lap's records (times from 0) in time order, IMU in batches between the other records
    (as ``BagSource.records(batch_imu=True)`` gives them), and the lap's duration [s]."""
    t_imu, acc = d["imu_t"], d["imu_acc"]
    t0 = float(t_imu[0])
    poses, speeds = d["poses"], d["speeds"]
    others = [(float(p[0]) - t0, 1, i) for i, p in enumerate(poses)]
    others += [(float(s[0]) - t0, 2, i) for i, s in enumerate(speeds)]
    others.sort()
    ti = t_imu - t0
    ev = []
    j = 0
    for t, kind, i in others:
        k = int(np.searchsorted(ti, t, side="right"))
        if k > j:
            ev.append(("imu", ti[j:k], acc[j:k]))
            j = k
        ev.append(("pose", poses[i]) if kind == 1 else ("speed", speeds[i]))
    if j < ti.size:
        ev.append(("imu", ti[j:], acc[j:]))
    return ev, float(ti[-1]) + 0.05


def records(d, hours: float, marks: dict):
    """The lap records for ``hours`` of simulated time; RSS (and tracemalloc snapshots) are taken
    when 10 % of the laps were yielded (``marks``)."""
    from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed

    ev, lap = lap_events(d)
    n_laps = max(1, int(round(hours * 3600 / lap)))
    marks["laps"], marks["lap_s"] = n_laps, lap
    cloud = np.ascontiguousarray(d["cloud"])
    base = 1.7e9
    for k in range(n_laps):
        if k == max(1, n_laps // 10):
            marks["rss10"] = rss_mb()
            marks["t10"] = time.perf_counter()
            if marks.get("trace"):
                import tracemalloc

                marks["snap10"] = tracemalloc.take_snapshot()
        s = base + k * lap
        yield CloudMap(s, cloud)
        for e in ev:
            if e[0] == "imu":
                yield ImuBatch(e[1] + s, e[2])
            elif e[0] == "pose":
                p = e[1]
                yield Pose(float(p[0]) - float(d["imu_t"][0]) + s, *(float(v) for v in p[1:]))
            else:
                yield Speed(float(e[1][0]) - float(d["imu_t"][0]) + s, float(e[1][1]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hours", type=float, default=1.0, help="simulated time to replay [h] (default 1)")
    ap.add_argument("--trace", action="store_true", help="tracemalloc diff between 10 %% and 100 %%")
    ap.add_argument("--no-write", action="store_true", help="leave out writing the outputs")
    ap.add_argument(
        "--in-memory",
        action="store_true",
        help="keep the logs in memory (no spool: the behaviour before the fix)",
    )
    ap.add_argument("--make", metavar="NPZ", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.make:
        make(Path(a.make))
        return 0
    d = dict(np.load(sim_file()))
    from roughsense.app.pipeline import run_records
    from roughsense.cli.run_cmd import warm_kernels
    from roughsense.config import Config

    warm_kernels()
    marks: dict = {"trace": a.trace}
    if a.trace:
        import tracemalloc

        tracemalloc.start(8)
    start = rss_mb()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(dir=CACHE) as work:
        spool = {} if a.in_memory else spool_arg(work)
        res = run_records(records(d, a.hours, marks), Config(), source="soak", progress=False, **spool)
        t1 = time.perf_counter()
        end = rss_mb()
        n = len(res.estimator.updates)
        sim_s = marks["laps"] * marks["lap_s"]
        print(
            f"soak: {marks['laps']} laps of {marks['lap_s']:.1f} s = {sim_s / 3600:.2f} h simulated, {n} updates, "
            f"replayed in {t1 - t0:.1f} s ({sim_s / (t1 - t0):.0f}x real time); logs "
            f"{'in memory' if not spool else 'streamed to disk'}{' [tracemalloc on]' if a.trace else ''}"
        )
        p10, c10 = marks["rss10"]
        print(f"RSS at start      : peak {start[0]:7.1f} MB, current {start[1]:7.1f} MB")
        print(f"RSS at 10 %       : peak {p10:7.1f} MB, current {c10:7.1f} MB")
        print(f"RSS at 100 %      : peak {end[0]:7.1f} MB, current {end[1]:7.1f} MB")
        grow = end[0] - p10
        per = (end[1] - c10) * 2**20 / max(1, n * 0.9)
        verdict = "met" if grow <= 50 else "NOT met"
        print(
            f"peak growth 10 % -> 100 %: {grow:+.1f} MB (target within 50 MB: {verdict}); "
            f"current {end[1] - c10:+.1f} MB (~{per / 1024:.2f} KB per update)"
        )
        if a.trace:
            import tracemalloc

            snap = tracemalloc.take_snapshot()
            print("largest growths 10 % -> 100 % (tracemalloc):")
            for st in snap.compare_to(marks["snap10"], "lineno")[:15]:
                print(f"  {st.size_diff / 2**20:+8.2f} MB {st.count_diff:+8d} blocks  {st.traceback[0]}")
            tracemalloc.stop()
        if not a.no_write:
            out = Path(work) / "out"
            tw = time.perf_counter()
            res.write(out)
            tw = time.perf_counter() - tw
            w = rss_mb()
            size = sum(f.stat().st_size for f in out.iterdir()) / 2**20
            print(
                f"write: {tw:.1f} s, {size:.0f} MB of outputs; peak RSS {w[0]:.1f} MB "
                f"({w[0] - end[0]:+.1f} MB over the replay's peak)"
            )
    return 0


def spool_arg(work: str) -> dict:
    """run_records' spool argument, when it has one (the logs go to disk there)."""
    import inspect

    from roughsense.app.pipeline import run_records

    return {"spool": work} if "spool" in inspect.signature(run_records).parameters else {}


if __name__ == "__main__":
    sys.exit(main())
