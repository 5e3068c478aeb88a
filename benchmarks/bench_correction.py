"""Per-update cost of the correction suite (issue 11 item 4, "cost stays online").

The correction is no longer only the paper's 2-parameter RLS: one
:class:`~roughsense.core.models.suite.CorrectionSuite` per estimator runs, at every update, in
the estimator's order (``Estimator._update`` / ``_region``):

1. ``score``          — the self-check scores the kept predictions of the cell just left;
2. ``observe``        — the cell's features are read from the map, every model learns;
3. (``prediction``    — ``LocalPredictor.predict`` at the new pose, when a predictor is given;)
4. ``correct_map``    — the whole global map: far-band model, ``v_paper``, ``v_std``, ``v_hw95``,
   ``model``; the estimator runs it when the map is read (``Estimator.costmap``: a publish, the
   end of a run), not at every update, so it is timed here but not counted in ``correction``;
5. ``correct_region`` — the cells within ``estimator.log_radius`` of the rover: every model
   (kriging included), the self-checked blend, ``v_std`` (the index preparation of
   ``Estimator._region`` is timed with it, as in the estimator's correction block).

:func:`drive` runs that sequence along a path over a map's global grid with synthetic
observations ``v_imu = clip(0.8 V_pc + 0.1 + N(0, 0.03))`` of the cell left (seeded), so that
every model learns and the kriging has observations; the first ``warm`` updates fill the
self-check's history and the kriging's observations and are not timed. The map update block
(merging the window, footprint of the window) is not timed here: the footprint layers are
computed once over the whole grid.

    .venv/bin/python benchmarks/bench_correction.py              # 4M map, 3 repetitions
    .venv/bin/python benchmarks/bench_correction.py --profile    # + cProfile of score / correct_region

``benchmarks/run.py`` calls :func:`run_variants` and :func:`correct_map_times` in its worker.

BLAS runs single-threaded here, as under the ``roughsense`` command (which sets
``OPENBLAS_NUM_THREADS=1`` unless the environment says otherwise): the correction's dense solves
are small (at most a few hundred rows), and OpenBLAS's thread pool makes them 10-70x slower in
wall-clock time as soon as other work shares the cores (measured with a load of 10 on two cores:
``correct_region`` p50 84 ms with the pool, 1.2 ms without).
"""

from __future__ import annotations

import os

for _v in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy is imported (see above)

import argparse  # noqa: E402
import cProfile  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

#: (label, what it is, correction overrides)
VARIANTS = (
    ("roughsense", "default: the self-check over every model", {}),
    ("paper", "correction.model: paper (every model still runs side by side)", {"model": "paper"}),
    (
        "paper alone",
        "footprint, regression, kriging off: the suite with the paper's line only (lower bound)",
        {"footprint": False, "regression": False, "kriging": False},
    ),
)
BLOCKS = ("score", "observe", "correct_map", "correct_region")
#: what the estimator does at every update (correct_map runs per read of the map)
PER_UPDATE = ("score", "observe", "correct_region")
FORCED = ("pc", "paper", "footprint", "regression", "kriging", "full")


def map_layers(v_pc: np.ndarray, slope_deg: np.ndarray, cfg, heading: float = 0.0) -> dict:
    """The layers the suite reads and writes (SUITE_LAYERS + v_pc, v_corrected, slope_deg),
    float32, of ``v_pc``'s shape; the footprint over the whole grid at one heading."""
    from roughsense.core.models.footprint import footprint_layers, footprint_offsets
    from roughsense.core.models.suite import SUITE_LAYERS

    v = np.ascontiguousarray(v_pc, np.float32)
    lay = {n: np.full(v.shape, np.nan, np.float32) for n in ("v_corrected", *SUITE_LAYERS)}
    lay["v_pc"] = v
    lay["slope_deg"] = np.ascontiguousarray(slope_deg, np.float32)
    c = cfg.correction
    off = footprint_offsets(heading, c.wheelbase, c.track, cfg.grid.resolution)
    lay["fp_mean"], lay["fp_max"] = footprint_layers(v, off, slice(0, v.shape[0]), slice(0, v.shape[1]))
    return lay


def _region_args(layers: dict, index0, res: float, radius: int, kx: int, ky: int, x: float, y: float):
    """``Estimator._region``'s preparation: known cells within ``radius`` cells, their centres,
    distances to the rover and keys."""
    from roughsense.core.models.suite import cell_keys64

    ny, nx = layers["v_pc"].shape
    rows = slice(max(ky - radius - index0[1], 0), max(min(ky + radius + 1 - index0[1], ny), 0))
    cols = slice(max(kx - radius - index0[0], 0), max(min(kx + radius + 1 - index0[0], nx), 0))
    rr, cc = np.nonzero(np.isfinite(layers["v_pc"][rows, cols]))
    rr = rr + rows.start
    cc = cc + cols.start
    pkx = (cc + index0[0]).astype(np.int64)
    pky = (rr + index0[1]).astype(np.int64)
    xy = np.c_[(pkx + 0.5) * res, (pky + 0.5) * res]
    dist = np.hypot(xy[:, 0] - x, xy[:, 1] - y)
    return rr, cc, xy, dist, cell_keys64(pkx, pky)


def drive(
    cfg,
    layers: dict,
    index0,
    poses: np.ndarray,
    predictor=None,
    warm: int = 100,
    seed: int = 0,
    speed: float = 0.5,
    noise: float = 0.03,
    profiler: cProfile.Profile | None = None,
):
    """One drive along ``poses`` (one cell apart) over the map ``layers`` (its first cell
    ``index0``); returns (times, suite, observations): ``times[block]`` (wall, CPU) arrays [ms]
    of the updates after ``warm`` (blocks: BLOCKS, ``prediction`` with a predictor, ``correction``
    = the sum of PER_UPDATE, ``total`` = prediction + correction), the suite, and the observations fed
    (features, xy, v_imu) for :func:`replay`. ``profiler`` is enabled around score and
    correct_region only."""
    from roughsense.core.models.suite import CorrectionSuite

    res = float(cfg.grid.resolution)
    radius = int(cfg.estimator.log_radius)
    suite = CorrectionSuite(cfg)
    rng = np.random.default_rng([seed, 11])
    if predictor is not None:
        predictor.cache.clear()
    ny, nx = layers["v_pc"].shape
    names = [*BLOCKS, "prediction"] if predictor is not None else list(BLOCKS)
    wall = {b: [] for b in names}
    cpu = {b: [] for b in names}
    obs = []
    clock, tclock = time.perf_counter, time.thread_time
    left = None
    for i, (x, y, z) in enumerate(poses):
        kx, ky = math.floor(x / res), math.floor(y / res)
        tw = dict.fromkeys(names, 0.0)
        tc = dict.fromkeys(names, 0.0)
        if left is not None:
            r, c = left[1] - index0[1], left[0] - index0[0]
            v = float(layers["v_pc"][r, c]) if 0 <= r < ny and 0 <= c < nx else math.nan
            v_imu = float(
                np.clip(0.8 * (v if math.isfinite(v) else 0.0) + 0.1 + noise * rng.standard_normal(), 0, 1)
            )
            cxy = ((left[0] + 0.5) * res, (left[1] + 0.5) * res)
            # 1. the self-check
            if profiler is not None:
                profiler.enable()
            t0, c0 = clock(), tclock()
            suite.score(left[0], left[1], v_imu)
            tw["score"], tc["score"] = clock() - t0, tclock() - c0
            if profiler is not None:
                profiler.disable()
            # 2. every model learns (the estimator's _cell_features + observe)
            t0, c0 = clock(), tclock()
            if 0 <= r < ny and 0 <= c < nx:
                f = CorrectionSuite.features(layers, np.array([r]), np.array([c]), speed)[0]
            else:
                f = np.array([np.nan, np.nan, np.nan, 0.0, speed])
            suite.observe(f, cxy, v_imu)
            tw["observe"], tc["observe"] = clock() - t0, tclock() - c0
            obs.append((f, cxy, v_imu))
        # 3. prediction at the new pose
        if predictor is not None:
            t0, c0 = clock(), tclock()
            predictor.predict(x, y, z)
            tw["prediction"], tc["prediction"] = clock() - t0, tclock() - c0
        # 4. the whole map
        t0, c0 = clock(), tclock()
        suite.correct_map(layers)
        tw["correct_map"], tc["correct_map"] = clock() - t0, tclock() - c0
        # 5. the region around the rover
        if profiler is not None:
            profiler.enable()
        t0, c0 = clock(), tclock()
        rr, cc, xy, dist, keys = _region_args(layers, index0, res, radius, kx, ky, x, y)
        suite.correct_region(layers, rr, cc, xy, dist, keys, speed)
        tw["correct_region"], tc["correct_region"] = clock() - t0, tclock() - c0
        if profiler is not None:
            profiler.disable()
        left = (kx, ky)
        if i >= warm:
            for b in names:
                wall[b].append(tw[b])
                cpu[b].append(tc[b])
    times = {b: (np.array(wall[b]) * 1e3, np.array(cpu[b]) * 1e3) for b in names}
    corr = [sum(times[b][k] for b in PER_UPDATE) for k in (0, 1)]
    times["correction"] = (corr[0], corr[1])
    if predictor is not None:
        times["total"] = (corr[0] + times["prediction"][0], corr[1] + times["prediction"][1])
    return times, suite, obs


def _summary(per_rep: list[dict]) -> dict:
    """Per block and clock: p50 and p95 of each repetition, then the median over repetitions;
    also the p95 of every repetition (its spread)."""
    out = {}
    for b in per_rep[0]:
        for k, clk in enumerate(("wall", "cpu")):
            p50 = [float(np.percentile(t[b][k], 50)) for t in per_rep]
            p95 = [float(np.percentile(t[b][k], 95)) for t in per_rep]
            out[f"{b}_{clk}"] = {
                "median": float(np.median(p50)),
                "p95": float(np.median(p95)),
                "p95_reps": p95,
                "n": int(per_rep[0][b][k].size),
            }
    return out


def run_variants(layers: dict, index0, poses, predictor=None, reps: int = 3, warm: int = 100) -> dict:
    """Every VARIANT: ``reps`` drives (noise seeds 0..reps-1); the summary per block, the number
    of timed updates, the models, the far-band model the default publishes; and the default's
    suite and observations (for :func:`correct_map_times`)."""
    from roughsense.config import Config

    res: dict = {"variants": {}}
    warm = min(warm, len(poses) // 2)
    for label, _what, over in VARIANTS:
        cfg = Config().replace(correction=over) if over else Config()
        per_rep = []
        for rep in range(reps):
            times, suite, obs = drive(cfg, layers, index0, poses, predictor, warm=warm, seed=rep)
            per_rep.append(times)
        far = suite.models[suite.published_model(suite.board.nb - 1)]
        res["variants"][label] = {
            **_summary(per_rep),
            "models": [m.key for m in suite.models],
            "far_model": far.key,
            "n_obs": int(suite._oy.size),
        }
        if label == "roughsense":
            res["suite"], res["obs"] = suite, obs
    res["warm"], res["timed"], res["reps"] = warm, len(poses) - warm, reps
    return res


def replay(cfg, obs):
    """A fresh suite fed the observations of a drive (its models trained, no self-check)."""
    from roughsense.core.models.suite import CorrectionSuite

    s = CorrectionSuite(cfg)
    for f, xy, v in obs:
        s.observe(f, xy, v)
    return s


def correct_map_times(layers: dict, suite, obs, reps: int = 200) -> dict:
    """``correct_map`` on ``layers``: with ``suite`` as it stands (its self-check's far-band
    choice) and with each model forced as published (``correction.model``; trained by replaying
    ``obs``). Wall and thread CPU time [ms]: median and p95 per case."""
    from roughsense.config import Config

    cases = {"self-check": suite}
    for m in FORCED:
        cases[m] = replay(Config().replace(correction={"model": m}), obs)
    out = {}
    for name, s in cases.items():
        s.correct_map(layers)  # first touch of the output layers
        t, tc = [], []
        for _ in range(reps):
            t0, c0 = time.perf_counter(), time.thread_time()
            s.correct_map(layers)
            t.append(time.perf_counter() - t0)
            tc.append(time.thread_time() - c0)
        t, tc = np.array(t) * 1e3, np.array(tc) * 1e3
        out[name] = {
            "median": float(np.median(t)),
            "p95": float(np.percentile(t, 95)),
            "cpu_median": float(np.median(tc)),
            "cpu_p95": float(np.percentile(tc, 95)),
            "model": s.models[s.published_model(s.board.nb - 1)].key,
        }
    return out


def layer160k_set(cfg, v_pc: np.ndarray) -> dict:
    """The 160,000-cell layer set: ``v_pc`` (run.py's ``_layer160k``), slopes uniform 0-20 deg."""
    rng = np.random.default_rng(1)
    slope = rng.uniform(0, 20, v_pc.shape).astype(np.float32)
    slope[np.isnan(v_pc)] = np.nan
    return map_layers(v_pc, slope, cfg)


def profile_text(prof: cProfile.Profile, n: int = 12) -> str:
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(n)
    return buf.getvalue()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", default="4M", help="benchmark map (benchmarks/maps.py SIZES)")
    ap.add_argument("--reps", type=int, default=3, help="drives per variant")
    ap.add_argument("--warm", type=int, default=100, help="untimed updates first")
    ap.add_argument("--timed", type=int, default=200, help="timed updates per drive")
    ap.add_argument(
        "--profile", action="store_true", help="cProfile score + correct_region (default variant)"
    )
    args = ap.parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import maps
    import numba
    import run

    from roughsense.config import Config
    from roughsense.core.predictor import LocalPredictor
    from roughsense.core.roughness import compute_roughness

    numba.set_num_threads(1)
    cfg = Config()
    pts, _, path = run.load_map(args.size, 1)
    poses = maps.path_poses(path, args.warm + args.timed, start=1.0)
    whole = compute_roughness(pts, cfg, engine="batched")
    layers = map_layers(whole.v_pc, whole.slope_deg, cfg, heading_at(poses))
    pred = LocalPredictor(cfg)
    pred.set_map(pts)
    r = run_variants(layers, whole.geometry.index0, poses, pred, args.reps, args.warm)
    print(
        f"{args.size}: {layers['v_pc'].size} cells, {r['warm']} warm-up + {r['timed']} timed updates, {r['reps']} reps"
    )
    for label, v in r["variants"].items():
        print(f"  {label} (models {', '.join(v['models'])}; far band publishes {v['far_model']}):")
        for b in (*BLOCKS, "correction", "prediction", "total"):
            w, c = v[f"{b}_wall"], v[f"{b}_cpu"]
            print(
                f"    {b:15s} wall p50 {w['median']:.3f} p95 {w['p95']:.3f} ms | CPU p50 {c['median']:.3f} "
                f"p95 {c['p95']:.3f} ms"
            )
    l160 = layer160k_set(cfg, run._layer160k())
    for k, v in correct_map_times(l160, r["suite"], r["obs"]).items():
        print(
            f"  correct_map 160k cells, {k:10s} ({v['model']}): wall p50 {v['median']:.3f} p95 {v['p95']:.3f} ms"
            f" | CPU p50 {v['cpu_median']:.3f} p95 {v['cpu_p95']:.3f} ms"
        )
    if args.profile:
        prof = cProfile.Profile()
        drive(cfg, layers, whole.geometry.index0, poses, pred, warm=args.warm, profiler=prof)
        print(profile_text(prof, 15))
    return 0


def heading_at(poses: np.ndarray) -> float:
    """Heading [rad] of the drive at its first poses (for the footprint layers)."""
    if len(poses) < 2:
        return 0.0
    d = poses[min(4, len(poses) - 1), :2] - poses[0, :2]
    return float(math.atan2(d[1], d[0]))


if __name__ == "__main__":
    sys.exit(main())
