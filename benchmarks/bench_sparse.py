"""Issue 14 item 2 measured: peak memory of ``roughsense map`` (end to end: read, fit, the tiles
folder / npz, PNG, PLY) on a 20k-point map alone and with one far point at 1 km, 3 km and 100 km
(diagonal), a bit-flipped 1e30 coordinate, 2,000 points scattered over 10 km x 10 km, and a
300k-point traverse (a 5 m strip along a 1.2 km diagonal, whose rectangle the dense path used to
accept: 11.6M cells).

    .venv/bin/python benchmarks/bench_sparse.py              # 3 runs a case (~2 min)
    .venv/bin/python benchmarks/bench_sparse.py --runs 5
    .venv/bin/python benchmarks/bench_sparse.py --dense      # also the dense path on the strip (~3 GB)
    .venv/bin/python benchmarks/bench_sparse.py --run        # roughsense run on simulated bags (~3 min)

``--run`` (issue 14 item 2 for ``run`` / live): peak RSS of ``roughsense run BAG`` end to end on
ROS 2 bags of a 20k-point map and a 9 m drive, the same with one map point 600 m away
(diagonal), and a 2 km drive along the 45-degree diagonal over a 3 m strip of 360k points;
this checkout and the commit before the work (``--previous``, default :data:`BEFORE_RUN`) on
the first two (the diagonal drive is not run before: its dense map alone was ~5.6 GB).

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


RUN_CHILD = """
import json, resource, sys, warnings
warnings.simplefilter("ignore")
from roughsense.cli import main
code = main(["-q", "run", sys.argv[1], "-o", sys.argv[2], "--force"])
print(json.dumps({"code": code, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""
#: the last commit before the run / live part of issue 14 item 2
BEFORE_RUN = "6c10241"


def run_bags(d: Path) -> dict[str, Path]:
    """The simulated bags of ``--run`` (ROS 2 sqlite3), written into ``d``."""
    sys.path.insert(0, str(HERE.parent))
    from roughsense.core.records import CloudMap
    from roughsense.io.bags import write_bag
    from tests.core.test_run_sparse import _diagonal_run
    from tests.synth import make_run

    base = make_run(seed=1, length=9.0)
    far = [
        CloudMap(r.t, np.vstack([[[600.0, 600.0, 0.0]], r.points])) if isinstance(r, CloudMap) else r
        for r in base
    ]
    cases = {
        "run: 20k-point map, 9 m drive": base,
        "run: + 1 map point at 600 m": far,
        "run: 2 km diagonal drive (360k-point strip)": _diagonal_run(2000.0, speed=2.0),
    }
    return {name: write_bag(d / f"bag{i}", recs, fmt="ros2") for i, (name, recs) in enumerate(cases.items())}


def run_section(runs: int, previous: str) -> str:
    sys.path.insert(0, str(HERE))
    import bench_process as bp

    rel = bp.previous_release(previous)
    envs = {"now": bp._env()}
    if rel is not None:
        envs["before"] = bp._env(PYTHONPATH=str(rel))
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        bags = run_bags(d)
        names = list(bags)
        peaks: dict[tuple[str, str], list[float]] = {}
        info: dict[str, dict] = {}
        for env in envs.values():  # imports and numba caches warm
            subprocess.run(
                [sys.executable, "-c", RUN_CHILD, str(bags[names[0]]), str(d / "warm")],
                env=env,
                capture_output=True,
                cwd=bp.NEUTRAL,
            )
        for _ in range(runs):
            for name in names:
                for label, env in envs.items():
                    if label == "before" and name == names[2]:
                        continue
                    out = d / f"out_{label}_{names.index(name)}"
                    p = subprocess.run(
                        [sys.executable, "-c", RUN_CHILD, str(bags[name]), str(out)],
                        env=env,
                        capture_output=True,
                        text=True,
                        cwd=bp.NEUTRAL,
                    )
                    if p.returncode and not p.stdout.strip():
                        peaks.setdefault((label, name), []).append(float("nan"))
                        info[f"{label}:{name}"] = {"error": p.stderr.strip().splitlines()[-1][:200]}
                        continue
                    r = json.loads(p.stdout.strip().splitlines()[-1])
                    peaks.setdefault((label, name), []).append(r["peak_mb"])
                    summ = (
                        json.loads((out / "summary.json").read_text())
                        if (out / "summary.json").exists()
                        else {}
                    )
                    tiles = out / "run_costmap.tiles"
                    made = json.loads((tiles / "index.json").read_text())["made"] if tiles.exists() else {}
                    idx = json.loads((tiles / "index.json").read_text()) if tiles.exists() else {}
                    shape = idx.get("geometry", {}).get("shape")
                    info[f"{label}:{name}"] = {
                        "rect": int(np.prod(shape)) if shape else None,
                        "exit": r["code"],
                        "updates": summ.get("updates"),
                        "known": summ.get("cells_known"),
                        "blocks": made.get("blocks", "-"),
                        "stored": made.get("stored_cells", "-"),
                    }
    base = statistics.median(peaks[("now", names[0])])
    lines = [
        "| case | checkout | peak RSS [MB] (median) | x ordinary run (now) | exit | updates | cells known | blocks | cells stored |",
        "|" + "---|" * 9,
    ]
    for name in names:
        for label in envs:
            if (label, name) not in peaks:
                continue
            m = statistics.median(peaks[(label, name)])
            i = info.get(f"{label}:{name}", {})
            if "error" in i:
                lines.append(f"| {name} | {label} | {m:.0f} | {m / base:.2f} | error: {i['error']} | | | | |")
                continue
            lines.append(
                f"| {name} | {label} | {m:.0f} | {m / base:.2f} | {i['exit']} | {i['updates']} | {i['known']} | "
                f"{i['blocks']} | {i['stored']} |"
            )
    for name in names:
        rect = info.get(f"now:{name}", {}).get("rect")
        if rect:
            lines.append(
                f"\n{name}: the rectangle of its blocks has {rect:.3g} cells; one dense global map over it would hold "
                f"{rect * 88 / 1e9:.2f} GB (22 float32 layers), and the predictor's dense cloud grid {rect * 140 / 1e9:.2f} GB "
                "(before, a cloud rectangle past 25M cells was refused: no prediction at all)"
            )
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--dense", action="store_true", help="also the dense whole-map path on the strip (~3 GB)")
    ap.add_argument(
        "--run", action="store_true", help="roughsense run on simulated bags instead (issue 14 item 2)"
    )
    ap.add_argument("--previous", default=BEFORE_RUN, help="the commit to compare --run with")
    args = ap.parse_args()
    if args.run:
        text = run_section(args.runs, args.previous)
        print(text)
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / "sparse_run.md").write_text(
            f"# roughsense run with far points and a long drive (issue 14 item 2)\n\n`python benchmarks/bench_sparse.py "
            f"--run --runs {args.runs}`: peak RSS of `roughsense run` end to end (median of the runs, each in its own "
            f"process; 'before' = {args.previous}).\n\n" + text + "\n"
        )
        return 0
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
