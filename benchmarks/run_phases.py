"""Where the time of one ``roughsense run BAG`` process goes: the real command
(``roughsense.cli.main``), with its steps wrapped to be timed (wall and process CPU; the figure
process's CPU is its own, not in these columns).

    .venv/bin/python benchmarks/run_phases.py BAG OUTDIR [--figure-process | --no-figure-process]  # one JSON line

Steps: interpreter start-up, imports, the figure process's launch, the kernels' warm-up (numba's
registries, the estimator's kernels from the cache, scipy.signal for the filter design), the
replay (``run_records``), then the outputs: the .npz, the figures (drawn here, or the wait for the
figure process), the .ply, and the rest (tables, summary, commit, exit). ``bench_process.py``
runs it and reports the medians.
"""

from __future__ import annotations

import time

T0, C0 = time.perf_counter(), time.process_time()

import contextlib  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from map_phases import STEPS, _startup_s, _wrap  # noqa: E402


def main(bag: str, out: str) -> dict:
    startup = _startup_s() - (time.perf_counter() - T0)
    for module, attr, name in (
        ("roughsense.app.figure_process", "start", "figure process launch"),
        ("roughsense.cli.run_cmd", "warm_kernels", "warm-up (kernels, scipy.signal)"),
        ("roughsense.app.pipeline", "run_records", "replay"),
        ("roughsense.app.pipeline", "save_costmap", "write .npz"),
        ("roughsense.app.figure_process", "Pending.result", "figures: wait for the figure process"),
        ("roughsense.viz.maps", "plot_run_maps", "figure maps.png (here)"),
        ("roughsense.viz.correction", "plot_correction", "figure correction.png (here)"),
        ("roughsense.viz.maps", "plot_rls", "figure rls.png (here)"),
        ("roughsense.io.costmap_ply", "write_costmap_ply", "write .ply"),
    ):
        if "." in attr:  # a method
            import importlib

            cls_name, meth = attr.split(".")
            cls = getattr(importlib.import_module(module), cls_name, None)
            if cls is None:
                continue
            fn = getattr(cls, meth)

            def timed(*a, _fn=fn, _name=name, **k):
                w, c = time.perf_counter(), time.process_time()
                try:
                    return _fn(*a, **k)
                finally:
                    STEPS.append((_name, w, time.perf_counter(), c, time.process_time()))

            setattr(cls, meth, timed)
        else:
            _wrap(module, attr, name)
    w_wrap, c_wrap = time.perf_counter(), time.process_time()
    from roughsense.cli import main as cli

    with contextlib.redirect_stdout(io.StringIO()):
        rc = cli(["run", bag, "-o", out])
    w_end, c_end = time.perf_counter(), time.process_time()
    rows = [("interpreter start-up", startup, float("nan"))]
    rows.append(("imports of this script + the wrapped modules", w_wrap - T0, c_wrap - C0))
    prev_w, prev_c = w_wrap, c_wrap
    for name, w0, w1, c0, c1 in sorted(STEPS, key=lambda s: s[1]):
        rows.append((f"gap before {name}", w0 - prev_w, c0 - prev_c))
        rows.append((name, w1 - w0, c1 - c0))
        if w1 > prev_w:
            prev_w, prev_c = w1, c1
    rows.append(("rest: tables, summary, commit, exit of main", w_end - prev_w, c_end - prev_c))
    rows = [r for r in rows if not (r[0].startswith("gap") and r[1] < 0.01)]
    return {"rc": rc, "steps": rows, "in_process_wall": w_end - T0, "in_process_cpu": c_end - C0}


if __name__ == "__main__":
    if "--no-figure-process" in sys.argv[3:]:
        os.environ["ROUGHSENSE_FIGURE_PROCESS"] = "0"
    elif "--figure-process" in sys.argv[3:]:
        os.environ["ROUGHSENSE_FIGURE_PROCESS"] = "1"
    print(json.dumps(main(sys.argv[1], sys.argv[2])))
