"""Cost of scoring IMU data (V_imu): one hour of 200 Hz data, batch and streaming.

    .venv/bin/python benchmarks/bench_imu.py [--quick]

Rows: batch ``score_imu`` over the whole log; streaming ``ImuScorer.push`` in chunks of 20 and of 1
sample, and ``ImuScorer.push_one`` (the per-message path of the estimator); a reference streaming
loop built from scipy calls (``sosfilt`` with kept ``zi`` per sample + ``numpy.std`` of the window),
timed on a shorter stretch; and ``observe_cell`` on one cell's samples (the paper's "vibration
observation" block: 1 µs on a Jetson Orin core). Every streaming row is checked against batch.
Results: printed table and ``benchmarks/results/imu.csv``. ``run(quick)`` returns the rows.
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np

from roughsense.config import ImuConfig
from roughsense.core.vibration import (
    ImuScorer,
    demo_imu,
    design_filter,
    observe_cell,
    score_imu,
    steady_state,
)
from roughsense.io.atomic import atomic_write_text

RESULTS = Path(__file__).resolve().parent / "results" / "imu.csv"
FS = 200.0


def _scipy_reference(t, acc, speed, cfg, n):
    """Per-sample streaming with plain scipy/numpy calls (what a straightforward port does)."""
    from scipy import signal

    sos = design_filter(cfg)
    zi = [steady_state(sos) * acc[0, a] for a in range(3)]
    win = np.zeros(cfg.window)
    out = np.empty(n)
    for i in range(n):
        y = np.empty(3)
        for a in range(3):
            r, zi[a] = signal.sosfilt(sos, acc[i : i + 1, a], zi=zi[a])
            y[a] = r[0]
        win = np.roll(win, -1)
        win[-1] = np.linalg.norm(y) / max(abs(speed[i]), cfg.speed_eps)
        out[i] = win.std() if i >= cfg.window - 1 else np.nan
    return out


def _row(name, n, seconds, err=float("nan"), note=""):
    us = seconds / n * 1e6
    return {
        "case": name,
        "samples": n,
        "seconds": round(seconds, 6),
        "us_per_sample": round(us, 4),
        "x_realtime": round((n / FS) / seconds, 1),
        "max_abs_diff_vs_batch": err,
        "note": note,
    }


def run(quick: bool = False) -> list[dict]:
    cfg = ImuConfig()
    dur = 60.0 if quick else 3600.0
    t, acc = demo_imu(dur, FS, terrain_amp=0.8, seed=0)
    rng = np.random.default_rng(0)
    speed = np.clip(0.3 + 0.05 * rng.normal(size=t.size).cumsum() / np.sqrt(t.size), 0.0, None)
    n = t.size
    # warm up the compiled kernels (cached on disk after the first run)
    w = ImuScorer(cfg)
    w.push(t[:5], acc[:5], speed[:5])
    w.push_one(t[5], *acc[5], speed[5])

    rows = []
    t0 = time.perf_counter()
    batch = score_imu(t, acc, speed, cfg)
    rows.append(_row("batch score_imu", n, time.perf_counter() - t0))
    ref = np.column_stack([batch.norm_filtered, batch.v_imu_raw])

    def diff(got):
        return float(np.nanmax(np.abs(got - ref[: got.shape[0]])))

    for chunk in (20, 1):
        sc = ImuScorer(cfg)
        got = np.empty((n, 2))
        t0 = time.perf_counter()
        for i in range(0, n, chunk):
            p = sc.push(t[i : i + chunk], acc[i : i + chunk], speed[i : i + chunk])
            got[i : i + chunk, 0] = p.norm_filtered
            got[i : i + chunk, 1] = p.v_imu_raw
        sec = time.perf_counter() - t0
        rows.append(_row(f"streaming push, chunks of {chunk}", n, sec, diff(got), "returns ImuScores arrays"))

    sc = ImuScorer(cfg)
    tl, al, sl = t.tolist(), acc.tolist(), speed.tolist()
    res = np.empty((n, 2))
    t0 = time.perf_counter()
    for i in range(n):
        a = al[i]
        r = sc.push_one(tl[i], a[0], a[1], a[2], sl[i])
        res[i, 0] = r[1]
        res[i, 1] = r[3]
    rows.append(
        _row(
            "streaming push_one (1 sample)",
            n,
            time.perf_counter() - t0,
            diff(res),
            "tuple of floats, no arrays",
        )
    )

    m = min(n, 4000 if quick else 20000)
    t0 = time.perf_counter()
    out = _scipy_reference(t, acc, speed, cfg, m)
    sec = time.perf_counter() - t0
    rows.append(
        _row(
            "reference: scipy sosfilt + np.std per sample",
            m,
            sec,
            float(np.nanmax(np.abs(out - batch.v_imu_raw[:m]))),
            f"first {m} samples only",
        )
    )

    cell = slice(1000, 1000 + 170)  # a 0.25 m cell at 0.3 m/s: ~170 samples at 200 Hz
    reps = 20000
    t0 = time.perf_counter()
    for _ in range(reps):
        observe_cell(batch.v_imu_raw[cell], speed[cell], cfg, 20, 0.02)
    sec = time.perf_counter() - t0
    rows.append(
        {
            "case": "observe_cell (170 samples)",
            "samples": 170,
            "seconds": round(sec / reps, 9),
            "us_per_sample": round(sec / reps / 170 * 1e6, 4),
            "x_realtime": float("nan"),
            "max_abs_diff_vs_batch": float("nan"),
            "note": f"{sec / reps * 1e6:.1f} us per cell",
        }
    )
    return rows


def write_csv(rows: list[dict], path: Path = RESULTS) -> Path:
    import pandas as pd

    df = pd.DataFrame(rows)
    head = (
        f"# roughsense bench_imu on {platform.processor() or platform.machine()}, python "
        f"{sys.version.split()[0]}, {FS:g} Hz IMU\n"
    )
    return atomic_write_text(path, head + df.to_csv(index=False))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one minute of data instead of one hour")
    args = ap.parse_args(argv)
    rows = run(args.quick)
    print(
        f"{'case':48s} {'samples':>9s} {'seconds':>10s} {'us/sample':>10s} {'x realtime':>11s} {'diff vs batch':>13s}"
    )
    for r in rows:
        print(
            f"{r['case']:48s} {r['samples']:9d} {r['seconds']:10.4f} {r['us_per_sample']:10.3f} "
            f"{r['x_realtime']:11.0f} {r['max_abs_diff_vs_batch']:13.2e}  {r['note']}"
        )
    print("paper, vibration observation block (C++, Jetson Orin core): 1 +- 0.32 us")
    print(f"wrote {write_csv(rows)}")


if __name__ == "__main__":
    main()
