"""``roughsense export``: a cost map in the formats planners read (Nav2, bags, tables)."""

from __future__ import annotations

from roughsense.cli import RegistryChoices

HELP = "export a cost map: Nav2 cost map / speed / keepout masks, OccupancyGrid / GridMap bags, tables, .npz"
DESCRIPTION = (
    "Write a cost map (.npz, or a run folder holding costmap.npz) as Nav2 map_server files (YAML + PGM): a cost map "
    "for a static layer (--filter costmap, the default: cost = round(98 * V), below Nav2's inscribed 99 and lethal "
    "100 unless --max-cost says otherwise; 255 = unknown), a speed-filter mask (--filter speed: the speed limit falls "
    "linearly from --speed-max on smooth ground to --speed-min at V = 1, mask + filter info with base and multiplier) "
    "or a keepout mask (--filter keepout: lethal where V >= --threshold); a ROS 2 bag of nav_msgs/OccupancyGrid (one "
    "topic per layer, /roughsense/<layer>, costs 0..98 like the Nav2 cost map) or of grid_map_msgs/GridMap (all layers, /roughsense/grid_map), latched "
    "(transient-local QoS); or a table of cells (CSV / Parquet: every layer, e.g. v_corrected, v_paper, v_std, model, "
    "plus model_name). Every export is cut to the known area plus --margin (--no-crop keeps the whole grid). "
    "docs/VIEWING_AND_EXPORT.md has the Nav2 params for each."
)


def add_arguments(p):
    p.add_argument("costmap", metavar="COSTMAP", help="cost map .npz, or a run folder with costmap.npz")
    fmt = p.add_argument("--format", "-f", required=True, metavar="FORMAT", help="output format: %(formats)s")
    # not validated by argparse: an unknown format is an ArgumentError of export_format(), one line
    fmt.formats = RegistryChoices("roughsense.io.export", "FORMATS")
    p.add_argument(
        "--layer",
        metavar="NAME",
        help="layer to export (nav2: default v_corrected, else v_pc; bags: only this layer)",
    )
    p.add_argument(
        "-o",
        "--output",
        required=True,
        metavar="PATH",
        help="output: nav2 -> PATH.yaml + PATH.pgm (a path ending in .yaml / .pgm / .png is used as given); "
        "bags -> folder PATH; tables -> file PATH",
    )
    p.add_argument(
        "--no-crop", action="store_true", help="keep the whole grid (default: the known area + margin)"
    )
    p.add_argument(
        "--margin",
        type=float,
        default=None,
        metavar="M",
        help="margin [m] kept around the known area (default 1.0)",
    )
    nav = p.add_argument_group("nav2")
    f = nav.add_argument(
        "--filter",
        default=None,
        metavar="KIND",
        help="what the Nav2 map is for: %(kinds)s (default costmap: a static layer's costs; speed: a "
        "speed-filter mask; keepout: a keepout-filter mask)",
    )
    f.kinds = RegistryChoices("roughsense.io.export.nav2", "NAV2_FILTERS")
    nav.add_argument(
        "--mode",
        default=None,
        metavar="MODE",
        help="costmap image mode: raw (default, exact costs), scale (PNG with alpha) or trinary (free/lethal)",
    )
    nav.add_argument(
        "--max-cost",
        type=int,
        default=None,
        metavar="C",
        help="nav2 costmap, occupancy-bag: cost of V = 1 (default 98; Nav2 reads 99 as inscribed and 100 as lethal)",
    )
    nav.add_argument(
        "--occupied-thresh",
        type=float,
        default=None,
        metavar="F",
        help="costmap trinary: value fraction at and above which a cell is lethal (default 0.65)",
    )
    nav.add_argument(
        "--free-thresh",
        type=float,
        default=None,
        metavar="F",
        help="costmap trinary: value fraction at and below which a cell is free (default 0.25)",
    )
    nav.add_argument(
        "--like",
        metavar="MAP.yaml",
        help="write on the grid of this Nav2 map (its resolution, origin, size): needed for a second static layer",
    )
    nav.add_argument(
        "--speed-unit",
        default=None,
        metavar="UNIT",
        help="speed: percent (default, of the maximum speed) or m/s",
    )
    nav.add_argument(
        "--speed-min", type=float, default=None, metavar="S", help="speed: limit at V = 1 (default 25 %%)"
    )
    nav.add_argument(
        "--speed-max", type=float, default=None, metavar="S", help="speed: limit at V = 0 (default 100 %%)"
    )
    nav.add_argument(
        "--unknown-speed",
        type=float,
        default=None,
        metavar="S",
        help="speed: limit on unknown ground (default: none, mask 0 = no limit)",
    )
    nav.add_argument(
        "--threshold",
        type=float,
        default=None,
        metavar="V",
        help="keepout: keep out where the layer value is >= V (default 0.8)",
    )
    nav.add_argument("--unknown-keepout", action="store_true", help="keepout: keep out of unknown ground too")
    p.add_argument("--storage", default="sqlite3", metavar="S", help="bags: sqlite3 (default) or mcap")


#: the options of a format (ExportFormat.options) this command sets, by option name
CLI_OPTIONS = (
    "filter",
    "mode",
    "max_cost",
    "occupied_thresh",
    "free_thresh",
    "like",
    "speed_unit",
    "speed_min",
    "speed_max",
    "unknown_speed",
    "threshold",
    "unknown_keepout",
    "storage",
)


def run(args) -> int:
    from roughsense.app.signals import held
    from roughsense.io.costmap_source import load_costmap_source
    from roughsense.io.export import CROP_MARGIN_M, crop_for_export, export, export_format
    from roughsense.io.export.rosgrids import bag_format_of

    fmt = export_format(args.format)
    bag_format_of(args.storage)  # a bad --storage is an error whatever the format
    src = load_costmap_source(args.costmap)
    cm = src.costmap
    if cm.meta.get("partial"):  # a run stopped midway: exported, and said so
        import warnings

        warnings.warn(
            f"{src.costmap_path} is the map of a partial run{_partial_reason(src.costmap_path)}: "
            "it covers only what was processed",
            stacklevel=1,
        )
    stray = [
        "--" + k.replace("_", "-")
        for k in CLI_OPTIONS
        if k != "storage" and getattr(args, k) not in (None, False) and k not in fmt.options
    ]
    if stray:
        from roughsense.errors import ArgumentError

        raise ArgumentError(
            f"{', '.join(stray)}: not an option of --format {fmt.name} (see roughsense export --help)"
        )
    kw = {k: getattr(args, k) for k in CLI_OPTIONS if k in fmt.options}
    if "unknown_keepout" in kw and not kw["unknown_keepout"]:
        kw["unknown_keepout"] = None  # not given: not an option of the costmap / speed exports
    margin = CROP_MARGIN_M if args.margin is None else args.margin
    if not args.no_crop:
        cm = crop_for_export(cm, args.layer, margin)
    with held():  # the files of one export (a map's .yaml and its image) end complete together
        written = export(cm, fmt.name, args.output, layer=args.layer, crop=False, **kw)
    g0, g = src.costmap.geometry, cm.geometry
    cut = "" if g == g0 else f" (cut from {g0.nx} x {g0.ny} to the known area + {margin:g} m)"
    print(f"{src.costmap_path}: {g.nx} x {g.ny} cells of {g.resolution} m{cut}, layers {', '.join(cm.names)}")
    for w in written:
        print(f"wrote {w}")
    return 0


def _partial_reason(costmap_path) -> str:
    """`` (REASON)`` from the run folder's summary.json beside the cost map, if there is one."""
    import json
    from pathlib import Path

    from roughsense.io.error_text import error_text

    try:
        reason = json.loads((Path(costmap_path).parent / "summary.json").read_text()).get("reason", "")
    except (OSError, ValueError, AttributeError):
        return ""
    return f" ({error_text(ValueError(reason), limit=200, kind=False)})" if reason else ""
