"""Where the time of one ``roughsense map MAP --whole`` process goes: the real command
(``roughsense.cli.main``), with its steps wrapped to be timed (wall and process CPU, the latter
including helper threads such as the matplotlib preload).

    .venv/bin/python benchmarks/map_phases.py MAP.pcd OUTDIR [--no-preload]   # one JSON line

Steps: interpreter start-up (to this script's first line, from /proc, 10 ms resolution), imports
and set-up until the cloud is read, reading, the far-point check and the extent (the first numba
kernel load from the disk cache lands in the first step that runs a kernel), binning (``CellCloud``), the plane fits (``compute_roughness``), then each output (.npz,
config, .png, .ply; written concurrently, so their times overlap: "all outputs" is their wall
time together) and the rest (summary, exit). ``bench_process.py`` runs it and reports the
medians.
"""

from __future__ import annotations

import time

T0, C0 = time.perf_counter(), time.process_time()

import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402


def _startup_s() -> float:
    """Seconds from the process's start to now (/proc; NaN where it is not available)."""
    try:
        with open("/proc/self/stat") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime") as f:
            up = float(f.read().split()[0])
        return up - start_ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return float("nan")


STEPS: list[tuple[str, float, float, float, float]] = []  # name, wall start, wall end, cpu start, cpu end


def _wrap(module: str, attr: str, name: str) -> None:
    import importlib

    m = importlib.import_module(module)
    fn = getattr(m, attr, None)
    if fn is None:  # a step this version does not have
        return

    def timed(*a, **k):
        w, c = time.perf_counter(), time.process_time()
        try:
            return fn(*a, **k)
        finally:
            STEPS.append((name, w, time.perf_counter(), c, time.process_time()))

    setattr(m, attr, timed)


def main(src: str, out: str, preload: bool = True) -> dict:
    startup = _startup_s() - (time.perf_counter() - T0)
    if not preload:
        import roughsense.viz.figures as figures

        figures.preload = lambda: None
    for module, attr, name in (
        ("roughsense.io.clouds", "read_cloud", "read"),
        ("roughsense.app.mapping", "drop_implausible", "drop far points"),
        ("roughsense.app.mapping", "extent_geometry", "extent"),
        ("roughsense.app.mapping", "CellCloud", "bin"),
        ("roughsense.app.mapping", "compute_roughness", "fit"),
        ("roughsense.io.costmap_file", "save_costmap", "write .npz"),
        ("roughsense.io.config_file", "save_config", "write config"),
        ("roughsense.viz.maps", "plot_costmap", "write .png"),
        ("roughsense.viz.raster_map", "write_layer_png", "write .png"),
        ("roughsense.io.costmap_ply", "write_costmap_ply", "write .ply"),
        ("roughsense.app.concurrent_writes", "write_concurrently", "all outputs (concurrent)"),
    ):
        _wrap(module, attr, name)
    w_wrap, c_wrap = time.perf_counter(), time.process_time()
    from roughsense.cli import main as cli

    with contextlib.redirect_stdout(io.StringIO()):
        rc = cli(["map", src, "--whole", "-o", out])
    w_end, c_end = time.perf_counter(), time.process_time()
    steps = sorted(STEPS, key=lambda s: s[1])
    rows = [("interpreter start-up", startup, float("nan"))]
    rows.append(("imports of this script + the wrapped modules", w_wrap - T0, c_wrap - C0))
    prev_w, prev_c = w_wrap, c_wrap
    for name, w0, w1, c0, c1 in steps:
        rows.append(
            (
                f"before {name} (imports, set-up)" if name == "read" else f"gap before {name}",
                w0 - prev_w,
                c0 - prev_c,
            )
        )
        rows.append((name, w1 - w0, c1 - c0))
        if w1 > prev_w:  # steps run concurrently (the outputs): the next gap is after the last end
            prev_w, prev_c = w1, c1
    rows.append(("summary, exit of main", w_end - prev_w, c_end - prev_c))
    rows = [r for r in rows if not (r[0].startswith("gap") and r[1] < 0.002)]
    return {"rc": rc, "steps": rows, "in_process_wall": w_end - T0, "in_process_cpu": c_end - C0}


if __name__ == "__main__":
    print(json.dumps(main(sys.argv[1], sys.argv[2], "--no-preload" not in sys.argv[3:])))
