"""Whole processes (issue 15): what a user waits for, from start-up to the last file written.

    .venv/bin/python benchmarks/bench_process.py [--quick] [--previous REV] [--repeats N]

Each command runs as a fresh process, ``N`` times (median; wall clock and the child's CPU time,
user + system, which leaves out the time other work on the machine took the cores), single-
threaded (OMP / OpenBLAS / numba one thread), in this order in one invocation:

- ``roughsense --help`` and ``roughsense config`` (target <= 0.3 s);
- ``roughsense map`` on the 4M-point benchmark map (``benchmarks/maps.py``) as a binary PCD
  (float32, Open3D's writer) and a binary PLY (double) — reading, binning, fitting, writing the
  .npz, .png, .ply and config — next to the plain Open3D script (``plain_open3d_map.py``: Open3D
  read + one ``segment_plane`` per cell + a .npy) on the same files (targets: <= 1.0 s, >= 5x the
  plain script); with ``--sizes`` other map sizes too;
- where the time of ``roughsense map`` on the PCD goes, step by step (``map_phases.py``: start-up,
  imports, read, bin, fit, each output), wall and CPU;
- reading those files in-process with the binary reader and with Open3D's (points identical);
- ``roughsense run`` on a simulated 80 s lunalab bag (``simulate_run("lunalab", 0.3, seed 0)``,
  ROS 2 sqlite3; the whole map republished every 2 s): x real time (target >= 50); again with the
  figures drawn in the run's own process (``ROUGHSENSE_FIGURE_PROCESS=0``), and where its time
  goes step by step (``run_phases.py``), both ways;
- the first run after an install: ``roughsense warmup`` on an empty numba cache (compiles every
  kernel), then ``roughsense map`` on that cache (no compilation left), and ``roughsense map`` on
  another empty cache without the warm-up (its compile share);
- the previous release: the same commands from ``git archive REV`` (default
  :data:`PREVIOUS`, the last commit before issue 15) run with the same interpreter, after one
  untimed run that compiles its kernels into its own cache.

Files and the previous release are cached under ``$ROUGHSENSE_BENCH_CACHE`` (default
``/tmp/roughsense-bench``). ``run.py`` includes these rows (``--no-process`` leaves them out).
Each row's ``compile_s`` says how long numba compiled inside what it times, as the command
itself reports it (``map``: "of which X s compiling"; ``run``: its notes; 0 for ``--help`` and
``config``, which import no numba).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

#: the last commit before issue 15 (the "previous release" of the whole-process rows)
PREVIOUS = "fa7990c"
CACHE = Path(os.environ.get("ROUGHSENSE_BENCH_CACHE", Path(tempfile.gettempdir()) / "roughsense-bench"))
SIM = {"terrain": "lunalab", "speed": 0.3, "seed": 0}
SIM_VERSION = 1


def _env(**extra) -> dict:
    env = dict(
        os.environ,
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
        NUMBA_NUM_THREADS="1",
        ROUGHSENSE_PROGRESS="0",
    )
    env.pop("PYTHONPATH", None)
    env.update(extra)
    return env


#: children run here, outside the checkout (``python -m`` puts the working folder first on sys.path)
NEUTRAL = Path(tempfile.gettempdir()) / "roughsense-bench-cwd"
NEUTRAL.mkdir(exist_ok=True)


def timed(argv: list[str], env: dict, repeats: int, cwd: Path = NEUTRAL) -> dict:
    """Median wall and CPU (the child's user + system) time [s] of ``repeats`` runs; the last stdout.
    ``{i}`` in an argument becomes the run's index (a fresh output folder each time: ``run``
    refuses to overwrite an earlier run folder)."""
    walls, cpus, out, err = [], [], "", ""
    for i in range(repeats):
        args = [str(a).replace("{i}", str(i)) for a in argv]
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        p = subprocess.run(args, env=env, capture_output=True, text=True, cwd=cwd)
        walls.append(time.perf_counter() - t0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(args)} failed ({p.returncode}):\n{p.stderr[-2000:]}")
        out, err = p.stdout, p.stderr
    return {
        "wall": float(np.median(walls)),
        "cpu": float(np.median(cpus)),
        "n": repeats,
        "out": out,
        "err": err,
    }


# ------------------------------------------------------------------------------------ inputs
def cloud_files(name: str) -> dict[str, Path]:
    """The benchmark map ``name`` as a binary PCD (float32) and PLY (double), written by Open3D."""
    import maps
    import open3d as o3d
    from run import load_map

    n = maps.SIZES[name]
    out = {fmt: CACHE / f"map_v{maps.VERSION}_{n}.{fmt}" for fmt in ("pcd", "ply")}
    if all(p.exists() for p in out.values()):
        return out
    pts, _, _ = load_map(name, 1)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    for p in out.values():
        tmp = p.with_name(".tmp-" + p.name)
        if not o3d.io.write_point_cloud(str(tmp), pcd, write_ascii=False):
            raise RuntimeError(f"Open3D could not write {tmp}")
        os.replace(tmp, p)
    return out


def sim_bag() -> tuple[Path, float]:
    """The simulated run's bag (written once) and its duration [s]."""
    d = CACHE / f"sim_v{SIM_VERSION}_{SIM['terrain']}_{SIM['speed']}_{SIM['seed']}"
    bag, dur = d / "run", d / "duration.txt"
    if not dur.exists():
        from roughsense.simulate import simulate_run, write_run

        r = simulate_run(SIM["terrain"], speed=SIM["speed"], seed=SIM["seed"], progress=False)
        shutil.rmtree(d, ignore_errors=True)
        write_run(r, d, fmt="ros2", stationary_seconds=None)
        dur.write_text(f"{r.duration}\n")
    return bag, float(dur.read_text())


def previous_release(rev: str) -> Path | None:
    """The package of commit ``rev`` (git archive) under CACHE, or None without git / that commit."""
    full = subprocess.run(["git", "-C", str(REPO), "rev-parse", rev], capture_output=True, text=True)
    if full.returncode != 0:
        return None
    sha = full.stdout.strip()[:12]
    d = CACHE / f"release-{sha}"
    if not (d / "roughsense" / "__init__.py").exists():
        tmp = CACHE / f".release-{sha}.tmp"
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        arch = subprocess.run(
            ["git", "-C", str(REPO), "archive", sha, "roughsense"], capture_output=True, check=True
        )
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=arch.stdout, check=True)
        shutil.rmtree(d, ignore_errors=True)
        os.replace(tmp, d)
    return d


def _which(env: dict) -> str:
    p = subprocess.run(
        [sys.executable, "-c", "import roughsense, os; print(os.path.dirname(roughsense.__file__))"],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=NEUTRAL,
    )
    return p.stdout.strip()


# ------------------------------------------------------------------------------------ the rows
def _row(metric, unit, ours, ref=None, note="", better="lower", size="process", compile_s=float("nan")):
    """A row of the table; ``compile_s``: seconds numba compiled inside what the row times (0 for
    a command that imports no numba, NaN where not measured)."""
    ratio = float("nan")
    if ref is not None and ours and np.isfinite(ref):
        ratio = ref / ours if better == "lower" else ours / ref
    return {
        "size": size,
        "metric": metric,
        "unit": unit,
        "roughsense": ours,
        "open3d_loop": float("nan") if ref is None else ref,
        "x_faster": ratio,
        "compile_s": compile_s,
        "note": note,
    }


def _verdict(value, limit, better="lower") -> str:
    ok = value <= limit if better == "lower" else value >= limit
    return f"target {'<=' if better == 'lower' else '>='} {limit:g}: {'met' if ok else 'NOT met'}"


def _compile_share(stdout: str) -> float:
    """The compile seconds ``roughsense map`` / ``run`` / ``warmup`` report in their output (0 when
    they report none: every kernel came from numba's cache)."""
    total = 0.0
    for pat in (
        r"of which ([\d.]+) s compiling",  # map
        r"kernel\(s\) during the replay \(([\d.]+) s\)",  # run: inside the timing table
        r"compiled \d+ numba kernel\(s\) (?:first \(|in )([\d.]+) s",  # run before the replay; warmup
    ):
        total += sum(float(v) for v in re.findall(pat, stdout))
    return total


def run(
    quick: bool = False, previous: str | None = PREVIOUS, repeats: int | None = None, sizes=("4M",)
) -> list[dict]:
    n = repeats or (3 if quick else 5)
    py = [sys.executable, "-m", "roughsense"]
    ours = _env()
    rows: list[dict] = []
    prev_env = None
    if previous:
        d = previous_release(previous)
        if d is not None:
            prev_env = _env(PYTHONPATH=str(d))
            if not _which(prev_env).startswith(str(d)):
                print(
                    f"[process] previous release {previous} does not shadow the checkout: skipped",
                    file=sys.stderr,
                )
                prev_env = None
    work = Path(tempfile.mkdtemp(prefix="rs-bench-proc-"))
    try:
        subprocess.run([*py, "warmup", "--quiet"], env=ours, check=True, capture_output=True, cwd=NEUTRAL)

        # -- start-up
        for argv, label in ((["--help"], "roughsense --help"), (["config"], "roughsense config")):
            a = timed([*py, *argv], ours, n)
            b = timed([*py, *argv], prev_env, n) if prev_env else None
            rows.append(
                _row(
                    f"{label}: whole process (wall)",
                    "s",
                    a["wall"],
                    None,
                    f"{_verdict(a['wall'], 0.3)}; CPU {a['cpu']:.3f} s; imports no numba"
                    + (
                        f"; previous release {previous}: {b['wall']:.3f} s wall ({b['wall'] / a['wall']:.2f}x)"
                        if b
                        else ""
                    ),
                    compile_s=0.0,
                )
            )

        # -- map: ours, the plain Open3D script, the previous release
        files = {}
        for name in sizes:
            files[name] = cloud_files(name)
        if prev_env:  # compile the previous release's kernels into its own cache (untimed)
            subprocess.run(
                [*py, "map", str(files[sizes[0]]["pcd"]), "-o", str(work / "warm")],
                env=prev_env,
                capture_output=True,
                check=True,
                cwd=NEUTRAL,
            )
        plain = [sys.executable, str(HERE / "plain_open3d_map.py")]
        for name in sizes:
            for fmt, path in files[name].items():
                a = timed([*py, "map", str(path), "--whole", "-o", str(work / "ours")], ours, n)
                o = timed(
                    [*plain, str(path), str(work / "plain.npy")], ours, max(1, n // 2 if not quick else 1)
                )
                b = (
                    timed([*py, "map", str(path), "--whole", "-o", str(work / "prev")], prev_env, n)
                    if prev_env
                    else None
                )
                comp = _compile_share(a["out"] + a["err"])
                rows.append(
                    _row(
                        f"roughsense map {name} binary {fmt.upper()}: whole process (wall) vs plain Open3D script",
                        "s",
                        a["wall"],
                        o["wall"],
                        f"{_verdict(a['wall'], 1.0)}; x faster {_verdict(o['wall'] / a['wall'], 5.0, 'higher')}; "
                        f"CPU {a['cpu']:.2f} s (plain script CPU {o['cpu']:.2f} s, {o['cpu'] / a['cpu']:.1f}x); "
                        "start-up to the last file (.npz, .png, .ply, config)"
                        + (
                            f"; previous release {previous}: {b['wall']:.2f} s wall, CPU {b['cpu']:.2f} s "
                            f"({b['wall'] / a['wall']:.2f}x)"
                            if b
                            else ""
                        ),
                        compile_s=comp,
                    )
                )
        rows += phase_rows(files[sizes[0]]["pcd"], work, n)
        rows += read_rows(files[sizes[0]], n)

        # -- run: the simulated bag, ours and the previous release
        bag, dur = sim_bag()
        if prev_env:
            subprocess.run(
                [*py, "run", str(bag), "-o", str(work / "pwarm")],
                env=prev_env,
                capture_output=True,
                check=True,
                cwd=NEUTRAL,
            )
        a = timed([*py, "run", str(bag), "-o", str(work / "run-{i}")], ours, n)
        b = timed([*py, "run", str(bag), "-o", str(work / "prun-{i}")], prev_env, n) if prev_env else None
        x = dur / a["wall"]
        rows.append(
            _row(
                f"roughsense run, simulated {SIM['terrain']} {dur:.0f} s bag: x real time (wall)",
                "x",
                x,
                None,
                f"{_verdict(x, 50.0, 'higher')}; whole process {a['wall']:.2f} s wall, CPU {a['cpu']:.2f} s "
                f"({dur / a['cpu']:.0f}x real time on CPU); every output written (maps, figures, logs)"
                + (
                    f"; previous release {previous}: {b['wall']:.2f} s wall ({dur / b['wall']:.1f}x real time; "
                    f"{b['wall'] / a['wall']:.2f}x slower)"
                    if b
                    else ""
                ),
                better="higher",
                compile_s=_compile_share(a["out"] + a["err"]),
            )
        )

        for flag, how in (("1", "a second process (forced on)"), ("0", "the run's own process (forced off)")):
            c = timed(
                [*py, "run", str(bag), "-o", str(work / f"run{flag}-{{i}}")],
                _env(ROUGHSENSE_FIGURE_PROCESS=flag),
                n,
            )
            rows.append(
                _row(
                    f"roughsense run, simulated {SIM['terrain']} {dur:.0f} s bag, figures drawn by {how}: "
                    "x real time (wall)",
                    "x",
                    dur / c["wall"],
                    dur / a["wall"],
                    f"ROUGHSENSE_FIGURE_PROCESS={flag}; whole process {c['wall']:.2f} s wall, CPU {c['cpu']:.2f} s "
                    f"(a figure process's included); reference column: the default (a second process only "
                    f"with a core free: load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores now), "
                    f"{a['wall']:.2f} s wall",
                    better="higher",
                    compile_s=_compile_share(c["out"] + c["err"]),
                )
            )
        rows += run_phase_rows(bag, work, max(3, n // 2))

        # -- first run after an install (empty numba caches)
        small = cloud_files("0.25M")["ply"]
        fresh = _env(NUMBA_CACHE_DIR=str(work / "numba-a"))
        w = timed([*py, "warmup"], fresh, 1)
        m = timed([*py, "map", str(small), "-o", str(work / "fa")], fresh, 1)
        cold = timed(
            [*py, "map", str(small), "-o", str(work / "fb")], _env(NUMBA_CACHE_DIR=str(work / "numba-b")), 1
        )
        rows.append(
            _row(
                "first run after install: roughsense warmup (empty numba cache)",
                "s",
                w["wall"],
                None,
                f"{w['out'].strip()}; make setup runs it",
                compile_s=_compile_share(w["out"]),
            )
        )
        rows.append(
            _row(
                "first run after install: roughsense map 0.25M after the warm-up",
                "s",
                m["wall"],
                cold["wall"],
                f"compile column: after the warm-up; reference column: the same on an empty cache without "
                f"the warm-up, of which {_compile_share(cold['out']):.1f} s compiling (said in its output); "
                f"cold - warm = {cold['wall'] - m['wall']:.1f} s",
                compile_s=_compile_share(m["out"]),
            )
        )
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return rows


def phase_rows(path: Path, work: Path, n: int) -> list[dict]:
    """Where the time of ``roughsense map`` goes (``map_phases.py``: the real command with its
    steps timed), median over ``n`` processes: wall and process CPU per step [ms]."""
    argv = [sys.executable, str(HERE / "map_phases.py"), str(path), str(work / "phases")]
    runs = []
    for _ in range(n):
        p = subprocess.run(argv, env=_env(), capture_output=True, text=True, cwd=NEUTRAL)
        if p.returncode != 0:
            raise RuntimeError(f"map_phases.py failed ({p.returncode}):\n{p.stderr[-2000:]}")
        runs.append(json.loads(p.stdout.strip().splitlines()[-1]))
    names = [s[0] for s in runs[0]["steps"]]
    rows = []
    for name in names:
        w = [next((s[1] for s in r["steps"] if s[0] == name), np.nan) for r in runs]
        c = [next((s[2] for s in r["steps"] if s[0] == name), np.nan) for r in runs]
        cpu = float(np.nanmedian(c)) if np.isfinite(c).any() else float("nan")
        rows.append(
            _row(
                f"roughsense map {path.name}: step '{name}' (wall)",
                "ms",
                float(np.nanmedian(w)) * 1e3,
                None,
                f"CPU {cpu * 1e3:.0f} ms (process: helper threads included); median of {n} processes; "
                "benchmarks/map_phases.py",
            )
        )
    rows.append(
        _row(
            f"roughsense map {path.name}: all steps in the process (wall)",
            "ms",
            float(np.median([r["in_process_wall"] for r in runs])) * 1e3,
            None,
            f"CPU {np.median([r['in_process_cpu'] for r in runs]) * 1e3:.0f} ms; interpreter start-up not included",
        )
    )
    return rows


def run_phase_rows(bag: Path, work: Path, n: int) -> list[dict]:
    """Where the time of ``roughsense run`` goes (``run_phases.py``), median over ``n`` processes."""
    rows = []
    for label, extra in (
        (", figure process on", ["--figure-process"]),
        (", figures in-process", ["--no-figure-process"]),
    ):
        runs = []
        for i in range(n):
            argv = [
                sys.executable,
                str(HERE / "run_phases.py"),
                str(bag),
                str(work / f"rph-{extra[0].strip('-')}-{i}"),
                *extra,
            ]
            p = subprocess.run(argv, env=_env(), capture_output=True, text=True, cwd=NEUTRAL)
            if p.returncode != 0:
                raise RuntimeError(f"run_phases.py failed ({p.returncode}):\n{p.stderr[-2000:]}")
            runs.append(json.loads(p.stdout.strip().splitlines()[-1]))
        names = list(dict.fromkeys(s[0] for r in runs for s in r["steps"]))
        for name in names:
            w = [sum(s[1] for s in r["steps"] if s[0] == name) for r in runs]
            c = [sum(s[2] for s in r["steps"] if s[0] == name) for r in runs]
            rows.append(
                _row(
                    f"roughsense run{label}: step '{name}' (wall)",
                    "ms",
                    float(np.median(w)) * 1e3,
                    None,
                    f"CPU {np.median(c) * 1e3:.0f} ms (this process); median of {n}; benchmarks/run_phases.py",
                )
            )
        rows.append(
            _row(
                f"roughsense run{label}: all steps in the process (wall)",
                "ms",
                float(np.median([r["in_process_wall"] for r in runs])) * 1e3,
                None,
                f"CPU {np.median([r['in_process_cpu'] for r in runs]) * 1e3:.0f} ms (this process)",
            )
        )
    return rows


def read_rows(files: dict[str, Path], n: int) -> list[dict]:
    """In-process reading of the same files: the binary reader and Open3D's, median of n."""
    import open3d as o3d

    from roughsense.io.clouds import read_cloud

    rows = []
    for fmt, path in files.items():
        ts, to = [], []
        for _ in range(n):
            t0 = time.perf_counter()
            ours = read_cloud(path).points
            ts.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            ref = np.asarray(o3d.io.read_point_cloud(str(path)).points)
            to.append(time.perf_counter() - t0)
        same = ours.shape == ref.shape and bool(np.array_equal(ours, ref))
        npts = ours.shape[0]
        rows.append(
            _row(
                f"read {npts / 1e6:.0f}M-point binary {fmt.upper()} (in-process) vs Open3D's reader",
                "Mpts/s",
                npts / np.median(ts) / 1e6,
                npts / np.median(to) / 1e6,
                f"{np.median(ts) * 1e3:.0f} ms vs {np.median(to) * 1e3:.0f} ms; points identical to Open3D's: "
                f"{'yes' if same else 'NO'}; file {path.stat().st_size / 2**20:.0f} MB, page cache warm",
                better="higher",
            )
        )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 runs of each command instead of 5")
    ap.add_argument("--previous", default=PREVIOUS, help="git revision of the previous release ('' for none)")
    ap.add_argument("--repeats", type=int, help="runs of each command (median)")
    ap.add_argument("--sizes", default="4M", help="map sizes for roughsense map (benchmarks/maps.py)")
    args = ap.parse_args(argv)
    rows = run(args.quick, args.previous or None, args.repeats, tuple(args.sizes.split(",")))
    for r in rows:
        c = r["compile_s"]
        print(
            f"{r['metric'][:78]:78s} {r['roughsense']:9.3g} {r['unit']:7s} ref {r['open3d_loop']:9.3g}  "
            f"compile {'-' if not np.isfinite(c) else f'{c:.2f}'} s  {r['note']}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
