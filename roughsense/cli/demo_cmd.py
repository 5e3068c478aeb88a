"""``roughsense demo``: simulate a run, replay it, evaluate it; no data needed."""

from __future__ import annotations

from roughsense.cli import RegistryChoices

HELP = "simulate a Leo-Rover-like run, replay its bag through the online estimator, evaluate (no data needed)"
DESCRIPTION = (
    "Simulates a rover run (terrain, raycast LiDAR map, IMU), writes it as a ROS 2 bag with ground truth, "
    "finds the rover's vibration line, replays the bag through the online RLS-corrected estimator, "
    "evaluates prediction error against distance, and compares V_pc with the true roughness. "
    "Prints where every output is."
)


def add_arguments(p):
    p.add_argument("-o", "--output", metavar="OUTDIR", default="roughsense-demo", help="output folder")
    p.add_argument(
        "--terrain",
        choices=RegistryChoices("roughsense.simulate.terrain", "TERRAINS", extra=("all",)),
        default="lunalab",
        metavar="TERRAIN",
        help="simulated ground: %(choices)s (default lunalab; 'all' for every terrain)",
    )
    p.add_argument(
        "--speed",
        type=float,
        nargs="+",
        default=[0.3],
        metavar="V",
        help="commanded speed(s) [m/s] (paper: 0.1 0.3 0.5)",
    )
    p.add_argument("--seed", type=int, default=0, help="simulation seed")
    p.add_argument(
        "--config", metavar="FILE", help="config file of overrides (default: the package defaults)"
    )
    p.add_argument(
        "--format", choices=("ros2", "ros2-mcap", "ros1"), default="ros2", help="bag format to write"
    )


def run(args) -> int:
    from pathlib import Path

    from roughsense.app.demo import demo_config, run_demo
    from roughsense.simulate.terrain import TERRAINS

    terrains = TERRAINS if args.terrain == "all" else (args.terrain,)
    cfg = demo_config(args.config)
    res = run_demo(args.output, terrains, args.speed, args.seed, cfg, args.format)
    out = Path(args.output)
    print()
    print((out / "summary.md").read_text())
    for r in res.table.itertuples():
        d = Path(r.outdir)
        print(f"{r.terrain} {r.speed_ms:g} m/s:")
        print(f"  bag + ground truth   {d / 'sim'}/")
        print(
            f"  cost maps            {d / 'run' / 'maps.png'}  {d / 'run' / 'costmap.npz'}  "
            f"{d / 'run' / 'costmap_v_corrected.ply'}"
        )
        print(
            f"  evaluation           {d / 'run' / 'eval_error_vs_distance.png'}  {d / 'run' / 'eval_bands.png'}"
        )
        print(
            f"  RLS / spectrum/truth {d / 'run' / 'rls.png'}  {d / 'spectrum.png'}  {d / 'vpc_vs_true_roughness.png'}"
        )
    print(f"summary: {out / 'summary.md'}  {out / 'summary.csv'}  {out / 'error_vs_distance.png'}")
    print(f"next: roughsense view {d / 'run'}   |   roughsense evaluate {d / 'run'}")
    return 0
