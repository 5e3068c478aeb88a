"""The run-folder schema: every file name a run, a map, an evaluation, a demo or a simulation
writes, defined once, and the readers of what is found in such a folder.

``roughsense run`` (:meth:`roughsense.app.pipeline.RunResult.write`) writes into its folder:

==========================  ====================================================================
name                        content
==========================  ====================================================================
:data:`COSTMAP`             ``costmap.npz``: the lossless cost map (:mod:`roughsense.io.costmap_file`)
:data:`MAPS_PNG`            ``maps.png``: V_pc | V_imu observed | V_corrected with the driven path
:data:`CORRECTION_PNG`      ``correction.png``: V_pc | paper | published | V_imu maps and V_imu
                            against V_pc with the corrections (:mod:`roughsense.viz.correction`)
:data:`RLS_PNG`             ``rls.png``: alpha, beta and the observations over time
:data:`COSTMAP_PLY`         ``costmap_v_corrected.ply``: the V_corrected surface
:data:`CELLS`               ``cells.csv``: one row per known cell
:data:`UPDATES`             ``updates.csv``: one row per update
:data:`PREDICTIONS`         ``predictions.csv``: the predictions made at each update
:data:`TRAJECTORY`          ``trajectory.csv``: t, x, y, z of the poses used
:data:`TIMING`              ``timing.csv``: per-block time per update
:data:`CONFIG`              ``config.yaml``: the resolved configuration
:data:`SUMMARY`             ``summary.json``: counts, parameters, problems, ``partial``, ``files``
                            (every file of the run; written last)
:data:`REPORT_HTML`         ``report.html``: everything above in one self-contained page (``roughsense report``)
:func:`eval_file`           ``eval_pairs.csv``, ``eval_error_vs_distance.csv``, ``eval_bands.csv``,
                            ``eval_timing.csv``, ``eval_summary.json``, ``eval_error_vs_distance.png``,
                            ``eval_bands.png`` (:meth:`roughsense.app.evaluate.Evaluation.write`)
==========================  ====================================================================

The run is written into a hidden sibling ``.<folder>.staging-<pid>-<random>`` and put in place of
the folder whole at the end (:func:`roughsense.io.atomic.staged_folder`): the folder holds the
earlier run or the new one, never a mix; an earlier run is replaced only with ``--force``
(:func:`check_run_output`); staging folders of killed runs are removed by the next run. Files
added to a finished run (``roughsense evaluate``'s ``eval_*``, ``roughsense report``'s
:data:`REPORT_HTML`, a live run's tables) go in the same way: the run is restaged (hard links,
:func:`roughsense.io.atomic.restaged`), the files written beside it, the summary rewritten to name
them (:func:`list_in_summary`) and the whole swapped in.

``roughsense map`` writes ``<stem>_costmap.npz`` (:func:`map_costmap`), ``<stem>_<layer>.png`` /
``.ply`` and :data:`CONFIG` (tiled: also :func:`map_tiles` and :func:`map_tile_table`);
``roughsense batch`` one run folder per recording and :data:`FLEET_CSV`, :data:`FLEET_MD`,
:data:`FLEET_JSON`, the pooled ``fleet_eval_*`` files and :data:`FLEET_ERROR_VS_DISTANCE_PNG`; ``roughsense imu`` ``<stem>_v_imu.csv`` / ``.png`` and
:data:`IMU_MAX`; ``roughsense spectrum`` :data:`SPECTRUM_PEAKS`, :data:`NOTCH_BANDS`,
:data:`SPECTRUM_PNG`; ``roughsense calibrate`` :data:`CALIBRATION`. The demo writes per case a
:data:`DEMO_SIM` folder (the simulated bags :data:`SIM_BAG` / :data:`SIM_STATIONARY_BAG` and
:data:`TRUTH_NPZ` / :data:`TRUTH_JSON`), a :data:`DEMO_RUN` run folder, :data:`SPECTRUM_PNG`
and :data:`VPC_VS_TRUTH_PNG`; over all cases :data:`DEMO_SUMMARY_CSV`, :data:`DEMO_SUMMARY_MODELS_CSV`, :data:`DEMO_SUMMARY_MD`,
:data:`DEMO_SUMMARY_JSON` and :data:`ERROR_VS_DISTANCE_PNG`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from roughsense.errors import InputFileError

# -- a run (roughsense run) -----------------------------------------------------------------------
COSTMAP = "costmap.npz"
MAPS_PNG = "maps.png"
CORRECTION_PNG = "correction.png"
RLS_PNG = "rls.png"
COSTMAP_PLY = "costmap_v_corrected.ply"
CELLS = "cells.csv"
UPDATES = "updates.csv"
PREDICTIONS = "predictions.csv"
TRAJECTORY = "trajectory.csv"
TIMING = "timing.csv"
CONFIG = "config.yaml"
SUMMARY = "summary.json"
REPORT_HTML = "report.html"  #: roughsense report: the self-contained HTML report of the run

# -- its evaluation (roughsense evaluate) --------------------------------------------------------
EVAL_PREFIX = "eval"


def eval_file(name: str, prefix: str = EVAL_PREFIX) -> str:
    """``<prefix>_<name>``, e.g. ``eval_file("bands.csv")`` → ``"eval_bands.csv"``."""
    return f"{prefix}_{name}"


# -- other commands --------------------------------------------------------------------------------
CALIBRATION = "calibration.yaml"  #: roughsense calibrate: proposed pc_max / imu_max
IMU_MAX = "imu_max.yaml"  #: roughsense imu: proposed imu_max
SPECTRUM_PEAKS = "spectrum_peaks.csv"  #: roughsense spectrum: the peaks table
NOTCH_BANDS = "notch_bands.yaml"  #: roughsense spectrum: the proposed notch bands
SPECTRUM_PNG = "spectrum.png"  #: roughsense spectrum / demo: stationary vs moving spectra
#: clouds offered beside a cost map (the first one found)
CLOUD_NAMES = ("map.ply", "map.pcd", "cloud_map.ply")


def map_costmap(stem: str) -> str:
    """``roughsense map``'s cost map file of a cloud ``stem``: ``<stem>_costmap.npz``."""
    return f"{stem}_{COSTMAP}"


def layer_file(stem: str, layer: str, suffix: str) -> str:
    """``<stem>_<layer><suffix>`` (``roughsense map`` figures and meshes, ``roughsense imu`` tables)."""
    return f"{stem}_{layer}{suffix}"


def map_tiles(stem: str) -> str:
    """``roughsense map --tile-size``'s tiled cost map folder (:mod:`roughsense.io.costmap_tiles`):
    ``<stem>_costmap.tiles``."""
    return f"{stem}_costmap.tiles"


def map_tile_table(stem: str) -> str:
    """``roughsense map --tile-size``'s table of tiles (points, cells, time, worker): ``<stem>_tiles.csv``."""
    return f"{stem}_tiles.csv"


# -- a fleet of runs (roughsense batch) -----------------------------------------------------------
FLEET_CSV = "fleet.csv"  #: one row per run: counts, alpha, beta, errors per model, problems, worker
FLEET_MD = "fleet.md"  #: the same as a Markdown table, with the pooled evaluation
FLEET_JSON = "fleet.json"  #: what was run (inputs, sweep, labels) and the pooled overall errors
FLEET_EVAL_PREFIX = "fleet_eval"  #: the pooled evaluation over all runs: ``fleet_eval_*`` (eval_file)
FLEET_ERROR_VS_DISTANCE_PNG = "fleet_error_vs_distance.png"  #: pooled error vs distance, per label


# -- simulation and demo ---------------------------------------------------------------------------
SIM_BAG = "run"  #: the simulated run's ROS 2 bag folder (``run.bag`` for ROS 1: :func:`sim_bag`)
SIM_STATIONARY_BAG = "stationary"  #: the wheels spinning in the air
TRUTH_NPZ = "truth.npz"
TRUTH_JSON = "truth.json"
DEMO_SIM = "sim"
DEMO_RUN = "run"
VPC_VS_TRUTH_PNG = "vpc_vs_true_roughness.png"
DEMO_SUMMARY_CSV = "summary.csv"
DEMO_SUMMARY_MODELS_CSV = "summary_models.csv"
DEMO_SUMMARY_MD = "summary.md"
DEMO_SUMMARY_JSON = "summary.json"
ERROR_VS_DISTANCE_PNG = "error_vs_distance.png"


def sim_bag(name: str, fmt: str) -> str:
    """A simulated bag's name: a folder for ROS 2 formats, ``<name>.bag`` for ``ros1``."""
    return f"{name}.bag" if fmt == "ros1" else name


# -- readers ---------------------------------------------------------------------------------------
#: files whose presence makes a folder a run folder (one ``roughsense run`` may replace with --force)
RUN_MARKERS = (SUMMARY, COSTMAP, CONFIG, UPDATES)


def is_run_folder(folder: str | os.PathLike) -> bool:
    """``folder`` holds a run's outputs (one of :data:`RUN_MARKERS`)."""
    p = Path(folder)
    return p.is_dir() and any((p / n).is_file() for n in RUN_MARKERS)


def check_run_output(folder: str | os.PathLike, force: bool = False) -> None:
    """Refuse (:class:`~roughsense.errors.RunError`) a run's output folder that would lose data:
    a file, a non-empty folder that is not a run folder, or (without ``force``) an earlier run.
    An absent or empty folder is fine."""
    from roughsense.errors import RunError

    p = Path(folder)
    if p.exists() and not p.is_dir():
        raise RunError(f"output {p} exists and is not a folder: choose another -o")
    if not p.is_dir() or not any(c for c in p.iterdir() if not c.name.startswith(".")):
        return
    if not is_run_folder(p):
        raise RunError(
            f"output folder {p} is not empty and holds no run ({SUMMARY}): choose a new or empty folder"
        )
    if not force:
        raise RunError(f"output folder {p} holds an earlier run: --force to replace it, or choose another -o")


def list_in_summary(folder: str | os.PathLike) -> Path | None:
    """Rewrite ``folder``'s :data:`SUMMARY` (atomically, last) so that its ``files`` names every
    file of the folder, e.g. after files were added to a run (its evaluation, a live run's
    tables); None (nothing written) if the folder holds no summary."""
    import json

    from roughsense.io.atomic import atomic_write_text

    p = Path(folder) / SUMMARY
    if not p.is_file():
        return None
    summary = json.loads(p.read_text())
    summary["files"] = sorted(c.name for c in Path(folder).iterdir() if not c.name.startswith("."))
    return atomic_write_text(p, json.dumps(summary, indent=2))


def find_costmap(folder: str | os.PathLike) -> Path:
    """The cost map of a folder: :data:`COSTMAP` (a run) or the one ``*costmap*.npz`` (a map)."""
    p = Path(folder)
    cand = [p / COSTMAP] if (p / COSTMAP).is_file() else sorted(p.glob("*costmap*.npz"))
    if not cand:
        why = ""
        try:  # a run stopped before its first update: its summary says why
            summary = json.loads((p / SUMMARY).read_text())
            if isinstance(summary, dict) and summary.get("partial") and summary.get("reason"):
                why = f"; it is a partial run: {' '.join(str(summary['reason']).split())[:200]}"
        except (OSError, ValueError):
            pass
        raise InputFileError(f"folder {p} holds no cost map (expected {COSTMAP} or *_{COSTMAP}){why}")
    if len(cand) > 1:
        raise InputFileError(
            f"folder {p} holds several cost maps ({', '.join(c.name for c in cand)}): name the one to use"
        )
    return cand[0]


def find_cloud(folder: str | os.PathLike) -> Path | None:
    """The first of :data:`CLOUD_NAMES` present in ``folder``, else None."""
    for name in CLOUD_NAMES:
        if (Path(folder) / name).is_file():
            return Path(folder) / name
    return None


def trajectory_xyz(df) -> np.ndarray | None:
    """x, y, z [m] (n, 3) of a trajectory table with columns x, y[, z] (z = NaN if absent);
    None without x or y."""
    if not {"x", "y"} <= set(df.columns):
        return None
    z = df["z"].to_numpy(np.float64) if "z" in df.columns else np.full(len(df), np.nan)
    return np.column_stack([df["x"].to_numpy(np.float64), df["y"].to_numpy(np.float64), z])


def read_trajectory(path: str | os.PathLike) -> np.ndarray:
    """x, y, z [m] (n, 3) of a trajectory CSV (:data:`TRAJECTORY`) with columns t, x, y[, z]
    (z = NaN if absent)."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"trajectory file {p} does not exist")
    try:
        df = pd.read_csv(p)
    except Exception as e:  # pandas parser errors on a damaged file
        raise InputFileError(f"{p} is not a readable CSV: {e}") from None
    xyz = trajectory_xyz(df)
    if xyz is None:
        missing = [c for c in ("x", "y") if c not in df.columns]
        raise InputFileError(f"{p}: missing column(s) {', '.join(missing)} (expected t, x, y, z)")
    return xyz


__all__ = [
    "COSTMAP",
    "MAPS_PNG",
    "CORRECTION_PNG",
    "RLS_PNG",
    "COSTMAP_PLY",
    "CELLS",
    "UPDATES",
    "PREDICTIONS",
    "TRAJECTORY",
    "TIMING",
    "CONFIG",
    "SUMMARY",
    "EVAL_PREFIX",
    "eval_file",
    "CALIBRATION",
    "IMU_MAX",
    "SPECTRUM_PEAKS",
    "NOTCH_BANDS",
    "SPECTRUM_PNG",
    "CLOUD_NAMES",
    "map_costmap",
    "layer_file",
    "SIM_BAG",
    "SIM_STATIONARY_BAG",
    "TRUTH_NPZ",
    "TRUTH_JSON",
    "DEMO_SIM",
    "DEMO_RUN",
    "VPC_VS_TRUTH_PNG",
    "DEMO_SUMMARY_CSV",
    "DEMO_SUMMARY_MODELS_CSV",
    "DEMO_SUMMARY_MD",
    "DEMO_SUMMARY_JSON",
    "ERROR_VS_DISTANCE_PNG",
    "sim_bag",
    "RUN_MARKERS",
    "is_run_folder",
    "check_run_output",
    "list_in_summary",
    "find_costmap",
    "find_cloud",
    "read_trajectory",
    "trajectory_xyz",
]
