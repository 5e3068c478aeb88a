"""``roughsense warmup``: compile every numba kernel now (or check that the disk cache has them),
so that no later command waits for compilation or counts it in a timing table.

The setup (``make setup``) runs it after installing. The work is a small seeded map and a short
synthetic drive through the estimator: the same code paths, hence the same kernel signatures, as
``roughsense map`` and ``roughsense run``. A later :func:`warm` of the same part finds everything
in numba's cache and costs the loading only.
"""

from __future__ import annotations

import time

HELP = "compile the numba kernels now (done at setup), so that no run waits for compilation"
DESCRIPTION = (
    "Run every compiled kernel once on a small seeded map and a short synthetic drive through the "
    "online estimator: numba compiles what its disk cache does not hold yet (about half a minute "
    "after an install or an upgrade) and stores it, so that later commands only load it. Prints "
    "how many kernels were compiled and how long it took."
)

PARTS = ("map", "run", "threads")


def add_arguments(p):
    p.add_argument(
        "--part",
        action="append",
        choices=PARTS,
        help="only these kernels: map (whole-map binning and fits), run (the estimator's), threads "
        "(the multi-threaded whole-map fit); default all",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing when nothing had to be compiled")


def run(args) -> int:
    t0 = time.perf_counter()
    seconds, count = warm(tuple(args.part or PARTS))
    wall = time.perf_counter() - t0
    if count:
        print(f"warmup: compiled {count} numba kernel(s) in {seconds:.1f} s (cached for later runs)")
    elif not args.quiet:
        print(f"warmup: every kernel was in numba's cache (loaded in {wall:.2f} s)")
    return 0


def warm(parts: tuple[str, ...] = PARTS) -> tuple[float, int]:
    """Run the kernels of ``parts`` once; returns (seconds compiling, kernels compiled)."""
    import warnings

    from roughsense.core.kernels.compile import compile_log

    log = compile_log()
    snap = log.snapshot()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if "map" in parts:
            _map_work(threads=1)
        if "threads" in parts:
            _map_work(threads=0)
        if "run" in parts:
            _run_work()
    return log.since(snap)


def _cloud(seed: int = 0, size: float = 8.0, per_cell: int = 40):
    """A seeded rough plane (with a sparse band and a step, for the fill and the window paths)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    n = int(per_cell * (size / 0.25) ** 2)
    xy = rng.uniform(-1.0, size, (n, 2))
    z = 0.05 * np.sin(xy[:, 0]) + rng.normal(0.0, 0.01, n) + 0.2 * (xy[:, 1] > size / 2)
    pts = np.c_[xy, z]
    keep = (np.abs(xy[:, 1] - 1.0) > 0.3) | (rng.random(n) < 0.05)  # a sparse band: coarse fill
    return pts[keep]


def _map_work(threads: int) -> None:
    from roughsense.app.mapping import map_cloud
    from roughsense.config import Config
    from roughsense.core.roughness import compute_roughness

    cfg = Config().replace(roughness={"threads": threads})
    if threads != 1:  # the threaded kernel runs from 4,000 cells
        compute_roughness(_cloud(1, size=20.0, per_cell=12), cfg)
        return
    pts = _cloud()
    map_cloud(pts, cfg, progress=False)
    map_cloud(pts, cfg, pose=(3.0, 3.0, 0.0), progress=False)


def _run_work() -> None:
    import numpy as np

    from roughsense.config import Config
    from roughsense.core.estimator import Estimator
    from roughsense.core.records import CloudMap, ImuBatch, Pose, Speed

    cfg = Config()
    est = Estimator(cfg)
    pts = _cloud(2)
    rng = np.random.default_rng(3)
    speed, rate = 0.3, cfg.imu.sample_rate
    est.feed(CloudMap(0.0, pts))
    t = 0.0
    while t < 12.0:  # along x over ~14 cells, 0.1 s steps: pose, speed, IMU
        est.feed(Speed(t, speed))
        est.feed(Pose(t, 0.5 + speed * t, 2.0, 0.0))
        ts = t + np.arange(int(rate * 0.1)) / rate
        acc = rng.normal(0.0, 0.5, (ts.size, 3)) + (0.0, 0.0, 9.81)
        est.feed(ImuBatch(ts, acc))
        t += 0.1
        if abs(t - 6.0) < 0.05:
            est.feed(CloudMap(t, pts[: len(pts) * 3 // 4]))  # a new map: re-ingest, cache carried over
    est.timing_table()
    from roughsense.core.kernels.binning import xy_extent

    xy_extent(pts)  # the bag replay's extent check of each cloud
    # the observation of a cell (the drive above leaves no cell with a complete IMU window, so a
    # real run's first observation compiled it: issue 15 item 3)
    from roughsense.core.vibration import observe_cell

    observe_cell(
        np.ones(120), np.full(120, speed), cfg.imu, cfg.estimator.min_samples, cfg.estimator.min_speed
    )
