"""Whole-map cost maps of clouds larger than memory: read in chunks, routed to tiles of the cell
lattice, one Dask task per tile, merged into the map one process would have made.

    >>> res = map_tiled("site.laz", cfg, tile_size=64.0, workers=2, outdir="out/")
    >>> res.tiles_path            # out/site_costmap.tiles: the tiled cost map (index.json + tiles)
    >>> res.costmap               # the merged CostMap (None when the map is too large to merge)

How, and why the result is the one-process map, cell by cell and bit for bit:

1. **Route** (one task per chunk of ``chunk_points`` points of the file, read by range:
   :mod:`roughsense.io.chunked`): each finite point goes to the tile of its cell, ``(kx, ky) =
   floor((x, y) / resolution)`` as :class:`~roughsense.core.cells.CellCloud` bins it; tile
   ``(tx, ty) = floor((kx, ky) / T)``. A chunk writes one piece per tile it touches into a scratch
   folder, in file order. The tile edge ``T`` (cells) is ``tile_size / resolution`` rounded up to a
   multiple of ``grid.coarse_factor``, so a coarse fill cell (the only fit that reaches beyond its
   own cell) never straddles two tiles: every fit of a tile sees exactly the points the whole-map
   fit sees. No halo is needed: a cell's plane fit uses its own points only (the height cut of the
   whole-map mode is relative to the cell's own lowest point), and the RANSAC generator is seeded
   per cell from its keys.
2. **Fit** (one task per tile with points): the pieces concatenated in chunk order (so each cell's
   points keep the file's order, which the stable counting sort of ``CellCloud`` keeps too), then
   :func:`~roughsense.core.roughness.compute_roughness` on the tile's cells inside the whole-map
   rectangle; the tile is written as one file of the tiled format
   (:mod:`roughsense.io.costmap_tiles`) and only its counts travel back.
3. **Merge**: the index of the tiled map (the whole-map geometry from the key bounds of every
   chunk, the status counts summed; tiles without points are empty cells), and, when the map has
   at most ``merge_max_cells`` cells, the merged :class:`~roughsense.core.costmap.CostMap`.

Memory: the client holds no points, only counts; a worker holds one chunk while routing (about
100 bytes a point) and one tile while fitting (about 80 bytes a point of the tile); the merged map
is 4 bytes a cell and layer. The scratch pieces (24 bytes a point) are written beside the output
(``<tiles>/.parts``, removed at the end): with a remote cluster the output folder must be on
storage every worker sees. Reading an ASCII or compressed-PCD cloud cannot be done by range: it is
read whole by the client (a warning says so).
"""

from __future__ import annotations

import math
import os
import shutil
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.config import Config
from roughsense.core.blocks import empty_cell_values
from roughsense.core.cells import implausible
from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import ArgumentError, PointCloudError

#: merged maps up to this many cells (4 bytes a cell and layer: 11 layers, 176 MB)
MERGE_MAX_CELLS = 4_000_000


def tile_cells_for(tile_size: float, cfg: Config) -> int:
    """The tile edge [cells]: ``tile_size`` [m] over the resolution, rounded up to a multiple of
    the coarse fill factor (a coarse cell never straddles two tiles)."""
    if not (tile_size > 0 and math.isfinite(tile_size)):
        raise ArgumentError(f"--tile-size {tile_size}: expected a tile edge > 0 m")
    g = cfg.grid
    f = int(g.coarse_factor) if g.fill_from_coarse else 1
    cells = max(1, math.ceil(tile_size / g.resolution - 1e-9))
    return max(f, f * math.ceil(cells / f))


# ------------------------------------------------------------------------------- worker tasks
def route_chunk(
    src, start: int, stop: int, chunk: int, resolution: float, tile_cells: int, parts: str
) -> dict:
    """Task: read points ``[start, stop)`` of ``src`` (a :class:`~roughsense.io.chunked.ChunkedCloud`),
    write each tile's points (file order) to ``parts/c<chunk>_<tx>_<ty>.npy``; return the counts."""
    from roughsense.app.cluster import peak_rss_mb

    pts, dropped = src.read(start, stop)
    bad = implausible(pts)  # beyond 1e8 m: not a location (a bit-flipped float), dropped and counted
    far = int(bad.sum())
    if far:
        pts = pts[~bad]
    out: dict = {
        "chunk": chunk,
        "n": int(pts.shape[0]),
        "dropped": dropped + far,
        "far": far,
        "bounds": None,
        "pieces": {},
    }
    if pts.shape[0] == 0:
        return out
    kx = np.floor(pts[:, 0] / resolution).astype(np.int64)
    ky = np.floor(pts[:, 1] / resolution).astype(np.int64)
    out["bounds"] = (int(kx.min()), int(ky.min()), int(kx.max()), int(ky.max()))
    tx = np.floor_divide(kx, tile_cells)
    ty = np.floor_divide(ky, tile_cells)
    del kx, ky
    tx0, ty0 = int(tx.min()), int(ty.min())
    w = int(tx.max()) - tx0 + 1
    tid = (ty - ty0) * w + (tx - tx0)
    del tx, ty
    order = np.argsort(tid, kind="stable")  # by tile, file order within a tile
    ts = tid[order]
    cuts = np.flatnonzero(np.diff(ts)) + 1
    d = Path(parts)
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, ts.size]):
        t = int(ts[a])
        key = (tx0 + t % w, ty0 + t // w)
        f = d / f"c{chunk:06d}_{key[0]}_{key[1]}.npy"
        np.save(f, pts[order[a:b]])
        out["pieces"][key] = (str(f), int(b - a))
    out["peak_rss_mb"] = peak_rss_mb()
    return out


def fit_tile(
    tx: int,
    ty: int,
    pieces: list,
    geometry: dict,
    cfg: Config,
    engine: str | None,
    tiles_dir: str,
    keep_parts: bool = False,
) -> dict:
    """Task: the roughness of one tile's cells from its pieces (in chunk order); writes the tile
    file of the tiled format and returns its status counts, points, time and worker."""
    from roughsense.app.cluster import peak_rss_mb, worker_name
    from roughsense.core.roughness import compute_roughness
    from roughsense.io.costmap_tiles import tile_info, write_tile

    t0 = time.perf_counter()
    n = sum(int(c) for _, c in pieces)
    pts = np.empty((n, 3))
    k = 0
    for f, c in pieces:
        pts[k : k + c] = np.load(f, allow_pickle=False)
        k += c
    g = GridGeometry.from_dict(geometry)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # degenerate cells: counted in the stats, said once by the client
        rough = compute_roughness(pts, cfg, geometry=g, engine=engine)
    del pts
    cm = rough.to_costmap()
    path = write_tile(tiles_dir, tx, ty, cm)
    if not keep_parts:
        for f, _ in pieces:
            Path(f).unlink(missing_ok=True)
    return {
        "tx": tx,
        "ty": ty,
        "file": str(path),
        "info": tile_info(cm, n),
        "points": n,
        **rough.stats,
        "seconds": time.perf_counter() - t0,
        "worker": worker_name(),
        "peak_rss_mb": peak_rss_mb(),
    }


# ------------------------------------------------------------------------------------- client
@dataclass
class TiledMapResult:
    """A tiled whole-map run: the tiled cost map folder, the merged map (or None), the counts."""

    tiles_path: Path
    geometry: GridGeometry
    tile_cells: int
    n_points: int
    n_dropped: int
    stats: dict
    seconds: float
    source: str
    tiles: object  #: pandas DataFrame, one row per tile (points, cells, known, seconds, worker, peak RSS)
    costmap: CostMap | None = None
    meta: dict = field(default_factory=dict)
    reader: str = ""
    timing: dict = field(
        default_factory=dict
    )  #: seconds of each phase: route, fit, merge (index, merged map)

    def summary(self) -> dict:
        s: dict = {"points": self.n_points, "dropped": self.n_dropped, "seconds": round(self.seconds, 3)}
        s.update(self.stats)
        s["tiles"] = len(self.tiles)
        if self.costmap is not None:
            s.update(self.costmap.summary("v_pc"))
        return s


def map_tiled(
    source: str | os.PathLike,
    cfg: Config | None = None,
    outdir: str | os.PathLike = "roughsense-map",
    tile_size: float = 64.0,
    client=None,
    workers: int | None = None,
    scheduler: str | None = None,
    chunk_points: int = 1_000_000,
    engine: str | None = None,
    merge: bool | None = None,
    merge_max_cells: int = MERGE_MAX_CELLS,
    progress: bool | None = None,
    keep_parts: bool = False,
) -> TiledMapResult:
    """The whole-map V_pc cost map of a cloud file, tiled on a Dask cluster (see the module doc).

    Writes ``outdir/<stem>_costmap.tiles`` (the tiled cost map); returns the merged map in
    ``result.costmap`` when ``merge`` (default: the map has at most ``merge_max_cells`` cells).
    ``client`` / ``workers`` / ``scheduler``: :func:`roughsense.app.cluster.cluster_client`."""
    from roughsense.io import runfolder as rf
    from roughsense.io.chunked import chunked_cloud

    cfg = cfg or Config()
    t0 = time.perf_counter()
    if engine is not None:
        from roughsense.core.roughness import get_engine

        get_engine(engine)
    if chunk_points < 1:
        raise ArgumentError(f"chunk_points = {chunk_points}: expected >= 1")
    T = tile_cells_for(tile_size, cfg)
    res_m = cfg.grid.resolution
    src = chunked_cloud(source)
    name = str(src.path)
    if src.reader == "whole":
        warnings.warn(
            f"{name}: this encoding cannot be read in chunks: read whole (binary PLY / PCD, .npy, LAS or "
            "LAZ are read by range)",
            stacklevel=2,
        )
    out = Path(outdir)
    final = out / rf.map_tiles(Path(source).stem)
    # the tiles are written into a hidden staging folder beside it, put in place of an earlier
    # tiled map only once complete: a failed or interrupted run leaves the earlier one as it was
    from roughsense.io.atomic import commit_folder, make_staging

    tiles_dir = make_staging(final)
    try:
        res = _map_tiles(
            src,
            name,
            tiles_dir,
            cfg,
            T,
            res_m,
            engine,
            chunk_points,
            client,
            workers,
            scheduler,
            keep_parts,
            progress,
            t0,
        )
        commit_folder(tiles_dir, final)
    except BaseException:
        shutil.rmtree(tiles_dir, ignore_errors=True)
        raise
    res.tiles_path = final
    if merge or (merge is None and res.geometry.size <= merge_max_cells):
        from roughsense.io.costmap_tiles import TiledCostMap

        res.costmap = TiledCostMap(final).read()
    res.seconds = time.perf_counter() - t0
    res.timing["merge"] = time.perf_counter() - t0 - res.timing["route"] - res.timing["fit"]
    return res


def _map_tiles(
    src,
    name,
    tiles_dir,
    cfg,
    T,
    res_m,
    engine,
    chunk_points,
    client,
    workers,
    scheduler,
    keep_parts,
    progress,
    t0,
):
    """Route, fit and index the tiles into ``tiles_dir`` (the staging folder of map_tiled)."""
    from roughsense.app.cluster import cluster_client
    from roughsense.app.progress import bar
    from roughsense.io.costmap_tiles import tile_geometry, write_index

    parts = tiles_dir / ".parts"
    parts.mkdir(parents=True)
    ranges = src.ranges(chunk_points)
    routed: list[dict] = []
    fitted: list[dict] = []
    try:
        with cluster_client(client, workers, scheduler) as c:
            # 1. route: one task per chunk (a whole-read cloud is routed here: it is in memory already)
            with bar(total=src.n_points, desc="route", unit="pt", show=progress, unit_scale=True) as pb:
                if src.reader == "whole":
                    for i, (a, b) in enumerate(ranges):
                        routed.append(route_chunk(src, a, b, i, res_m, T, str(parts)))
                        pb.update(b - a)
                else:
                    from distributed import as_completed

                    futs = {
                        c.submit(route_chunk, src, a, b, i, res_m, T, str(parts), pure=False): b - a
                        for i, (a, b) in enumerate(ranges)
                    }
                    for f in as_completed(futs):
                        routed.append(_result(f, f"reading points of {name}"))
                        pb.update(futs[f])
                        f.release()
            routed.sort(key=lambda r: r["chunk"])
            n_points = sum(r["n"] for r in routed)
            n_dropped = sum(r["dropped"] for r in routed)
            bounds = [r["bounds"] for r in routed if r["bounds"] is not None]
            if not bounds:
                raise PointCloudError(
                    f"point cloud {name} has no finite points ({n_dropped} NaN/inf dropped)"
                )
            whole = GridGeometry.from_keys(
                min(b[0] for b in bounds),
                min(b[1] for b in bounds),
                max(b[2] for b in bounds),
                max(b[3] for b in bounds),
                res_m,
                cfg.grid.frame,
            )
            pieces: dict[tuple[int, int], list] = {}
            for r in routed:  # chunk order
                for key, piece in r["pieces"].items():
                    pieces.setdefault(key, []).append(piece)
            t_route = time.perf_counter()
            # 2. fit: one task per tile with points
            from distributed import as_completed

            with bar(total=n_points, desc="tiles", unit="pt", show=progress, unit_scale=True) as pb:
                futs = {}
                for (tx, ty), ps in sorted(pieces.items()):
                    g = tile_geometry(tx, ty, T, whole)
                    assert g is not None  # a tile with points meets the rectangle of every point
                    f = c.submit(
                        fit_tile, tx, ty, ps, g.to_dict(), cfg, engine, str(tiles_dir), keep_parts, pure=False
                    )
                    futs[f] = sum(n for _, n in ps)
                for f in as_completed(futs):
                    fitted.append(_result(f, f"a tile of {futs[f]} points"))
                    pb.update(futs[f])
                    f.release()
    finally:
        if not keep_parts:
            shutil.rmtree(parts, ignore_errors=True)
    t_fit = time.perf_counter()
    fitted.sort(key=lambda r: (r["ty"], r["tx"]))
    stats = _merged_stats(fitted, whole)
    if stats["degenerate"]:
        warnings.warn(
            f"{stats['degenerate']} cell(s) are degenerate (their points do not span a plane, e.g. "
            f"collinear): left unknown",
            stacklevel=2,
        )
    if stats["known"] == 0:
        raise PointCloudError(
            f"{name}: no cell could be fitted ({stats['cells']} cells: {stats['sparse']} with fewer than "
            f"{cfg.grid.min_points} points, {stats['degenerate']} degenerate (collinear points), "
            f"{stats['empty']} empty)"
        )
    meta = {
        "source": name,
        "mode": "whole",
        "pose": None,
        "engine": engine or cfg.roughness.engine,
        "pc_max": cfg.roughness.pc_max,
        **stats,
    }
    fill = empty_cell_values(cfg)
    made = {
        "route_s": round(t_route - t0, 3),
        "fit_s": round(t_fit - t_route, 3),
        "tile_size_m": T * res_m,
        "chunk_points": chunk_points,
        "points": n_points,
        "dropped": n_dropped,
        "reader": src.reader,
    }
    import pandas as pd

    far = sum(r.get("far", 0) for r in routed)
    if far:
        from roughsense.core.cells import MAX_COORD_M

        warnings.warn(
            f"{name}: dropped {far} points with a coordinate beyond ±{MAX_COORD_M:.0e} m (not a location on "
            "Earth: a corrupt value, e.g. a bit-flipped float)",
            stacklevel=2,
        )
    info = {(r["tx"], r["ty"]): r["info"] for r in fitted}
    write_index(tiles_dir, whole, T, list(fill), fill, list(info), meta, made, info)
    table = pd.DataFrame(
        [
            {k: r[k] for k in ("tx", "ty", "points", "cells", "known", "seconds", "worker", "peak_rss_mb")}
            for r in fitted
        ]
    )
    res = TiledMapResult(
        tiles_dir, whole, T, n_points, n_dropped, stats, 0.0, name, table, meta=meta, reader=src.reader
    )
    res.timing = {"route": t_route - t0, "fit": t_fit - t_route}
    return res


def _result(fut, what: str):
    """A task's result; a worker process that died running it is a RunError saying so (package
    errors raised by the task reach the caller as they are)."""
    from roughsense.errors import RoughSenseError, RunError

    try:
        return fut.result()
    except RoughSenseError:
        raise
    except Exception as e:
        if type(e).__name__ == "KilledWorker":
            raise RunError(
                f"tiled map: the worker process running {what} died (killed, or out of memory: use a "
                "smaller --tile-size, or fewer --workers for more memory each)"
            ) from None
        raise


def _merged_stats(fitted: list[dict], whole: GridGeometry) -> dict:
    """The status counts of the whole map: the tiles' summed, the cells of no tile empty."""
    keys = ("cells", "known", "ok", "filled", "empty", "sparse", "degenerate")
    s = {k: int(sum(r[k] for r in fitted)) for k in keys}
    s["empty"] += whole.size - s["cells"]
    s["cells"] = whole.size
    return s


def map_cloud_file(source, cfg: Config | None = None, pose=None, engine=None, progress=None):
    """:func:`roughsense.app.mapping.map_cloud` of a file, LAS / LAZ included (read whole with
    :func:`roughsense.io.las.read_las`; every other format as ``map_cloud`` reads it)."""
    from roughsense.app.mapping import map_cloud
    from roughsense.io.las import LAS_SUFFIXES, read_las

    if isinstance(source, np.ndarray) or Path(source).suffix.lower() not in LAS_SUFFIXES:
        return map_cloud(source, cfg, pose=pose, engine=engine, progress=progress)
    t0 = time.perf_counter()
    cf = read_las(source)
    res = map_cloud(cf.points, cfg, pose=pose, engine=engine, progress=progress)
    res.source = str(cf.path)
    res.n_dropped = cf.n_dropped
    res.costmap.meta["source"] = str(cf.path)
    res.seconds = time.perf_counter() - t0
    return res


__all__ = [
    "MERGE_MAX_CELLS",
    "TiledMapResult",
    "empty_cell_values",
    "fit_tile",
    "map_cloud_file",
    "map_tiled",
    "route_chunk",
    "tile_cells_for",
]
