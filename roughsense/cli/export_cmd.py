"""``roughsense export``: a cost map in the formats planners read (Nav2, bags, tables)."""

from __future__ import annotations

HELP = "export a cost map: Nav2 map files, OccupancyGrid / GridMap bags, CSV / Parquet tables, .npz"
DESCRIPTION = (
    "Write a cost map (.npz, or a run folder holding costmap.npz) as Nav2 map_server files (YAML + PGM, "
    "mode raw: pixel = cost 0..100, 255 = unknown), a ROS 2 bag of nav_msgs/OccupancyGrid (one topic per layer, "
    "/roughsense/<layer>) or of grid_map_msgs/GridMap (all layers, /roughsense/grid_map), or a table of cells "
    "(CSV / Parquet). Score layers (v_pc, v_imu, v_corrected) map to cost = 100 * value; other layers are scaled "
    "over their min..max (written beside the data)."
)

FORMAT_CHOICES = ("nav2", "gridmap-bag", "occupancy-bag", "csv", "parquet", "npz")


def add_arguments(p):
    p.add_argument("costmap", metavar="COSTMAP", help="cost map .npz, or a run folder with costmap.npz")
    p.add_argument(
        "--format", "-f", required=True, metavar="FORMAT", help=f"output format: {', '.join(FORMAT_CHOICES)}"
    )
    p.add_argument(
        "--layer",
        metavar="NAME",
        help="layer to export (nav2: default v_corrected, else v_pc; bags: only this layer)",
    )
    p.add_argument(
        "--mode",
        default="raw",
        metavar="MODE",
        help="nav2 only: raw (default, exact costs), scale (PNG with alpha) or trinary (free/lethal)",
    )
    p.add_argument(
        "--occupied-thresh",
        type=float,
        default=0.65,
        metavar="F",
        help="nav2 trinary: cost fraction at and above which a cell is lethal (default 0.65)",
    )
    p.add_argument(
        "--free-thresh",
        type=float,
        default=0.25,
        metavar="F",
        help="nav2 trinary: cost fraction at and below which a cell is free (default 0.25)",
    )
    p.add_argument("--storage", default="sqlite3", metavar="S", help="bags: sqlite3 (default) or mcap")
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="PATH",
        help="output: nav2 -> PATH.yaml + PATH.pgm; bags -> folder PATH; tables -> file PATH",
    )


def run(args) -> int:
    from roughsense.errors import CostMapError
    from roughsense.io.export import FORMATS, export
    from roughsense.viz.scene3d import load_costmap_source

    if args.format not in FORMATS:
        raise CostMapError(
            f"unknown export format '{args.format}' (expected one of {', '.join(FORMAT_CHOICES)})"
        )
    if args.storage not in ("sqlite3", "mcap"):
        raise CostMapError(f"unknown bag storage '{args.storage}' (expected sqlite3 or mcap)")
    src = load_costmap_source(args.costmap)
    cm = src.costmap
    kw = {}
    if args.format == "nav2":
        kw = {"mode": args.mode, "occupied_thresh": args.occupied_thresh, "free_thresh": args.free_thresh}
    elif args.format in ("gridmap-bag", "occupancy-bag"):
        kw = {"storage": args.storage}
    written = export(cm, args.format, args.output, layer=args.layer, **kw)
    g = cm.geometry
    print(f"{src.costmap_path}: {g.nx} x {g.ny} cells of {g.resolution} m, layers {', '.join(cm.names)}")
    for w in written:
        print(f"wrote {w}")
    return 0
