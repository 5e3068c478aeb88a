"""The outputs of a run whose global cost map is block-sparse (a drive whose rectangle is too
large for one grid: :mod:`roughsense.core.mapstore`): the map is written as the tiles folder the
``map`` command writes for a block-sparse map (``run_costmap.tiles``, one tile per block; ``view``
and ``export`` read the region of its known cells, or say why not), the cells table from the
blocks, the figure of its main part and the PLY of every block with a known cell. The logs,
trajectory, timing and config are written as for a dense run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from roughsense.core.blocks import BlockCostMap

#: the tiles folder of a block-sparse run (:func:`roughsense.io.runfolder.map_tiles` of "run")
RUN_TILES_STEM = "run"


def known_counts(bcm: BlockCostMap, imu_only: bool = False) -> tuple[int, int]:
    """(cells known, cells observed) over the blocks."""
    layer = "v_imu" if imu_only else "v_pc"
    known = sum(int(np.isfinite(b[layer]).sum()) for b in bcm.blocks.values())
    obs = sum(int(np.nansum(b["observed"])) for b in bcm.blocks.values())
    return known, obs


def cells_table(bcm: BlockCostMap, imu_only: bool = False):
    """One row per known cell of every block (the columns of a dense run's ``cells.csv``; ``row``
    and ``col`` within the block's rectangle replaced by those of the whole rectangle)."""
    import pandas as pd

    layer = "v_imu" if imu_only else "v_pc"
    g = bcm.geometry
    parts = []
    for b in bcm.blocks.values():
        df = b.to_dataframe(known_only=layer)
        if len(df):
            df["row"] = df["ky"] - g.index0[1]
            df["col"] = df["kx"] - g.index0[0]
            parts.append(df)
    if not parts:
        return None
    return pd.concat(parts, ignore_index=True).sort_values(["ky", "kx"], kind="stable").reset_index(drop=True)


def write_sparse_map(res, out: Path, plots: bool, meta: dict) -> list[Path]:
    """The cost map outputs of the block-sparse run ``res`` (a RunResult) into ``out``."""
    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import atomic_write_text
    from roughsense.io.costmap_tiles import TiledCostMap, save_block_costmap, write_tiles_ply

    bcm: BlockCostMap = res.costmap
    bcm.meta.update(meta)
    folder = save_block_costmap(bcm, out / rf.map_tiles(RUN_TILES_STEM), {"run": True})
    w = [folder]
    cells = cells_table(bcm, res.imu_only)
    if cells is not None:
        w.append(atomic_write_text(out / rf.CELLS, cells.to_csv(index=False)))
    if plots:
        from roughsense.viz.sparse_map import plot_tiled_costmap

        layer = "v_imu" if res.imu_only else "v_corrected"
        tm = TiledCostMap(folder)
        w.append(plot_tiled_costmap(tm, layer, out / rf.MAPS_PNG))
        if tm.known_tiles():
            try:
                w.append(write_tiles_ply(tm, out / rf.layer_file("costmap", layer, ".ply"), layer))
            except Exception as e:  # noqa: BLE001 - a map with no heights yet: keep the others
                res.problems.append(f"costmap_{layer}.ply not written: {e}")
    return w


def write_sparse_run(res, out: Path, plots: bool) -> list[Path]:
    """Every output of the block-sparse run ``res`` into ``out`` (what ``RunResult.write`` writes
    for a dense run, with the tiles folder for ``costmap.npz``), the summary last."""
    import json

    from roughsense.io import runfolder as rf
    from roughsense.io.atomic import atomic_write_text
    from roughsense.io.config_file import save_config

    est = res.estimator
    w = [
        save_config(res.cfg, out / rf.CONFIG),
        res._log_csv("updates", out / rf.UPDATES),
        res._log_csv("predictions", out / rf.PREDICTIONS),
        atomic_write_text(out / rf.TRAJECTORY, res.trajectory.to_csv(index=False)),
        atomic_write_text(out / rf.TIMING, res.timing.to_csv(index=False)),
    ]
    meta = {"source": res.source, "partial": res.partial, "alpha": est.rls.alpha, "beta": est.rls.beta}
    w.extend(write_sparse_map(res, out, plots, meta))
    if plots and len(est.updates) and not res.imu_only:
        from roughsense.viz.maps import plot_rls

        w.append(plot_rls(res.updates, out / rf.RLS_PNG))
    summary = res.summary()
    summary["files"] = sorted({p.name for p in w} | {rf.SUMMARY})
    w.append(atomic_write_text(out / rf.SUMMARY, json.dumps(summary, indent=2)))
    return w


__all__ = ["RUN_TILES_STEM", "cells_table", "known_counts", "write_sparse_map", "write_sparse_run"]
