"""``roughsense map --whole --tile-size M [--workers N | --scheduler ADDRESS]``: the tiled branch
of :mod:`roughsense.cli.map_cmd` (a map larger than memory, fitted tile by tile on Dask)."""

from __future__ import annotations

from pathlib import Path


def run_tiled(args) -> int:
    from roughsense.app.tiles import map_tiled
    from roughsense.config import load_config
    from roughsense.errors import ArgumentError

    if args.pose:
        raise ArgumentError("--tile-size / --workers / --scheduler tile the whole map: not with --pose")
    cfg = load_config(args.config)
    out = Path(args.output)
    res = map_tiled(
        args.map,
        cfg,
        outdir=out,
        tile_size=64.0 if args.tile_size is None else args.tile_size,
        workers=args.workers,
        scheduler=args.scheduler,
        engine=args.engine,
    )
    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import atomic_write_text
    from roughsense.io.config_file import save_config
    from roughsense.viz.maps import plot_costmap

    stem = Path(args.map).stem
    written = [res.tiles_path, save_config(cfg, out / rf.CONFIG)]
    written.append(atomic_write_text(out / rf.map_tile_table(stem), res.tiles.to_csv(index=False)))
    cm = res.costmap
    if cm is not None:
        from roughsense.io.costmap_file import save_costmap
        from roughsense.io.costmap_ply import write_costmap_ply

        written.append(save_costmap(cm, out / rf.map_costmap(stem)))
        written.append(plot_costmap(cm, args.layer, path=out / rf.layer_file(stem, args.layer, ".png")))
        written.append(write_costmap_ply(cm, out / rf.layer_file(stem, args.layer, ".ply"), args.layer))
    else:
        from roughsense.io.costmap_tiles import TiledCostMap
        from roughsense.viz.sparse_map import plot_tiled_costmap

        tm = TiledCostMap(res.tiles_path)
        written.append(
            plot_tiled_costmap(tm, args.layer, out / rf.layer_file(stem, f"{args.layer}_overview", ".png"))
        )
    s = res.summary()
    g = res.geometry
    print(
        f"{res.source}: {s['points']} points ({s['dropped']} dropped), {s['cells']} cells "
        f"({g.nx} x {g.ny}), {s['known']} known ({s['filled']} filled from coarse cells, "
        f"{s['degenerate']} degenerate); {s['tiles']} tiles of {res.tile_cells} x {res.tile_cells} cells "
        f"in {s['seconds']:.1f} s"
    )
    if cm is None:
        print(
            f"the map has more than the cells merged into one file: the tiled cost map {res.tiles_path.name} "
            "is the result (view / export read the region of its known cells); the PNG draws its main part"
        )
    elif s.get("known"):
        print(f"V_pc min {s['min']:.3f}  median {s['median']:.3f}  max {s['max']:.3f}")
    for w in written:
        print(f"wrote {w}")
    return 0


def write_sparse(
    res, cfg, out: Path, stem: str, layer: str, compiled: float = 0.0, n_compiled: int = 0
) -> int:
    """The outputs of a block-sparse ``map`` result (:class:`~roughsense.core.blocks.BlockCostMap`):
    the tiles folder (one tile per block), the config, the PNG of its main part and the PLY of
    every block with a known cell; prints the summary."""
    from roughsense.io import runfolder as rf
    from roughsense.io.config_file import save_config
    from roughsense.io.costmap_tiles import TiledCostMap, save_block_costmap, write_tiles_ply
    from roughsense.viz.sparse_map import plot_tiled_costmap

    bcm = res.costmap
    folder = save_block_costmap(bcm, out / rf.map_tiles(stem))
    tm = TiledCostMap(folder)
    written = [folder, save_config(cfg, out / rf.CONFIG)]
    written.append(plot_tiled_costmap(tm, layer, out / rf.layer_file(stem, layer, ".png")))
    if tm.known_tiles():
        written.append(write_tiles_ply(tm, out / rf.layer_file(stem, layer, ".ply"), layer))
    s = res.summary()
    g = bcm.geometry
    x0, x1, y0, y1 = g.extent
    print(
        f"{res.source}: {s['points']} points ({s['dropped']} dropped), {s['cells']:.3g} cells in the "
        f"{x1 - x0:.0f} m x {y1 - y0:.0f} m rectangle, {s['known']} known ({s['filled']} filled from coarse cells, "
        f"{s['degenerate']} degenerate)"
    )
    print(
        f"block-sparse: the rectangle is too large for one grid ({g.nx} x {g.ny} cells); {bcm.n_blocks} blocks "
        f"of {bcm.block_cells} x {bcm.block_cells} cells hold the points ({bcm.stored_cells} cells stored, "
        f"{len(tm.groups())} part(s) with known cells)"
    )
    if s["known"]:
        print(
            f"V_pc min {s['min']:.3f}  median {s['median']:.3f}  max {s['max']:.3f}   time {s['seconds']:.2f} s"
            + (f" (of which {compiled:.1f} s compiling {n_compiled} numba kernel(s))" if n_compiled else "")
        )
    # a dense map of an earlier run of this cloud: replaced (view / export would read it first)
    (out / rf.map_costmap(stem)).unlink(missing_ok=True)
    for w in written:
        print(f"wrote {w}")
    return 0
