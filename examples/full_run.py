"""A full run on a simulated rover: bag -> online estimator (V_pc, V_imu, RLS correction) ->
evaluation (prediction error vs distance, Wilcoxon per band) -> figures, 3D view, Nav2 export.

    python examples/full_run.py --out out/                 # ~30 s: a short seeded simulation
"""

from __future__ import annotations

import argparse
from pathlib import Path

from roughsense import (
    Scene,
    demo_config,
    evaluate_run,
    load_costmap_source,
    render_png,
    run_bag,
    simulate_run,
    write_nav2,
    write_run,
)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--terrain", default="lunalab", choices=("lunalab", "lakeshore", "mine"))
    ap.add_argument("--speed", type=float, default=0.3, help="commanded speed [m/s]")
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds (default 30)")
    ap.add_argument("--out", default="roughsense-examples/full_run", help="output folder")
    a = ap.parse_args(argv)
    out = Path(a.out)
    cfg = demo_config()  # the simulated Leo Rover's calibration
    sim = simulate_run(a.terrain, speed=a.speed, seed=0, duration=a.duration, lidar_rays=6000, progress=False)
    bag = write_run(sim, out / "sim", stationary_seconds=None)["bag"]
    res = run_bag(bag, cfg, outdir=out / "run", progress=False)
    s = res.summary()
    print(
        f"{bag}: {s['updates']} updates, {s['cells_observed']} cells observed, "
        f"alpha {s['alpha']:.3f}, beta {s['beta']:.3f}"
    )
    ev = evaluate_run(out / "run")
    o = ev.overall
    print(
        f"mean error V_pc {o['e_pc_mean']:.3f} -> V_corrected {o['e_corrected_mean']:.3f} over {o['n']} pairs"
    )
    for p in ev.write(out / "run"):
        print("wrote", p)
    print(
        "wrote",
        render_png(
            Scene.from_source(load_costmap_source(out / "run"), "v_corrected"),
            out / "run" / "view_v_corrected.png",
            960,
            600,
        ),
    )
    print("wrote", write_nav2(res.costmap, out / "run" / "nav2_v_corrected", "v_corrected").yaml)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
