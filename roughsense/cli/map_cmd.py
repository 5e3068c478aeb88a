"""``roughsense map``: V_pc cost map of an exported SLAM map (whole map or a window)."""

from __future__ import annotations

from pathlib import Path

from roughsense.cli import ConfigChoices

HELP = "cost map V_pc of an exported point-cloud map (.ply, .pcd, .xyz, .pts, .npy, .las, .laz)"
DESCRIPTION = (
    "Bin the map into cells, fit a RANSAC plane per cell and write the RMSE-based vibration "
    "prediction V_pc as .npz (all layers), .png (top-down) and .ply (coloured cell mesh), with the "
    "resolved config beside them. A cloud whose rectangle is too large for one grid (far points, distant parts) "
    "is mapped block-sparse: memory and outputs follow the occupied cells (a <stem>_costmap.tiles folder of "
    "blocks, same values as the dense map; the PNG draws its main part). Points beyond 1e8 m (not a location, "
    "e.g. a bit-flipped float) are dropped and counted."
)


def add_arguments(p):
    p.add_argument("map", metavar="MAP", help="point-cloud file in the map frame")
    p.add_argument("--config", metavar="FILE", help="YAML file of config overrides")
    where = p.add_mutually_exclusive_group()
    where.add_argument(
        "--pose",
        nargs=3,
        type=float,
        metavar=("X", "Y", "Z"),
        help="rover position [m]: compute the local window around it (height cut relative to Z)",
    )
    where.add_argument("--whole", action="store_true", help="the whole map (default)")
    p.add_argument(
        "--engine",
        choices=ConfigChoices("roughness", "engine"),
        metavar="ENGINE",
        help="plane-fit engine: %(choices)s (default: config)",
    )
    p.add_argument("--layer", default="v_pc", help="layer drawn in the PNG and PLY (default v_pc)")
    p.add_argument("-o", "--output", metavar="OUTDIR", default="roughsense-map", help="output folder")
    tiles = p.add_argument_group("maps larger than memory (--whole, tiled on a Dask cluster)")
    tiles.add_argument(
        "--tile-size",
        type=float,
        metavar="M",
        help="read the cloud in chunks and fit tiles of M metres (rounded up to whole coarse cells) as Dask "
        "tasks; writes <stem>_costmap.tiles (and the merged map up to 4M cells): the same map as untiled",
    )
    cluster = tiles.add_mutually_exclusive_group()
    cluster.add_argument(
        "--workers", type=int, metavar="N", help="tiled: local cluster of N processes (default: one per core)"
    )
    cluster.add_argument(
        "--scheduler", metavar="ADDRESS", help="tiled: an existing Dask scheduler (tcp://host:8786)"
    )


#: Largest |coordinate| [m] --pose accepts (UTM northings are ~1e7 m).
MAX_POSE = 1e8


def check_pose(pose) -> tuple | None:
    """``--pose X Y Z`` as a tuple of finite coordinates within :data:`MAX_POSE` m, else a
    one-line :class:`~roughsense.errors.ArgumentError`."""
    import math

    from roughsense.errors import ArgumentError

    if not pose:
        return None
    for name, v in zip("XYZ", pose, strict=True):
        if not (math.isfinite(v) and abs(v) <= MAX_POSE):
            raise ArgumentError(
                f"--pose {name} = {v!r}: expected a finite coordinate within ±{MAX_POSE:.0e} m"
            )
    return tuple(float(v) for v in pose)


def check_outdir(path) -> None:
    """``-o`` must name a folder (existing or not), not an existing file: one-line ArgumentError."""
    from roughsense.errors import ArgumentError

    p = Path(path)
    for q in (p, *p.parents):
        if q.exists():
            if not q.is_dir():
                raise ArgumentError(f"-o {p}: {q} is an existing file, expected a folder for the outputs")
            return


def run(args) -> int:
    args.pose = check_pose(args.pose)
    check_outdir(args.output)
    if args.tile_size is not None or args.workers is not None or args.scheduler is not None:
        from roughsense.cli.map_tiled import run_tiled

        return run_tiled(args)
    import time

    from roughsense.io.las import LAS_SUFFIXES

    t0 = time.perf_counter()
    las = Path(args.map).suffix.lower() in LAS_SUFFIXES
    preload = None
    if not las:  # numba's start-up on a thread while the cloud is read (app/kernel_preload)
        from roughsense.app.kernel_preload import KernelPreload

        preload = KernelPreload()
    from roughsense.config import load_config

    try:
        cfg = load_config(args.config)
        out = Path(args.output)
        from roughsense.viz import raster_map

        if not raster_map.may_draw(args.layer):  # the figure needs matplotlib: imported on a thread
            from roughsense.viz.figures import preload as preload_matplotlib  # while the kernels fit

            preload_matplotlib()
        if not las:
            from roughsense.io.clouds import read_cloud

            cloud = read_cloud(args.map)
    except BaseException:  # the reading's error is the one reported; the thread is let finish
        if preload is not None:
            preload.wait(quiet=True)
        raise
    snap = preload.wait() if preload is not None else None
    from roughsense.core.kernels.compile import compile_log

    log = compile_log()
    if las:  # LAS / LAZ: read whole by roughsense.io.las
        from roughsense.app.tiles import map_cloud_file

        snap = log.snapshot()
        res = map_cloud_file(args.map, cfg, pose=args.pose, engine=args.engine)
    else:
        from roughsense.app.mapping import map_cloud

        res = map_cloud(cloud, cfg, pose=args.pose, engine=args.engine, started=t0)
    assert snap is not None
    compiled, n_compiled = log.since(snap)
    from roughsense.app.concurrent_writes import write_concurrently
    from roughsense.io import runfolder as rf
    from roughsense.io.config_file import save_config
    from roughsense.io.costmap_file import save_costmap
    from roughsense.io.costmap_ply import write_costmap_ply

    stem = Path(args.map).stem
    if res.sparse:
        from roughsense.cli.map_tiled import write_sparse

        return write_sparse(res, cfg, out, stem, args.layer, compiled, n_compiled)
    cm = res.costmap
    png = out / rf.layer_file(stem, args.layer, ".png")
    if raster_map.can_draw(cm, args.layer):
        figure = lambda: raster_map.write_layer_png(cm, args.layer, png)  # noqa: E731
    else:
        from roughsense.viz.maps import plot_costmap

        figure = lambda: plot_costmap(cm, args.layer, path=png)  # noqa: E731
    # the writers release the GIL for most of their work: on two cores they overlap
    written = write_concurrently(
        [
            lambda: save_costmap(cm, out / rf.map_costmap(stem)),
            lambda: write_costmap_ply(cm, out / rf.layer_file(stem, args.layer, ".ply"), args.layer),
            lambda: save_config(cfg, out / rf.CONFIG),
            figure,
        ]
    )
    written = [written[0], written[2], written[3], written[1]]  # the order they are listed in
    stale = out / rf.map_tiles(stem)  # the block-sparse map of an earlier run of this cloud: replaced
    if stale.is_dir() and (stale / "index.json").is_file():
        import shutil

        shutil.rmtree(stale)
    s = res.summary()
    print(
        f"{res.source}: {s['points']} points ({s['dropped']} dropped), {s['cells']} cells, "
        f"{s['known']} known ({s['filled']} filled from coarse cells, {s['degenerate']} degenerate)"
    )
    if s["known"]:
        print(
            f"V_pc min {s['min']:.3f}  median {s['median']:.3f}  max {s['max']:.3f}   time {s['seconds']:.2f} s"
            + (
                f" (of which {compiled:.1f} s compiling {n_compiled} numba kernel(s), once after an install "
                "or upgrade; 'roughsense warmup' does it ahead)"
                if n_compiled
                else ""
            )
        )
    for w in written:
        print(f"wrote {w}")
    return 0
