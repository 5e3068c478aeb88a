"""``roughsense calibrate``: propose pc_max and imu_max from a run (or a map's cost map)."""

from __future__ import annotations

from pathlib import Path

HELP = "propose the normalisation maxima pc_max / imu_max from a run folder or cost map, as a config file"


def add_arguments(p):
    p.add_argument(
        "source", metavar="OUTDIR|COSTMAP", help="run folder (costmap.npz inside) or a .npz cost map"
    )
    p.add_argument("--percentile", type=float, default=99.0, help="percentile of the raw values (default 99)")
    p.add_argument(
        "--region",
        nargs=4,
        type=float,
        metavar=("XMIN", "XMAX", "YMIN", "YMAX"),
        help="only cells in this rectangle [m] (e.g. the roughest area still traversable)",
    )
    p.add_argument("-o", "--output", metavar="FILE", help="YAML to write (default: SOURCE/calibration.yaml)")


def run(args) -> int:
    from roughsense.app.calibrate import propose_maxima
    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import atomic_write_text, check_file_target
    from roughsense.io.costmap_file import load_costmap

    if args.output:
        check_file_target(args.output)  # before any work: -o DIR is an error, not a traceback
    src = Path(args.source)
    path = src / rf.COSTMAP if src.is_dir() else src
    cal = propose_maxima(load_costmap(path), args.percentile, args.region)
    out = Path(args.output) if args.output else (src if src.is_dir() else src.parent) / rf.CALIBRATION
    atomic_write_text(out, cal.to_yaml())
    if cal.pc_max:
        print(f"roughness.pc_max = {cal.pc_max:.4g} m   (from {cal.n_pc} cells)")
    if cal.imu_max:
        print(f"imu.imu_max      = {cal.imu_max:.4g} 1/s (from {cal.n_imu} observed cells)")
    print(f"wrote {out}  (use it with --config)")
    return 0
