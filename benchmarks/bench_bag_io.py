"""Throughput of writing and reading bags (roughsense.io.bags) in the three formats, and
``roughsense run`` as a whole process (issue 15 item 4: >= 50x real time).

    .venv/bin/python benchmarks/bench_bag_io.py [seconds_of_run]
    .venv/bin/python benchmarks/bench_bag_io.py --process [--repeats N] [--previous REV]
    .venv/bin/python benchmarks/bench_bag_io.py --replay [--repeats N] [--previous REV]

A synthetic run: IMU at 200 Hz, poses (TF map->odom->base + odometry) at 20 Hz, cmd_vel at 10 Hz,
and an accumulated cloud map at 1 Hz growing by 20 000 points per second. Printed: write and read
time per format, and read rates (IMU messages/s, cloud points/s) — to compare with real time.

``--process``: the simulated 80 s lunalab bag of ``bench_process.py`` (ROS 2 sqlite3, the whole
map republished every 2 s), ``roughsense run BAG -o DIR --force`` as a fresh single-threaded
process ``N`` times (median wall and CPU), x real time, for this checkout and for ``REV`` (default
:data:`BEFORE`, the last commit before this work; its kernels compiled by one untimed run first);
then where the time of one run goes (in one process: imports, kernel warm-up, opening the bag,
the replay, and writing split into the CSV logs, the figures and the rest), for both.

``--replay``: the per-message part alone, in process: the bag replay (records read and
decoded), the estimator fed records read beforehand, and both, for this checkout and ``REV``.
"""

from __future__ import annotations

import json
import math
import subprocess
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


#: the last commit before the replay work of issue 15 item 4 / issue 14 item 6
BEFORE = "ee18ebd"
PHASES = (
    "start + imports",
    "warm-up (kernels, filter design)",
    "open bag",
    "replay",
    "write: CSV logs",
    "write: figures",
    "write: rest",
)


def phases(bag: str, out: str) -> dict:
    """Seconds of each step of one ``roughsense run`` (what run_cmd does), in this process."""
    import roughsense.app.pipeline as pl
    from roughsense.cli.run_cmd import warm_kernels
    from roughsense.config import Config
    from roughsense.io.bags import open_bag

    marks = [time.perf_counter()]
    warm_kernels()
    marks.append(time.perf_counter())
    spent = {"csv": 0.0, "fig": 0.0}

    def timed_fn(mod, name, key):
        f = getattr(mod, name)

        def g(*a, **k):
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                spent[key] += time.perf_counter() - t0

        setattr(mod, name, g)

    import roughsense.viz.correction as vc
    import roughsense.viz.maps as vm

    for name in ("_csv", "_log_csv"):
        if hasattr(pl, name) and name == "_csv":
            timed_fn(pl, name, "csv")
        elif hasattr(pl.RunResult, name):
            timed_fn(pl.RunResult, name, "csv")
    timed_fn(vm, "plot_rls", "fig")
    timed_fn(vm, "plot_run_maps", "fig")
    timed_fn(vc, "plot_correction", "fig")
    cfg = Config()
    with open_bag(bag, cfg.bag) as b:
        cfg = pl._resolved(cfg, b)
        marks.append(time.perf_counter())
        kw = {"spool": out + ".spool"} if "spool" in pl.run_records.__code__.co_varnames else {}
        res = pl.run_records(
            b.records(batch_imu=True), cfg, source=bag, time_range=b.time_range, progress=False, **kw
        )
        marks.append(time.perf_counter())
    res.write(out)
    marks.append(time.perf_counter())
    w = marks[4] - marks[3]
    return {
        "start + imports": marks[0] - START,
        "warm-up (kernels, filter design)": marks[1] - marks[0],
        "open bag": marks[2] - marks[1],
        "replay": marks[3] - marks[2],
        "write: CSV logs": spent["csv"],
        "write: figures": spent["fig"],
        "write: rest": w - spent["csv"] - spent["fig"],
        "updates": len(res.estimator.updates),
    }


def process(repeats: int, previous: str) -> None:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_process as bp

    bag, dur = bp.sim_bag()
    ours = bp._env()
    rel = bp.previous_release(previous)
    envs = {"this checkout": ours}
    if rel is not None:
        envs[f"before ({previous})"] = bp._env(PYTHONPATH=str(rel))
    py = [sys.executable, "-m", "roughsense"]
    print(f"roughsense run on the simulated {dur:.1f} s bag {bag} ({repeats} runs, median):")
    rows = {}
    with tempfile.TemporaryDirectory(dir=bp.CACHE) as d:
        for label, env in envs.items():
            out = Path(d) / label.split()[0]
            subprocess.run(
                [*py, "run", str(bag), "-o", str(out), "--force"],
                env=env,
                capture_output=True,
                check=True,
                cwd=bp.NEUTRAL,
            )
            r = bp.timed([*py, "run", str(bag), "-o", str(out), "--force"], env, repeats)
            rows[label] = r
            print(
                f"  {label:24s} wall {r['wall']:6.2f} s ({dur / r['wall']:5.1f}x real time), CPU {r['cpu']:6.2f} s ({dur / r['cpu']:5.1f}x)"
            )
        if len(rows) == 2:
            a, b = rows.values()
            print(
                f"  ratio before / now: wall {b['wall'] / a['wall']:.2f}x, CPU {b['cpu'] / a['cpu']:.2f}x (target: >= 50x real time)"
            )
        print("where the time of one run goes (one process each, seconds; median of the runs):")
        table = {}
        for label, env in envs.items():
            got = []
            for k in range(repeats):
                out = Path(d) / f"ph{k}-{label.split()[0]}"
                p = subprocess.run(
                    [sys.executable, __file__, "--phases", str(bag), str(out)],
                    env=env,
                    capture_output=True,
                    text=True,
                    check=True,
                    cwd=bp.NEUTRAL,
                )
                got.append(json.loads(p.stdout.strip().splitlines()[-1]))
            table[label] = {k: float(np.median([g[k] for g in got])) for k in (*PHASES, "updates")}
        labels = list(table)
        print(f"  {'step':34s}" + "".join(f"{lab:>26s}" for lab in labels))
        for k in PHASES:
            print(f"  {k:34s}" + "".join(f"{table[lab][k]:26.2f}" for lab in labels))
        print(f"  {'sum':34s}" + "".join(f"{sum(table[lab][k] for k in PHASES):26.2f}" for lab in labels))


REPLAY_CHILD = """
import json, sys, time, warnings
warnings.simplefilter("ignore")
from roughsense.cli.run_cmd import warm_kernels
import roughsense.app.pipeline as pl
from roughsense.config import Config
from roughsense.core.estimator import Estimator
from roughsense.io.bags import open_bag
bag, repeats = sys.argv[1], int(sys.argv[2])
warm_kernels()
cfg = Config()
def records():
    with open_bag(bag, cfg.bag) as b:
        c = pl._resolved(cfg, b)
        t0 = time.process_time()
        recs = list(b.records(batch_imu=True))
        return c, recs, time.process_time() - t0
def feed(c, recs):
    est = Estimator(c)
    t0 = time.process_time()
    for r in recs:
        est.feed(r)
    est.costmap
    return time.process_time() - t0, len(est.updates), getattr(est.predictor, "rebinned", 0)
def both():
    with open_bag(bag, cfg.bag) as b:
        c = pl._resolved(cfg, b)
        est = Estimator(c)
        t0 = time.process_time()
        for r in b.records(batch_imu=True):
            est.feed(r)
        est.costmap
        return time.process_time() - t0
c, recs, _ = records()
feed(c, recs)
out = {"read": [], "estimator": [], "both": []}
for _ in range(repeats):
    out["read"].append(records()[2])
    e, n, rb = feed(c, recs)
    out["estimator"].append(e)
    out["both"].append(both())
out["updates"], out["rebinned"] = n, rb
print(json.dumps(out))
"""


def replay_section(repeats: int, previous: str) -> None:
    """In-process CPU seconds of the bag replay alone (records read and decoded), of the estimator
    alone (records read beforehand) and of both together, this checkout and ``previous``
    interleaved (each in its own process, after a warm-up pass), as x real time."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import bench_process as bp

    bag, dur = bp.sim_bag()
    envs = {"this checkout": bp._env()}
    rel = bp.previous_release(previous)
    if rel is not None:
        envs[f"before ({previous})"] = bp._env(PYTHONPATH=str(rel))
    got: dict[str, list] = {k: [] for k in envs}
    for _ in range(repeats):
        for label, env in envs.items():
            p = subprocess.run(
                [sys.executable, "-c", REPLAY_CHILD, str(bag), "3"],
                env=env,
                capture_output=True,
                text=True,
                check=True,
                cwd=bp.NEUTRAL,
            )
            got[label].append(json.loads(p.stdout.strip().splitlines()[-1]))
    print(
        f"replay of the simulated {dur:.1f} s bag in one process ({repeats} processes x 3 passes, median CPU seconds: "
        "the machine is shared, CPU time is what the work costs):"
    )
    print(f"  {'part':44s}" + "".join(f"{lab:>26s}" for lab in envs))
    med = {}
    for part, what in (
        ("read", "bag replay alone (read, decode, records)"),
        ("estimator", "estimator alone (records read before)"),
        ("both", "replay + estimator"),
    ):
        row = {lab: float(np.median([v for g in got[lab] for v in g[part]])) for lab in envs}
        med[part] = row
        print(f"  {what:44s}" + "".join(f"{row[lab]:8.3f} s ({dur / row[lab]:6.1f}x)    " for lab in envs))
    labels = list(envs)
    if len(labels) == 2:
        a, b = labels
        print("  ratio before / now: " + ", ".join(f"{k} {med[k][b] / med[k][a]:.2f}x" for k in med))
    print(
        f"  updates {got[labels[0]][0]['updates']}; maps binned from the previous one: {got[labels[0]][0]['rebinned']}"
    )


START = time.perf_counter()

if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--phases":
        print(json.dumps(phases(sys.argv[2], sys.argv[3])))
    elif len(sys.argv) > 1 and sys.argv[1] in ("--process", "--replay"):
        import argparse

        ap = argparse.ArgumentParser()
        ap.add_argument("--process", action="store_true")
        ap.add_argument("--replay", action="store_true")
        ap.add_argument("--repeats", type=int, default=3)
        ap.add_argument("--previous", default=BEFORE)
        a = ap.parse_args()
        if a.replay:
            replay_section(a.repeats, a.previous)
        else:
            process(a.repeats, a.previous)
    else:
        main(float(sys.argv[1]) if len(sys.argv) > 1 else 30.0)
