"""The RoughSense benchmark suite (issue 6): our core next to the plain per-cell Open3D loop.

    make bench                                   # = .venv/bin/python benchmarks/run.py
    .venv/bin/python benchmarks/run.py --quick   # short version (~1-2 min)
    .venv/bin/python benchmarks/run.py --sizes 1M,4M

For each rover-like map (``benchmarks/maps.py``: 0.25M, 1M, 4M, 16M points, dense along the
drive) two subprocesses, one after the other, single-threaded (OMP_NUM_THREADS=1,
``numba.set_num_threads(1)``; one extra row runs our whole-map pass on every core), so that sizes and engines do not share memory:

- **roughsense**: ``LocalPredictor.set_map`` (ingest: binning + per-cell signatures), then
  ``predict`` at each pose along the drive, the window moving one cell per update with the cache
  warm from the previous update (the first, cold, update reported apart; several passes with the
  cache cleared in between); a whole-map ``compute_roughness`` (batched, from raw points, coarse
  fill included); the paper's correction ``clip(alpha V_pc + beta)`` of the map's global grid
  (``roughsense.core.correction.apply_correction`` into a preallocated layer, the paper's
  reference); peak memory; the agreement with the Open3D engine on a block of cells; then the
  real per-update correction (``benchmarks/bench_correction.py``): the estimator's sequence
  ``CorrectionSuite.score -> observe -> correct_map -> correct_region`` with the prediction in
  between, on the map's global grid along a drive with synthetic, seeded observations of the cell
  left (after warm-up updates, several drives per variant: the default self-check, ``correction.model:
  paper`` with every model still running, and the paper's line alone as the lower bound), and the
  suite's ``correct_map`` on a 160,000-cell layer set.
- **open3d loop** (``benchmarks/baseline_open3d.py``): per update, numpy masks over the whole cloud
  + numpy binning + ``segment_plane`` per cell (100 iterations); a whole-map pass, both with
  Open3D's default adaptive ``probability`` and with ``probability=1.0`` (all 100 hypotheses, as
  ours). On big maps the whole-map pass is measured on a spread subset of cells and extrapolated
  per point (said in the note).

Whole processes (``benchmarks/bench_process.py``, leave out with ``--no-process``): ``roughsense
--help`` / ``config``, ``roughsense map`` on the 4M map as binary PCD and PLY next to the plain
Open3D script, reading those files with the binary reader and with Open3D's, ``roughsense run`` on
a simulated bag (x real time), the first run after an install (empty numba cache), each also with
the previous release (``--previous REV``) in the same invocation. ``roughsense warmup`` runs
first, so no compilation lands in a timing row; the header says whether any did.

Every row says in its ``compile [s]`` column how long numba spent compiling inside the section it
times (0: none, the kernels came from the disk cache; "-": not measured, e.g. Open3D-only rows;
the whole-process rows: what the command itself reported, or the warm / cold difference).

Times are wall-clock (``perf_counter``) and, for the per-update rows, also the thread's CPU time
(``thread_time``), which leaves out the time the process was preempted by other work on the
machine. Target rows say whether the target is met in this run. Ratios ("x faster") are
measured in the same run. Also the IMU scoring throughput (``benchmarks/bench_imu.py``) and the
RLS update cost (``benchmarks/bench_rls.py``).
Results: printed, and ``benchmarks/results/bench.csv`` + ``bench.md`` (+ the per-block correction
table ``correction.csv``, also in ``bench.md``).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
sys.path.insert(0, str(HERE))

import maps  # noqa: E402

CACHE = Path(os.environ.get("ROUGHSENSE_BENCH_CACHE", Path(tempfile.gettempdir()) / "roughsense-bench"))


# ------------------------------------------------------------------------------------ helpers
def _single_thread() -> None:
    import numba

    numba.set_num_threads(1)


def _peak_reset() -> int:
    """Reset the peak RSS counter (Linux clear_refs); return the current RSS [bytes]."""
    with contextlib.suppress(OSError):
        Path("/proc/self/clear_refs").write_text("5")
    return _status("VmRSS")


def _status(key: str) -> int:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


def load_map(name: str, n_poses: int):
    """The benchmark map (cached on disk under CACHE, keyed by the generator version): points,
    ``n_poses`` update poses and the drive's polyline."""
    n = maps.SIZES[name]
    f = CACHE / f"map_v{maps.VERSION}_{n}.npz"
    if f.exists():
        with np.load(f) as z:
            pts, path = z["points"], z["path"]
    else:
        path = maps.make_path(n / maps.points_per_metre(), 0)
        pts = maps.make_points(path, n, 0)
        CACHE.mkdir(parents=True, exist_ok=True)
        tmp = f.with_suffix(".tmp.npz")
        np.savez(tmp, points=pts, path=path)
        os.replace(tmp, f)
    # the same stretch of the drive for every size (it starts 1 m into the path)
    return pts, maps.path_poses(path, n_poses, start=1.0), path


def _stats(a) -> dict:
    a = np.asarray(a, float)
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "n": int(a.size)}


# ------------------------------------------------------------------------------------ workers
def worker_ours(name: str, n_poses: int, passes: int, quick: bool) -> dict:
    _single_thread()
    import warnings

    from roughsense.config import Config
    from roughsense.core.correction import apply_correction
    from roughsense.core.grid import GridGeometry
    from roughsense.core.kernels.compile import compile_log
    from roughsense.core.predictor import LocalPredictor
    from roughsense.core.rls import Rls
    from roughsense.core.roughness import compute_roughness

    warnings.simplefilter("ignore")
    cfg = Config()
    pts, poses, path = load_map(name, n_poses)
    # warm the compiled kernels (loaded from numba's on-disk cache) on a tiny map
    w = LocalPredictor(cfg)
    w.set_map(pts[:20000])
    w.predict(*poses[0])
    compute_roughness(pts[:20000], cfg)
    log = compile_log()  # numba compilations from here on land in the timed sections: reported
    snap = log.snapshot()
    out: dict = {"points": int(pts.shape[0]), "compile": {}}
    sec = [log.snapshot()]

    def section(name: str) -> None:  # numba compile seconds inside the section just timed
        out["compile"][name] = log.since(sec[0])[0]
        sec[0] = log.snapshot()

    base = _peak_reset()
    out["rss_map_mb"] = base / 2**20

    # ingest: the first message, then the same cloud republished (cache kept)
    pred = LocalPredictor(cfg)
    t0, c0 = time.perf_counter(), time.thread_time()
    pred.set_map(pts)
    out["ingest_s"], out["ingest_cpu_s"] = time.perf_counter() - t0, time.thread_time() - c0
    out["cells_rect"] = int(pred.cloud.geometry.size)
    # per update along the drive
    wall, cpu, cold, cold_cpu, hits, misses, npts = [], [], [], [], [], [], []
    for _ in range(passes):
        pred.cache.clear()
        for i, (x, y, z) in enumerate(poses):
            h0, m0 = pred.cache.hits, pred.cache.misses
            t0, c0 = time.perf_counter(), time.thread_time()
            r = pred.predict(x, y, z)
            dt, dc = time.perf_counter() - t0, time.thread_time() - c0
            if i == 0:
                cold.append(dt)
                cold_cpu.append(dc)
                continue
            wall.append(dt)
            cpu.append(dc)
            hits.append(pred.cache.hits - h0)
            misses.append(pred.cache.misses - m0)
            npts.append(int(r.n_points.sum()))
    out["update"] = _stats(np.array(wall) * 1e3)
    out["update_cpu"] = _stats(np.array(cpu) * 1e3)
    # per pose, the best of the passes (the cost without the machine's noise), then over poses
    out["update_cpu_best"] = _stats(np.array(cpu).reshape(passes, -1).min(axis=0) * 1e3)
    out["update_cold"] = float(np.median(cold) * 1e3)
    out["update_cold_cpu"] = float(np.median(cold_cpu) * 1e3)
    out["misses_per_update"] = float(np.mean(misses))
    out["hits_per_update"] = float(np.mean(hits))
    out["window_points"] = float(np.mean(npts))
    # a new message with the same cloud: the cache survives, the first update after it is warm
    t0 = time.perf_counter()
    pred.set_map(pts)
    out["reingest_s"] = time.perf_counter() - t0
    h0, m0 = pred.cache.hits, pred.cache.misses
    t0 = time.perf_counter()
    pred.predict(*poses[-1])
    out["update_after_reingest_ms"] = (time.perf_counter() - t0) * 1e3
    out["misses_after_reingest"] = pred.cache.misses - m0
    del pred
    section("update")

    # whole-map pass from raw points (binning + fits + coarse fill); its own extra peak memory
    reps = 3
    base_whole = _peak_reset()
    tw, tc = [], []
    whole = None
    for _ in range(reps):
        whole = None  # the previous repetition's result is not part of this one's peak
        t0, c0 = time.perf_counter(), time.thread_time()
        whole = compute_roughness(pts, cfg, engine="batched")
        tw.append(time.perf_counter() - t0)
        tc.append(time.thread_time() - c0)
    out["whole_s"] = float(np.median(tw))
    out["whole_cpu_s"] = float(np.median(tc))
    # the same work as the plain loop: fine cells only, no coarse fill
    nofill = cfg.replace(grid={"fill_from_coarse": False})
    tw, tc = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.thread_time()
        compute_roughness(pts, nofill, engine="batched")
        tw.append(time.perf_counter() - t0)
        tc.append(time.thread_time() - c0)
    out["whole_nofill_s"] = float(np.median(tw))
    out["whole_nofill_cpu_s"] = float(np.median(tc))
    out["whole_peak_extra_mb"] = (_status("VmHWM") - base_whole) / 2**20
    # the same on every core numba may use (bit-identical results; the plain loop stays on one thread)
    par = nofill.replace(roughness={"threads": 0})
    compute_roughness(pts[: min(len(pts), 200_000)], par, engine="batched")  # compile the parallel kernel
    tw = []
    for _ in range(reps):
        t0 = time.perf_counter()
        compute_roughness(pts, par, engine="batched")
        tw.append(time.perf_counter() - t0)
    out["whole_nofill_par_s"] = float(np.median(tw))
    section("whole")
    out["whole_cells_ok"] = int(whole.stats["ok"])
    out["whole_cells_known"] = int(whole.stats["known"])

    # correction of the map's global grid and of a 100 m x 100 m map at 0.25 m
    rls = Rls(cfg.rls)
    rls.update(0.4, 0.3)
    for key, layer in (("correct_map", whole.v_pc.astype(np.float32)), ("correct_160k", _layer160k())):
        buf = np.empty_like(layer)
        ts, tr = [], []
        for _ in range(200 if quick else 1000):
            t0 = time.perf_counter()
            apply_correction(layer, rls.alpha, rls.beta, buf)
            ts.append(time.perf_counter() - t0)
        for _ in range(50 if quick else 200):
            t0 = time.perf_counter()
            rls.predict(layer)
            tr.append(time.perf_counter() - t0)
        out[key] = _stats(np.array(ts) * 1e3)
        out[key + "_rls_predict"] = _stats(np.array(tr) * 1e3)
        out[key + "_cells"] = int(layer.size)
        assert np.array_equal(buf, rls.predict(layer), equal_nan=True)
    section("correct")
    # the global grid for the correction suite below (float32 layers, a few MB)
    g_vpc, g_slope, g_index0 = (
        whole.v_pc.astype(np.float32),
        whole.slope_deg.astype(np.float32),
        whole.geometry.index0,
    )
    del whole
    out["peak_extra_mb"] = (_status("VmHWM") - base) / 2**20
    out["peak_rss_mb"] = _status("VmHWM") / 2**20

    # agreement with the Open3D engine on a block of cells along the drive
    res = cfg.grid.resolution
    kx, ky = int(np.floor(poses[0][0] / res)), int(np.floor(poses[0][1] / res))
    h = 12 if quick else 20
    block = GridGeometry.from_keys(kx - h, ky - h, kx + h, ky + h, res)
    a = compute_roughness(pts, cfg, geometry=block, engine="batched")
    b = compute_roughness(pts, cfg, geometry=block, engine="open3d")
    both = (a.status == 0) & (b.status == 0)
    rel = np.abs(a.rmse[both] - b.rmse[both]) / b.rmse[both]
    out["agree_median_rel"] = float(np.median(rel))
    out["agree_p90_rel"] = float(np.percentile(rel, 90))
    out["agree_cells"] = int(both.sum())
    section("agree")

    # the real per-update correction: the estimator's suite sequence along a longer drive
    out["suite"] = suite_drive(cfg, pts, path, g_vpc, g_slope, g_index0, quick)
    section("suite")
    out["compile_s"], out["compile_n"] = log.since(snap)
    out["compile_names"] = log.names[-10:] if out["compile_n"] else []
    return out


def suite_drive(cfg, pts, path, v_pc, slope_deg, index0, quick: bool) -> dict:
    """score -> observe -> (prediction) -> correct_map -> correct_region per update along the
    drive (``bench_correction.run_variants``), and the suite's correct_map on 160,000 cells."""
    import bench_correction as BC

    from roughsense.core.predictor import LocalPredictor

    warm, timed, reps = 100, (100 if quick else 200), (2 if quick else 3)
    poses = maps.path_poses(path, warm + timed, start=1.0)
    layers = BC.map_layers(v_pc, slope_deg, cfg, BC.heading_at(poses))
    pred = LocalPredictor(cfg)
    pred.set_map(pts)
    r = BC.run_variants(layers, index0, poses, pred, reps=reps, warm=warm)
    l160 = BC.layer160k_set(cfg, _layer160k())
    cm160 = BC.correct_map_times(l160, r.pop("suite"), r.pop("obs"), reps=100 if quick else 300)
    return {**r, "cells": int(v_pc.size), "correct_map_160k": cm160}


def _layer160k() -> np.ndarray:
    rng = np.random.default_rng(0)
    layer = rng.uniform(0, 1, (400, 400)).astype(np.float32)
    layer[rng.random(layer.shape) < 0.3] = np.nan
    return layer


def worker_open3d(name: str, n_poses: int, max_cells: int) -> dict:
    _single_thread()
    import baseline_open3d as B
    import open3d as o3d

    from roughsense.config import Config

    cfg = Config()
    pts, poses, _ = load_map(name, n_poses)
    o3d.utility.random.seed(0)
    B.window_update(pts[:20000], *poses[0], cfg)
    base = _peak_reset()
    out: dict = {"points": int(pts.shape[0])}
    t0 = time.perf_counter()
    B.bin_cells(pts, cfg.grid.resolution)
    out["ingest_s"] = time.perf_counter() - t0
    for tag, prob in (("default", B.O3D_DEFAULT_PROBABILITY), ("p1", 1.0)):
        wall, cpu = [], []
        for x, y, z in poses:
            t0, c0 = time.perf_counter(), time.thread_time()
            B.window_update(pts, x, y, z, cfg, prob)
            wall.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
        out[f"update_{tag}"] = _stats(np.array(wall) * 1e3)
        out[f"update_cpu_{tag}"] = _stats(np.array(cpu) * 1e3)
        # whole map: binning of all points, then the cells (a spread subset on big maps)
        t0, c0 = time.perf_counter(), time.thread_time()
        spts, keys, starts = B.bin_cells(pts, cfg.grid.resolution)
        t_bin, c_bin = time.perf_counter() - t0, time.thread_time() - c0
        ncell = starts.size - 1
        t0, c0 = time.perf_counter(), time.thread_time()
        _rm, _, used = B.fit_binned(o3d, spts, keys, starts, cfg, prob, max_cells=max_cells)
        t_fit, c_fit = time.perf_counter() - t0, time.thread_time() - c0
        frac = used / pts.shape[0]
        out[f"whole_s_{tag}"] = t_bin + t_fit / frac
        out[f"whole_cpu_s_{tag}"] = c_bin + c_fit / frac
        out[f"whole_subset_{tag}"] = [int(min(ncell, max_cells)), int(ncell), float(frac)]
        del spts
    out["peak_extra_mb"] = (_status("VmHWM") - base) / 2**20
    out["peak_rss_mb"] = _status("VmHWM") / 2**20
    return out


# ------------------------------------------------------------------------------------ driver
def _env() -> dict:
    return dict(
        os.environ,
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        ROUGHSENSE_PROGRESS="0",
    )


def _spawn(args: list[str]) -> dict:
    env = _env()
    # numba may start one thread per core (the worker calls numba.set_num_threads(1); only the
    # explicitly multi-threaded whole-map row uses more); everything else is single-threaded
    env.pop("NUMBA_NUM_THREADS", None)
    p = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--worker", *args],
        env=env,
        capture_output=True,
        text=True,
    )
    if p.returncode != 0:
        raise RuntimeError(f"benchmark worker {args} failed:\n{p.stderr[-3000:]}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def size_rows(name: str, o: dict, b: dict) -> list[dict]:
    n = o["points"]
    rows = []

    comp = o.get("compile", {})

    def add(metric, unit, ours, ref=None, better="lower", note="", section="update"):
        ratio = float("nan")
        if ref is not None and ours and np.isfinite(ref):
            ratio = ref / ours if better == "lower" else ours / ref
        c = sum(comp.values()) if section == "all" else comp.get(section, float("nan"))
        rows.append(
            {
                "size": name,
                "metric": metric,
                "unit": unit,
                "roughsense": ours,
                "open3d_loop": float("nan") if ref is None else ref,
                "x_faster": ratio,
                "compile_s": c,
                "note": note,
            }
        )

    u, uc = o["update"], o["update_cpu"]
    bd, bp = b["update_default"], b["update_p1"]
    note_u = (
        f"{u['n']} updates, window moving 1 cell each, cache warm; {o['misses_per_update']:.0f} cells "
        f"fitted per update, {o['window_points']:.0f} points in the window; open3d loop: adaptive "
        f"probability (p=1.0: {bp['median']:.1f} / p95 {bp['p95']:.1f} ms)"
    )
    add("update median (wall)", "ms", u["median"], bd["median"], note=note_u)
    add("update p95 (wall)", "ms", u["p95"], bd["p95"], note="preemption by other processes shows here")
    add("update median (CPU)", "ms", uc["median"], b["update_cpu_default"]["median"])
    add(
        "update p95 (CPU)",
        "ms",
        uc["p95"],
        b["update_cpu_default"]["p95"],
        note="prediction alone; the 2 ms target at 4M is for prediction + correction (rows below, target rows)",
    )
    ub = o["update_cpu_best"]
    add(
        "update p95 (CPU, best of passes)",
        "ms",
        ub["p95"],
        b["update_cpu_default"]["p95"],
        note=f"per pose the fastest of the passes, then p95 over poses (median {ub['median']:.3f} ms): "
        "the cost with the machine's noise taken out, for comparing sizes",
    )
    add(
        "update cold (first)",
        "ms",
        o["update_cold"],
        bd["median"],
        note="empty cache: every window cell fitted",
    )
    add(
        "ingest (set_map)",
        "Mpts/s",
        n / o["ingest_s"] / 1e6,
        n / b["ingest_s"] / 1e6,
        better="higher",
        note="ours: compiled binning + per-cell signatures; loop: numpy floor/argsort/unique binning "
        "(the plain loop needs no ingest: it rescans the cloud every update)",
    )
    add(
        "re-ingest same cloud + 1st update",
        "ms",
        o["reingest_s"] * 1e3 + o["update_after_reingest_ms"],
        note=f"cache kept: {o['misses_after_reingest']} cells refitted",
    )
    sd, s1 = b["whole_subset_default"], b["whole_subset_p1"]
    ext = f" (open3d: {sd[0]} of {sd[1]} cells, extrapolated per point)" if sd[0] < sd[1] else ""
    add(
        "whole map vs adaptive o3d",
        "Mpts/s",
        n / o["whole_nofill_s"] / 1e6,
        n / b["whole_s_default"] / 1e6,
        better="higher",
        note=f"from raw points, per-cell RMSE of the {o['whole_cells_ok']} cells with >= "
        f"min_points (the loop's work: no coarse fill){ext}",
        section="whole",
    )
    add(
        "whole map vs o3d p=1.0",
        "Mpts/s",
        n / o["whole_nofill_s"] / 1e6,
        n / b["whole_s_p1"] / 1e6,
        better="higher",
        note="same number of RANSAC hypotheses (100) per cell" + (ext if s1[0] < s1[1] else ""),
        section="whole",
    )
    add(
        "whole map (CPU) vs adaptive o3d",
        "Mpts/s",
        n / o["whole_nofill_cpu_s"] / 1e6,
        n / b["whole_cpu_s_default"] / 1e6,
        better="higher",
        note="thread CPU time (leaves out preemption)",
        section="whole",
    )
    add(
        "whole map (CPU) vs o3d p=1.0",
        "Mpts/s",
        n / o["whole_nofill_cpu_s"] / 1e6,
        n / b["whole_cpu_s_p1"] / 1e6,
        better="higher",
        note="thread CPU time, same number of hypotheses",
        section="whole",
    )
    import numba

    add(
        f"whole map, {numba.config.NUMBA_NUM_THREADS} threads, vs o3d p=1.0",
        "Mpts/s",
        n / o["whole_nofill_par_s"] / 1e6,
        n / b["whole_s_p1"] / 1e6,
        better="higher",
        note="roughness.threads = 0 (every core; bit-identical maps) against the single-threaded loop",
        section="whole",
    )
    add(
        "whole map with coarse fill",
        "Mpts/s",
        n / o["whole_s"] / 1e6,
        note=f"the default map: {o['whole_cells_known']} cells known (CPU: {n / o['whole_cpu_s'] / 1e6:.2f} Mpts/s)",
        section="whole",
    )
    c = o["correct_map"]
    add(
        "correct global map (paper's line only)",
        "ms",
        c["median"],
        o["correct_map_rls_predict"]["median"],
        note=f"{o['correct_map_cells']} cells, apply_correction (p95 {c['p95']:.3f} ms): the paper's "
        "2-parameter correction alone, not what the estimator runs now (the suite: rows below); "
        "reference column: Rls.predict (allocating)",
        section="correct",
    )
    su = o["suite"]
    for label, v in su["variants"].items():
        t, tw, corr = v["total_cpu"], v["total_wall"], v["correction_cpu"]
        add(
            f"prediction + correction p95 (CPU), {label}",
            "ms",
            t["p95"],
            note=f"per update: LocalPredictor.predict + the suite's score, observe, correct_map "
            f"({su['cells']} cells), correct_region; p50 {t['median']:.3f} ms, wall p95 {tw['p95']:.3f} ms, "
            f"correction alone p95 {corr['p95']:.3f} ms; p95 of each drive "
            f"{' / '.join(f'{x:.2f}' for x in t['p95_reps'])} ms ({su['reps']} drives x {su['timed']} "
            f"updates after {su['warm']} warm-up); far band publishes {v['far_model']}",
            section="suite",
        )
    add(
        "peak memory (extra)",
        "MB",
        o["peak_extra_mb"],
        b["peak_extra_mb"],
        note=f"above the loaded map ({o['rss_map_mb']:.0f} MB RSS), the whole worker (ingest, re-ingest, "
        f"updates, whole-map passes, correction); peak RSS ours {o['peak_rss_mb']:.0f} MB, "
        f"loop {b['peak_rss_mb']:.0f} MB",
        section="all",
    )
    add(
        "peak memory (extra), whole-map pass",
        "MB",
        o["whole_peak_extra_mb"],
        note="compute_roughness from raw points (binned copy, cell ranges, fits, coarse fill)"
        + ("; " + _verdict(o["whole_peak_extra_mb"], 500.0, " MB") if name == "16M" else ""),
        section="whole",
    )
    add(
        "agreement with open3d engine",
        "median rel. RMSE diff",
        o["agree_median_rel"],
        note=f"{o['agree_cells']} cells around the drive (target <= 0.05); p90 {o['agree_p90_rel']:.3f}",
        section="agree",
    )
    return rows


CORRECTION_BLOCKS = (
    ("score", "score (self-check)"),
    ("observe", "observe (features + every model learns)"),
    ("correct_map", "correct_map (whole global map)"),
    ("correct_region", "correct_region (log_radius cells, incl. kriging)"),
    ("correction", "correction = the four above"),
    ("prediction", "prediction (LocalPredictor.predict)"),
    ("total", "prediction + correction"),
)


def correction_rows(name: str, o: dict) -> list[dict]:
    """The per-block table of the suite's drive at one size: per variant and block, p50 / p95 of
    wall and thread CPU time [ms] (median over the drives of each drive's percentile)."""
    import bench_correction as BC

    su = o["suite"]
    what = {label: w for label, w, _ in BC.VARIANTS}
    rows = []
    for label, v in su["variants"].items():
        for key, block in CORRECTION_BLOCKS:
            w, c = v[f"{key}_wall"], v[f"{key}_cpu"]
            note = ""
            if key == "total":
                if name == "4M":
                    note = _verdict(c["p95"], 2.0, " ms (CPU p95)") + "; "
                    note += _verdict(w["p95"], 2.0, " ms (wall p95)")
                else:
                    note = "for reference (the 2 ms target is set at 4M)"
                note += f"; {what[label]}; models {', '.join(v['models'])}"
            rows.append(
                {
                    "size": name,
                    "variant": label,
                    "block": block,
                    "cells": su["cells"],
                    "wall_p50": w["median"],
                    "wall_p95": w["p95"],
                    "cpu_p50": c["median"],
                    "cpu_p95": c["p95"],
                    "updates": f"{su['reps']} x {su['timed']}",
                    "note": note,
                }
            )
    return rows


def _verdict(value: float, limit: float, unit: str = "", better: str = "lower") -> str:
    if value is None or not np.isfinite(value):
        return f"target {'<=' if better == 'lower' else '>='} {limit:g}{unit}: not measured"
    ok = value <= limit if better == "lower" else value >= limit
    return f"target {'<=' if better == 'lower' else '>='} {limit:g}{unit}: {'met' if ok else 'NOT met'}"


def _suite_source(outs: dict) -> tuple[str, dict] | None:
    """The worker whose suite drive feeds the 160k-cell rows: 4M if run, else the largest."""
    if not outs:
        return None
    name = "4M" if "4M" in outs else max(outs, key=lambda k: maps.SIZES[k])
    return name, outs[name]


def target_rows(rows: list[dict], outs: dict | None = None) -> list[dict]:
    """The issue's targets, computed from the rows of this run."""
    get = {(r["size"], r["metric"]): r for r in rows}
    out = []

    def add(metric, value, note):
        out.append(
            {
                "size": "target",
                "metric": metric,
                "unit": "-",
                "roughsense": value,
                "open3d_loop": float("nan"),
                "x_faster": float("nan"),
                "note": note,
            }
        )

    for key in ("update p95 (CPU)", "update p95 (CPU, best of passes)", "update p95 (wall)"):
        a, b = get.get(("16M", key)), get.get(("1M", key))
        if a and b:
            v = a["roughsense"] / b["roughsense"]
            add(f"{key}: 16M / 1M", v, _verdict(v, 1.3))
    r = get.get(("4M", "update p95 (CPU)"))
    if r:
        w = get[("4M", "update p95 (wall)")]["roughsense"]
        add(
            "prediction alone: update p95 (CPU) at 4M [ms]",
            r["roughsense"],
            f"prediction only (wall {w:.3f} ms); the 2 ms target is for prediction + correction: rows below",
        )
    outs = outs or {}
    if "4M" in outs:
        su = outs["4M"]["suite"]
        for label, v in su["variants"].items():
            c, w = v["total_cpu"], v["total_wall"]
            add(
                f"prediction + correction p95 (CPU) at 4M, {label} [ms]",
                c["p95"],
                f"{_verdict(c['p95'], 2.0, ' ms')} (wall p95 {w['p95']:.3f} ms: "
                f"{_verdict(w['p95'], 2.0, ' ms').split(': ')[1]}); correction alone p95 "
                f"{v['correction_cpu']['p95']:.3f} ms (CPU); {su['cells']} cells in the global map",
            )
    src = _suite_source(outs)
    if src:
        name, o = src
        cm = o["suite"]["correct_map_160k"]
        d = cm["self-check"]
        real = o["suite"]["variants"]["roughsense"]["correct_map_cpu"]
        add(
            "suite correct_map, 160,000 cells (CPU median) [ms]",
            d["cpu_median"],
            f"{_verdict(d['cpu_median'], 1.0, ' ms')} (CPU p95 {d['cpu_p95']:.3f} ms: "
            f"{_verdict(d['cpu_p95'], 1.0, ' ms').split(': ')[1]}; wall p50 {d['median']:.3f} / p95 "
            f"{d['p95']:.3f} ms); CorrectionSuite.correct_map after the "
            f"{name} drive, far band publishes {d['model']}; layer _layer160k: 30 % NaN scattered cell "
            f"by cell (the masked copies of correct_map are slow on such a mask); on the {name} map's own "
            f"{o['suite']['cells']}-cell grid the block takes p50 {real['median']:.3f} / p95 "
            f"{real['p95']:.3f} ms (CPU, correction table)",
        )
        worst = max((k for k in cm if k != "self-check"), key=lambda k: cm[k]["cpu_median"])
        add(
            "suite correct_map, 160,000 cells, slowest published model (CPU median) [ms]",
            cm[worst]["cpu_median"],
            f"{_verdict(cm[worst]['cpu_median'], 1.0, ' ms')}; correction.model: {worst} "
            f"(CPU p95 {cm[worst]['cpu_p95']:.3f} ms)",
        )
    for size in ("4M", "16M"):
        for key, what in (("whole map vs o3d p=1.0", "wall"), ("whole map (CPU) vs o3d p=1.0", "CPU")):
            r = get.get((size, key))
            if r:
                add(
                    f"whole-map kernel single-threaded at {size} ({what}) [Mpts/s]",
                    r["roughsense"],
                    f"{_verdict(r['roughsense'], 15.0, ' Mpts/s', better='higher')}; binning + fits of every "
                    "cell from raw points (no coarse fill), median of 3; bit-identical to the kernels before "
                    "issue 15 (tests/core/test_kernels.py)",
                )
    for key in (
        "whole map vs o3d p=1.0",
        "whole map (CPU) vs o3d p=1.0",
        "whole map vs adaptive o3d",
        "whole map (CPU) vs adaptive o3d",
    ):
        v = [r["x_faster"] for r in rows if r["metric"] == key]
        if v:
            m = float(np.median(v))
            add(
                f"{key}: x faster (median over sizes)",
                m,
                _verdict(m, 10.0, better="higher") + " (same number of hypotheses)"
                if "p=1.0" in key
                else "for reference: the target >= 10 is against o3d p=1.0 (same hypotheses)",
            )
    return out


def extra_rows(quick: bool, o_first: dict | None, outs: dict | None = None) -> list[dict]:
    rows = []
    if o_first is not None:
        c = o_first["correct_160k"]
        rows.append(
            {
                "size": "-",
                "metric": "correct 160,000 cells, paper's line only",
                "unit": "ms",
                "roughsense": c["median"],
                "open3d_loop": o_first["correct_160k_rls_predict"]["median"],
                "x_faster": o_first["correct_160k_rls_predict"]["median"] / c["median"],
                "note": f"apply_correction (the paper's reference), p95 {c['p95']:.3f} ms; reference "
                "column: Rls.predict; the suite's correct_map: rows below",
            }
        )
    src = _suite_source(outs or {})
    if src:
        name, o = src
        for case, v in o["suite"]["correct_map_160k"].items():
            how = (
                f"as after the {name} drive (self-check)"
                if case == "self-check"
                else f"correction.model: {case}, models trained on the {name} drive's observations"
            )
            rows.append(
                {
                    "size": "-",
                    "metric": f"suite correct_map 160k cells, {'self-check: ' if case == 'self-check' else 'model: '}"
                    f"{v['model']}",
                    "unit": "ms",
                    "roughsense": v["cpu_median"],
                    "open3d_loop": float("nan"),
                    "x_faster": float("nan"),
                    "note": f"{how}; CPU median (p95 {v['cpu_p95']:.3f} ms; wall p50 {v['median']:.3f} / p95 "
                    f"{v['p95']:.3f} ms); {_verdict(v['cpu_median'], 1.0, ' ms')}",
                }
            )
    try:
        import bench_imu

        for r in bench_imu.run(quick):
            rows.append(
                {
                    "size": "-",
                    "metric": f"IMU: {r['case']}",
                    "unit": "us/sample",
                    "roughsense": r["us_per_sample"],
                    "open3d_loop": float("nan"),
                    "x_faster": float("nan"),
                    "note": f"{r['x_realtime']}x real time at 200 Hz; {r['note']}".strip("; "),
                }
            )
    except Exception as e:  # the IMU benchmark belongs to another module: report, do not fail
        rows.append(
            {
                "size": "-",
                "metric": "IMU scoring",
                "unit": "-",
                "roughsense": float("nan"),
                "open3d_loop": float("nan"),
                "x_faster": float("nan"),
                "note": f"bench_imu failed: {e}",
            }
        )
    try:
        import bench_rls

        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            bench_rls.main(20_000 if quick else 100_000)
        txt = buf.getvalue()
        ours = float(re.search(r"roughsense\.core\.rls.*?:\s*([\d.]+) us/update", txt).group(1))
        ref = float(re.search(r"numpy 2x2 reference\):\s*([\d.]+) us/update", txt).group(1))
        rows.append(
            {
                "size": "-",
                "metric": "RLS update",
                "unit": "us",
                "roughsense": ours,
                "open3d_loop": ref,
                "x_faster": ref / ours,
                "note": "reference column: plain numpy 2x2 implementation",
            }
        )
    except Exception as e:
        rows.append(
            {
                "size": "-",
                "metric": "RLS update",
                "unit": "-",
                "roughsense": float("nan"),
                "open3d_loop": float("nan"),
                "x_faster": float("nan"),
                "note": f"bench_rls failed: {e}",
            }
        )
    return rows


def _fmt(v) -> str:
    if isinstance(v, str):
        return v
    if v is None or not np.isfinite(v):
        return "-"
    a = abs(v)
    return f"{v:.3g}" if a < 100 else f"{v:.0f}"


CORRECTION_COLUMNS = [
    "size",
    "variant",
    "block",
    "cells",
    "wall_p50",
    "wall_p95",
    "cpu_p50",
    "cpu_p95",
    "updates",
    "note",
]


def write_tables(rows: list[dict], header: str, corr: list[dict] | None = None) -> tuple[Path, Path]:
    import pandas as pd

    from roughsense.io.atomic import atomic_write_text

    df = pd.DataFrame(
        rows, columns=["size", "metric", "unit", "roughsense", "open3d_loop", "x_faster", "compile_s", "note"]
    )
    csv = atomic_write_text(
        RESULTS / "bench.csv", "".join(f"# {h}\n" for h in header.splitlines()) + df.to_csv(index=False)
    )
    lines = [f"> {h}  " for h in header.splitlines()] + [""]
    lines.append("| size | metric | unit | roughsense | plain Open3D loop | x faster | compile [s] | note |")
    lines.append("|---|---|---|---:|---:|---:|---:|---|")
    for r in rows:
        lines.append(
            f"| {r['size']} | {r['metric']} | {r['unit']} | {_fmt(r['roughsense'])} | "
            f"{_fmt(r['open3d_loop'])} | {_fmt(r['x_faster'])} | {_fmt_compile(r.get('compile_s'))} | {r['note']} |"
        )
    if corr:
        dc = pd.DataFrame(corr, columns=CORRECTION_COLUMNS)
        atomic_write_text(
            RESULTS / "correction.csv",
            "".join(f"# {h}\n" for h in header.splitlines()) + dc.to_csv(index=False),
        )
        lines += [
            "",
            "Per-update correction blocks (the estimator's CorrectionSuite sequence along the drive; "
            "p50 / p95 per drive, median over the drives) [ms]:",
            "",
            "| size | variant | block | cells | wall p50 | wall p95 | CPU p50 | CPU p95 | drives x updates | note |",
            "|---|---|---|---:|---:|---:|---:|---:|---|---|",
        ]
        for r in corr:
            lines.append(
                f"| {r['size']} | {r['variant']} | {r['block']} | {r['cells']} | {r['wall_p50']:.3f} | "
                f"{r['wall_p95']:.3f} | {r['cpu_p50']:.3f} | {r['cpu_p95']:.3f} | {r['updates']} | {r['note']} |"
            )
    md = atomic_write_text(RESULTS / "bench.md", "\n".join(lines) + "\n")
    return csv, md


def print_correction_table(corr: list[dict]) -> None:
    print(
        f"\n{'size':6s} {'variant':12s} {'correction block':50s} {'wall p50':>9s} {'wall p95':>9s} "
        f"{'CPU p50':>9s} {'CPU p95':>9s}  [ms]"
    )
    for r in corr:
        print(
            f"{r['size']:6s} {r['variant'][:12]:12s} {r['block'][:50]:50s} {r['wall_p50']:9.3f} "
            f"{r['wall_p95']:9.3f} {r['cpu_p50']:9.3f} {r['cpu_p95']:9.3f}"
        )


def _fmt_compile(v) -> str:
    """The compile column: seconds numba spent compiling inside the row's timed section ("0" when
    none, "-" where not measured, e.g. the Open3D-only rows)."""
    if v is None or not np.isfinite(v):
        return "-"
    return "0" if v == 0 else f"{v:.2f}"


def print_table(rows: list[dict]) -> None:
    print(
        f"{'size':6s} {'metric':42s} {'unit':12s} {'roughsense':>11s} {'o3d loop':>10s} {'x faster':>9s} "
        f"{'compile s':>9s}"
    )
    for r in rows:
        print(
            f"{r['size']:6s} {r['metric'][:42]:42s} {r['unit'][:12]:12s} {_fmt(r['roughsense']):>11s} "
            f"{_fmt(r['open3d_loop']):>10s} {_fmt(r['x_faster']):>9s} {_fmt_compile(r.get('compile_s')):>9s}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="short version: 0.25M-4M, 30 poses, two passes, small Open3D subsets",
    )
    ap.add_argument("--sizes", default=None, help=f"comma-separated map sizes among {', '.join(maps.SIZES)}")
    ap.add_argument(
        "--poses", type=int, default=None, help="poses along the drive (>= 30; default 40, quick 30)"
    )
    ap.add_argument(
        "--no-process",
        action="store_true",
        help="leave out the whole-process section (benchmarks/bench_process.py: map, run, help, first run)",
    )
    ap.add_argument(
        "--previous",
        default=None,
        help="git revision of the previous release for the whole-process rows (default: bench_process.PREVIOUS)",
    )
    ap.add_argument("--worker", nargs="+", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        kind, name, n_poses, extra, quick = args.worker
        if kind == "ours":
            res = worker_ours(name, int(n_poses), int(extra), quick == "1")
        else:
            res = worker_open3d(name, int(n_poses), int(extra))
        print(json.dumps(res))
        return 0
    sizes = (
        args.sizes.split(",") if args.sizes else (["0.25M", "1M", "4M"] if args.quick else list(maps.SIZES))
    )
    bad = [s for s in sizes if s not in maps.SIZES]
    if bad:
        ap.error(f"unknown size(s) {', '.join(bad)}: expected some of {', '.join(maps.SIZES)}")
    n_poses = args.poses or (30 if args.quick else 40)
    passes = 2 if args.quick else 5
    max_cells = 3000 if args.quick else 20000
    q = "1" if args.quick else "0"
    t_start = time.perf_counter()
    load0 = os.getloadavg()
    # compile every kernel ahead (a no-op when numba's cache has them): no compilation in the tables
    subprocess.run([sys.executable, "-m", "roughsense", "warmup", "--quiet"], check=True, env=_env())
    rows, first, outs, corr = [], None, {}, []
    for name in sizes:
        print(f"[{time.perf_counter() - t_start:6.0f} s] {name}: roughsense ...", file=sys.stderr, flush=True)
        o = _spawn(["ours", name, str(n_poses), str(passes), q])
        print(
            f"[{time.perf_counter() - t_start:6.0f} s] {name}: open3d loop ...", file=sys.stderr, flush=True
        )
        b = _spawn(["open3d", name, str(n_poses), str(max_cells), q])
        first = first or o
        outs[name] = o
        rows += size_rows(name, o, b)
        corr += correction_rows(name, o)
    rows += target_rows(rows, outs)
    rows += extra_rows(args.quick, first, outs)
    if not args.no_process:
        import bench_process

        print(f"[{time.perf_counter() - t_start:6.0f} s] whole processes ...", file=sys.stderr, flush=True)
        prev = bench_process.PREVIOUS if args.previous is None else (args.previous or None)
        rows += bench_process.run(args.quick, prev)
    compiled = {k: (o["compile_s"], o["compile_n"]) for k, o in outs.items() if o.get("compile_n")}
    compile_note = (
        "numba compilation inside the timed sections: none (kernels compiled ahead by roughsense warmup)"
        if not compiled
        else "numba compilation inside the timed sections: "
        + ", ".join(f"{k}: {n} kernel(s), {t:.1f} s" for k, (t, n) in compiled.items())
        + " (those rows include it)"
    )
    header = (
        f"roughsense benchmarks ({'quick' if args.quick else 'full'}), {time.strftime('%Y-%m-%d %H:%M')}, "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, python "
        f"{sys.version.split()[0]}, single-threaded; load average (1, 5, 15 min) at the start "
        f"{', '.join(f'{v:.1f}' for v in load0)}, at the end {', '.join(f'{v:.1f}' for v in os.getloadavg())}\n"
        "times: medians (p95 where said); 'x faster' = open3d loop / roughsense (times) or "
        "roughsense / open3d loop (throughputs), measured in this run; rows of size 'process': whole "
        "processes (bench_process.py), reference column = the plain Open3D script or Open3D's reader\n"
        + compile_note
    )
    print_table(rows)
    print_correction_table(corr)
    csv, md = write_tables(rows, header, corr)
    print(f"wrote {csv} and {md} in {time.perf_counter() - t_start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
