"""Issue 14 item 2 measured: peak memory of ``roughsense map`` (end to end: read, fit, the tiles
folder / npz, PNG, PLY) on a 20k-point map alone and with one far point at 1 km, 3 km and 100 km
(diagonal), a bit-flipped 1e30 coordinate, 2,000 points scattered over 10 km x 10 km, and a
300k-point traverse (a 5 m strip along a 1.2 km diagonal, whose rectangle the dense path used to
accept: 11.6M cells).

    .venv/bin/python benchmarks/bench_sparse.py              # 3 runs a case (~2 min)
    .venv/bin/python benchmarks/bench_sparse.py --runs 5
    .venv/bin/python benchmarks/bench_sparse.py --dense      # also the dense path on the strip (~3 GB)

Each run is its own subprocess (``ru_maxrss`` of that process: peaks do not mix); the table gives
the median over the runs, the ratio to the 20k-point map's median measured in the same
invocation, the cells of the bounding rectangle, what the dense whole-map path would take there
(``BYTES_PER_CELL`` a cell: the estimate the refusal used to print; not run, it is GBs), the
blocks and the cells the block-sparse map stores. Results: printed and
``benchmarks/results/sparse.md``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"


def base_map() -> np.ndarray:
    """20,480 points over 8 m x 8 m (20 a 0.25 m cell, 2 cm noise), seeded."""
    rng = np.random.default_rng(3)
    n = 20 * 32 * 32
    return np.c_[rng.uniform(0.0, 8.0, (n, 2)), rng.normal(0.0, 0.02, n)]


def cases() -> dict[str, np.ndarray]:
    b = base_map()
    rng = np.random.default_rng(5)
    scattered = np.c_[rng.uniform(-5000.0, 5000.0, (2000, 2)), rng.normal(0.0, 0.1, 2000)]
    return {
        "20k map": b,
        "+ 1 point at 1 km": np.vstack([b, [[1000.0, 1000.0, 0.0]]]),
        "+ 1 point at 3 km": np.vstack([b, [[3000.0, 3000.0, 0.0]]]),
        "+ 1 point at 100 km": np.vstack([b, [[1e5, 1e5, 0.0]]]),
        "+ 1 point at 1e30 m (bit flip)": np.vstack([b, [[1e30, 2.0, 0.0]]]),
        "+ 2000 points over 10 km": np.vstack([b, scattered]),
        "300k-point strip, 1.2 km diagonal": strip(),
    }


def strip() -> np.ndarray:
    """300,000 points on a 5 m wide strip along the diagonal of a 850 m x 850 m square (20 a m^2)."""
    rng = np.random.default_rng(11)
    n = 300_000
    t = rng.uniform(0.0, 1200.0, n)
    w = rng.uniform(-2.5, 2.5, n)
    u = np.array([1.0, 1.0]) / np.sqrt(2.0)
    xy = t[:, None] * u + w[:, None] * np.array([-u[1], u[0]])
    return np.c_[xy, 0.05 * np.sin(t / 7.0) + rng.normal(0.0, 0.02, n)]


DENSE_CHILD = """
import json, resource, sys, warnings
warnings.simplefilter("ignore")
from roughsense.core.roughness import compute_roughness
from roughsense.io.clouds import read_cloud
r = compute_roughness(read_cloud(sys.argv[1]).points)
print(json.dumps({"peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "cells": r.geometry.size}))
"""

CHILD = """
import json, resource, sys, warnings
warnings.simplefilter("ignore")
from roughsense.cli import main
code = main(["-q", "map", sys.argv[1], "-o", sys.argv[2]])
print(json.dumps({"code": code, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run_once(ply: Path, out: Path) -> dict:
    p = subprocess.run([sys.executable, "-c", CHILD, str(ply), str(out)], capture_output=True, text=True)
    if p.returncode:
        raise SystemExit(f"map {ply} failed:\n{p.stderr}")
    return json.loads(p.stdout.strip().splitlines()[-1])


def describe(pts: np.ndarray, out: Path) -> dict:
    from roughsense.core.cells import BYTES_PER_CELL, implausible
    from roughsense.core.grid import GridGeometry

    ok = pts[~implausible(pts)]
    g = GridGeometry.from_points(ok, 0.25)
    d = {"rect_cells": g.size, "dense_gb": g.size * BYTES_PER_CELL / 1e9, "blocks": "-", "stored": g.size}
    tiles = next(out.glob("*_costmap.tiles"), None)
    if tiles is not None:
        made = json.loads((tiles / "index.json").read_text())["made"]
        d.update(blocks=made["blocks"], stored=made["stored_cells"])
    return d


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--dense", action="store_true", help="also the dense whole-map path on the strip (~3 GB)")
    args = ap.parse_args()
    from roughsense.io.clouds import write_cloud

    rows = []
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        files = {name: write_cloud(d / f"c{i}.ply", pts) for i, (name, pts) in enumerate(cases().items())}
        run_once(files["20k map"], d / "warm")  # numba cache and imports warm
        peaks: dict[str, list[float]] = {name: [] for name in files}
        for _ in range(args.runs):  # interleaved: a load change hits every case alike
            for name, f in files.items():
                r = run_once(f, d / f"out_{name}")
                peaks[name].append(r["peak_mb"])
        dense = None
        if args.dense:
            p = subprocess.run(
                [sys.executable, "-c", DENSE_CHILD, str(files["300k-point strip, 1.2 km diagonal"])],
                capture_output=True,
                text=True,
            )
            dense = (
                json.loads(p.stdout.strip().splitlines()[-1])
                if p.returncode == 0
                else {"error": p.stderr[-300:]}
            )
        for name, pts in cases().items():
            rows.append(
                {"case": name, "peak_mb": statistics.median(peaks[name]), **describe(pts, d / f"out_{name}")}
            )
    base = rows[0]["peak_mb"]
    head = "| case | peak RSS [MB] (median) | x 20k map | rectangle cells | dense path would take | blocks | cells stored |"
    lines = [head, "|" + "---|" * 7]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['peak_mb']:.0f} | {r['peak_mb'] / base:.2f} | {float(r['rect_cells']):.3g} | "
            f"{r['dense_gb']:.3g} GB | {r['blocks']} | {r['stored']} |"
        )
    if dense is not None:
        lines += [
            "",
            f"Dense whole-map path (compute_roughness, one grid over the rectangle) on the strip: {dense}",
        ]
    text = "\n".join(lines)
    print(text)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "sparse.md").write_text(
        f"# roughsense map with far points (issue 14 item 2)\n\n`python benchmarks/bench_sparse.py --runs {args.runs}`: "
        "peak RSS of `roughsense map` end to end (median of the runs, each in its own process).\n\n"
        + text
        + "\n"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
