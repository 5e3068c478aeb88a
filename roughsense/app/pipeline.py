"""Replay a recorded run through the :class:`~roughsense.core.estimator.Estimator`, time it, show
progress, and write every output.

    >>> from roughsense.app.pipeline import run_bag
    >>> result = run_bag("run_0.3ms.mcap", cfg, outdir="out/")   # or run_records(records, cfg)
    >>> result.costmap["v_corrected"], result.updates, result.timing

Outputs of :meth:`RunResult.write` (names: :mod:`roughsense.io.runfolder`; staged in a hidden folder
beside the output folder and put in its place whole at the end, so the folder holds either the
earlier run or this one, never a mix; modes follow the umask): ``costmap.npz`` (all layers, cut to the known area + 1 m), ``maps.png`` (V_pc | V_imu observed | V_corrected
with the driven path), ``correction.png`` (V_pc, the paper's and the published correction and
V_imu on one scale, and V_imu against V_pc with both corrections), ``rls.png`` (alpha, beta and
the observations over time),
``costmap_v_corrected.ply``, ``cells.csv`` (known cells), ``updates.csv`` (one row per update),
``predictions.csv`` (the predictions made at each update for the cells around the rover: the
input of :mod:`roughsense.app.evaluate`), ``trajectory.csv``, ``timing.csv`` (per-block time per update,
like the paper's Table I), ``config.yaml`` (resolved) and ``summary.json`` (written last; its
``files`` names every file of the run). A run stopped by
Ctrl-C or by an error midway still writes all of these for what was processed, with
``"partial": true`` and the reason in ``summary.json``.

Memory stays flat over a long replay: with an output folder, the update and prediction logs
stream to append-only CSV parts in a hidden staging folder beside it while the run goes
(:class:`~roughsense.io.logspool.LogSpool`, at most 256 updates in memory) and are copied into
the run folder at the end (``run_records(..., spool=FOLDER)`` does the same for a record stream);
the spool is removed once the outputs are written (the result's tables are then read from them).
``benchmarks/bench_soak.py`` measures it over a 1-hour simulated replay.

A bag with IMU and poses but no ``PointCloud2`` topic runs **IMU-only** (``RunResult.imu_only``):
no prediction is possible, so the map holds the observed V_imu of each cell along the driven path
(heights from the poses); ``maps.png`` shows it, ``costmap_v_imu.ply`` replaces the corrected
mesh, ``cells.csv`` lists the observed cells, and ``correction.png`` / ``rls.png`` (which compare
a prediction with its observations) are not written. ``summary.json`` says so.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.config import Config
from roughsense.core.costmap import CostMap
from roughsense.core.estimator import Estimator
from roughsense.errors import RunError
from roughsense.io import runfolder as rf
from roughsense.io.atomic import atomic_write_text
from roughsense.io.config_file import save_config
from roughsense.io.costmap_file import save_costmap, to_jsonable
from roughsense.io.runfolder import check_run_output


@dataclass
class RunResult:
    """What a replayed run produced. Tables are pandas DataFrames."""

    estimator: Estimator
    cfg: Config
    source: str = ""
    partial: bool = False
    reason: str = ""
    seconds: float = 0.0
    problems: list[str] = field(default_factory=list)
    written: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  #: what the bag reader chose (topics, sources, frames)

    @property
    def imu_only(self) -> bool:
        """No LiDAR: observed V_imu along the path, no prediction."""
        return self.estimator.observe_only

    @property
    def costmap(self) -> CostMap:
        return self.estimator.costmap

    @property
    def updates(self):
        return self.estimator.update_table()

    @property
    def predictions(self):
        return self.estimator.prediction_table()

    @property
    def trajectory(self):
        return self.estimator.trajectory_table()

    @property
    def timing(self):
        return self.estimator.timing_table()

    @property
    def cells(self):
        if self.estimator.sparse:  # block-sparse (a drive too large for one grid)
            from roughsense.app.sparse_run import cells_table

            return cells_table(self.costmap, self.imu_only)
        if not self.costmap.geometry.size:
            return None
        return self.costmap.to_dataframe(known_only="v_imu" if self.imu_only else "v_pc")

    def summary(self) -> dict:
        est = self.estimator
        cm = est.costmap
        if est.sparse:
            from roughsense.app.sparse_run import known_counts

            known, obs = known_counts(cm)
        else:
            obs = int(np.nansum(cm["observed"])) if cm.geometry.size else 0
            known = int(np.isfinite(cm["v_pc"]).sum()) if cm.geometry.size else 0
        tim = self.timing
        return to_jsonable(
            {
                "source": self.source,
                "partial": self.partial,
                "reason": self.reason,
                "seconds": round(self.seconds, 3),
                "records": est.counts,
                "updates": len(est.updates),
                "cells_known": known,
                "cells_observed": obs,
                "alpha": est.rls.alpha,
                "beta": est.rls.beta,
                "timing_mean_us": {r.block: r.mean_us for r in tim.itertuples()},
                "problems": self.problems[:200],
                "n_problems": len(self.problems),
                "imu_only": self.imu_only,
                "prediction": (
                    "none: the bag has no PointCloud2 topic, so no V_pc could be predicted; the map "
                    "holds the observed V_imu of the cells along the driven path"
                    if self.imu_only
                    else "V_pc from the cloud topic"
                ),
                "chosen": self.notes,
            }
        )

    def write(self, outdir: str | os.PathLike, plots: bool = True) -> list[Path]:
        """Write every output into ``outdir`` (see the module doc). Returns the paths.

        The outputs are written into a hidden staging folder beside ``outdir``, the summary last
        (naming every file), and the staging folder then replaces ``outdir`` whole: ``outdir`` is
        either the earlier run or this one, never a mix. A failure while writing leaves ``outdir``
        as it was. :func:`roughsense.io.runfolder.check_run_output` says beforehand whether
        ``outdir`` may be replaced (``run_bag`` calls it)."""
        from roughsense.io.atomic import commit_folder, make_staging

        out = Path(outdir)
        check_run_output(out, force=True)
        stage = make_staging(out)
        try:
            names = [p.name for p in self._write_into(stage, plots)]
            commit_folder(stage, out)
        except BaseException:
            from roughsense.app import figure_process

            figure_process.stop()  # a figure process still drawing into the staging folder
            shutil.rmtree(stage, ignore_errors=True)
            raise
        self.written = [out / n for n in names]
        return self.written

    def _write_into(self, out: Path, plots: bool) -> list[Path]:
        if self.estimator.sparse:  # block-sparse (a drive too large for one grid): app/sparse_run.py
            from roughsense.app.sparse_run import write_sparse_run

            return write_sparse_run(self, out, plots)
        w: list[Path] = []
        cm = self.costmap.cropped_to_known()  # the known area + 1 m, not the map's growth padding
        if cm.geometry.size:
            cm.meta.update(
                {
                    "source": self.source,
                    "partial": self.partial,
                    "alpha": self.estimator.rls.alpha,
                    "beta": self.estimator.rls.beta,
                }
            )
        figures = self._figure_jobs(cm, out) if plots and cm.geometry.size and not self.imu_only else []
        from roughsense.app import figure_process

        fp = figure_process.current() if figures else None
        pending = fp.submit(figures) if fp is not None else None  # drawn meanwhile by a second process
        w.append(save_config(self.cfg, out / rf.CONFIG))
        w.append(self._log_csv("updates", out / rf.UPDATES))
        w.append(self._log_csv("predictions", out / rf.PREDICTIONS))
        w.append(_csv(self.trajectory, out / rf.TRAJECTORY))
        w.append(_csv(self.timing, out / rf.TIMING))
        if cm.geometry.size:
            w.append(save_costmap(cm, out / rf.COSTMAP))
            w.append(_csv(self.cells, out / rf.CELLS))
            if plots and self.imu_only:
                w.extend(self._write_imu_only_plots(out))
            elif plots:
                from roughsense.io.costmap_ply import write_costmap_ply

                ply: Path | None = None
                try:
                    ply = write_costmap_ply(cm, out / rf.COSTMAP_PLY, "v_corrected")
                except Exception as e:  # noqa: BLE001 - a map with no heights yet: keep the others
                    self.problems.append(f"{rf.COSTMAP_PLY} not written: {e}")
                drawn = pending.result() if pending is not None else [None] * len(figures)
                for (name, args, kwargs), path in zip(figures, drawn, strict=True):
                    w.append(path if path is not None else _draw(name, args, kwargs))
                if ply is not None:
                    w.append(ply)
        summary = self.summary()
        summary["files"] = sorted({p.name for p in w} | {rf.SUMMARY})
        w.append(atomic_write_text(out / rf.SUMMARY, json.dumps(summary, indent=2)))
        return w

    def _figure_jobs(self, cm: CostMap, out: Path) -> list[tuple[str, tuple, dict]]:
        """The run's figures as (name, args, kwargs) jobs (:func:`_draw`): maps.png, correction.png
        and (with an update) rls.png."""
        traj = self.trajectory[["x", "y"]].to_numpy()
        rls = self.estimator.rls
        jobs: list[tuple[str, tuple, dict]] = [
            ("run_maps", (cm, traj, out / rf.MAPS_PNG), {"partial": self.partial}),
            (
                "correction",
                (cm, rls.alpha, rls.beta, traj, out / rf.CORRECTION_PNG),
                {"partial": self.partial},
            ),
        ]
        if len(self.estimator.updates):
            jobs.append(("rls", (self.updates, out / rf.RLS_PNG), {}))
        return jobs

    def written_path(self, name: str) -> Path:
        """The path of output ``name`` written by the last :meth:`write`."""
        return next(p for p in self.written if p.name == name)

    def _log_csv(self, table: str, path: Path) -> Path:
        """updates.csv / predictions.csv: copied from the spool the log streamed to (constant
        memory), or (no spool, or no update) formatted from the records in memory."""
        log = self.estimator.updates
        if log.spool is not None and log:
            log.flush()
            return log.spool.copy_to(table, path)
        return _csv(self.updates if table == "updates" else self.predictions, path)

    def _write_imu_only_plots(self, out: Path) -> list[Path]:
        """maps.png and costmap_v_imu.ply of an IMU-only run (observed cells, heights from poses)."""
        from roughsense.io.costmap_ply import write_costmap_ply
        from roughsense.viz.maps import plot_run_maps

        w = []
        traj = self.trajectory[["x", "y"]].to_numpy()
        w.append(plot_run_maps(self.costmap, traj, out / rf.MAPS_PNG, partial=self.partial))
        try:
            w.append(
                write_costmap_ply(self.costmap, out / rf.layer_file("costmap", "v_imu", ".ply"), "v_imu")
            )
        except Exception as e:  # noqa: BLE001 - a run without an observed cell: keep the others
            self.problems.append(f"costmap_v_imu.ply not written: {e}")
        return w


def _draw(name: str, args: tuple, kwargs: dict) -> Path:
    """Draw the figure job ``name`` in this process (the table of roughsense.viz.figure_worker)."""
    from roughsense.viz.correction import plot_correction
    from roughsense.viz.maps import plot_rls, plot_run_maps

    writers = {"run_maps": plot_run_maps, "correction": plot_correction, "rls": plot_rls}
    return writers[name](*args, **kwargs)


def _heights_from_path(cm: CostMap, trajectory) -> None:
    """IMU-only: the z layer of each observed cell = the mean pose height in it (no cloud)."""
    if not cm.geometry.size or not len(trajectory):
        return
    g = cm.geometry
    t = np.asarray(trajectory, dtype=np.float64)
    c = np.floor(t[:, 1] / g.resolution).astype(np.int64) - g.index0[0]
    r = np.floor(t[:, 2] / g.resolution).astype(np.int64) - g.index0[1]
    ok = (r >= 0) & (r < g.ny) & (c >= 0) & (c < g.nx)
    s = np.zeros(g.shape)
    n = np.zeros(g.shape)
    np.add.at(s, (r[ok], c[ok]), t[ok, 3])
    np.add.at(n, (r[ok], c[ok]), 1.0)
    z = cm.layers["z"]
    fill = ~np.isfinite(z) & (n > 0)
    z[fill] = s[fill] / n[fill]


def _csv(df, path: Path) -> Path:
    atomic_write_text(path, df.to_csv(index=False))
    return path


from roughsense.app.signals import SIGNAL_REASONS, RunInterrupted, StopSignals  # noqa: E402 - moved there; names kept here


def run_records(
    records,
    cfg: Config | None = None,
    source: str = "<records>",
    time_range=None,
    progress: bool | None = None,
    engine: str | None = None,
    stop_on_error: bool = False,
    imu_only: bool = False,
    signals: StopSignals | None = None,
    spool=None,
) -> RunResult:
    """Feed records (in time order) through a new Estimator. Ctrl-C or an error midway gives a
    partial result (``partial=True``) instead of losing what was processed; the error is re-raised
    after the outputs are written by the caller only if ``stop_on_error``. ``imu_only``: no cloud
    will come; update on cell changes anyway and observe V_imu along the path. ``signals``: an
    installed :class:`StopSignals`, checked between records (the replay stops there, partial).
    ``spool``: a folder (or a :class:`~roughsense.io.logspool.LogSpool`) the update and
    prediction logs stream to while the run goes (memory stays flat over a long run; the folder
    is removed when the result is released); None keeps them in memory."""
    from roughsense.app.progress import bar

    cfg = cfg or Config()
    if spool is not None and not hasattr(spool, "add"):
        from roughsense.io.logspool import LogSpool

        spool = LogSpool(spool, remove=True)
    est = Estimator(cfg, engine, spool=spool)
    est.observe_only = bool(imu_only)
    res = RunResult(est, cfg, source)
    t0 = time.perf_counter()
    t_start, t_end = time_range if time_range else (None, None)
    span = (t_end - t_start) if time_range else None
    with bar(
        total=round(span, 1) if span else None,
        desc="replay",
        unit="s",
        show=progress,
        bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} s bag time [{elapsed}<{remaining}]" if span else None,
    ) as pb:
        last = 0.0
        try:
            for rec in records:
                if signals is not None and signals.received is not None:
                    res.partial, res.reason = True, SIGNAL_REASONS[signals.received]
                    break
                est.feed(rec)
                if span:
                    t = getattr(rec, "t", t_start)
                    pos = (float(t[-1]) if isinstance(t, np.ndarray) else float(t)) - t_start
                    if pos - last >= 0.5:
                        pb.update(round(pos - last, 1))
                        last = pos
        except KeyboardInterrupt:
            res.partial, res.reason = True, "interrupted (Ctrl-C)"
        except Exception as e:
            res.partial, res.reason = True, f"{type(e).__name__}: {e}"
            if stop_on_error:
                res.seconds = time.perf_counter() - t0
                res.problems = list(est.problems)
                raise
    res.seconds = time.perf_counter() - t0
    res.problems = list(est.problems)
    if est.observe_only:
        cm = est.costmap
        for part in cm.blocks.values() if est.sparse else (cm,):
            _heights_from_path(part, est.trajectory)
    return res


def _resolved(cfg: Config, bag) -> Config:
    """The config with the bag section as resolved for this bag (topics found, sources and frames
    chosen) and, when the bag's IMU rate differs from ``imu.sample_rate``, the measured rate (the
    notch bands above its Nyquist frequency dropped): what the run used, saved with its outputs."""
    from dataclasses import asdict

    from roughsense.io.bags.imu_log import measured_imu_rate, rate_adjusted

    c = cfg.replace(bag=asdict(bag.cfg))
    rate = measured_imu_rate(bag)
    c2, note = rate_adjusted(c, rate, f"{bag.cfg.imu_topic}")
    if note:
        bag.plan.notes.append(note)
    return c2


def run_bag(
    path: str | os.PathLike,
    cfg: Config | None = None,
    outdir: str | os.PathLike | None = None,
    progress: bool | None = None,
    engine: str | None = None,
    force: bool = True,
    signals: StopSignals | None = None,
) -> RunResult:
    """Replay a ROS 1 / ROS 2 (sqlite3, mcap) bag; write the outputs to ``outdir`` if given.

    ``outdir`` is checked before the replay (:func:`~roughsense.io.runfolder.check_run_output`):
    an earlier run in it is replaced (at the end, whole) only with ``force`` (the command line's
    ``--force``); a non-empty folder that is not a run folder is refused.

    SIGINT, SIGTERM and SIGHUP (main thread) stop the replay at the next record (``signals``: an
    already installed :class:`StopSignals`, else one for the call); the outputs of what was
    processed are written (``"partial": true``, the reason) and :class:`RunInterrupted` is raised
    (``exit_code`` 130 / 143 / 129). A further signal while writing drops the staged outputs
    (``outdir`` left as it was) and says so.

    Missing topics and unreadable bags raise :class:`~roughsense.errors.BagError` before anything
    runs. Problems found while reading (corrupt messages, time jumps, ...) are in
    ``result.problems``. A signal midway writes the partial outputs and then raises
    :class:`RunInterrupted` (a KeyboardInterrupt).
    """
    from roughsense.io.bags import open_bag

    cfg = cfg or Config()
    if outdir is not None:
        check_run_output(outdir, force=force)
    with contextlib.ExitStack() as stack:
        if signals is None:
            signals = stack.enter_context(StopSignals())
        if signals.received is not None:
            raise RunInterrupted(
                signals.received,
                f"{SIGNAL_REASONS[signals.received]} before the replay started: nothing written",
            )
        spool = None
        if outdir is not None:  # the logs stream to a hidden folder beside the outputs
            from roughsense.io.atomic import make_staging
            from roughsense.io.logspool import LogSpool

            spool = LogSpool(make_staging(outdir), remove=True)
            stack.callback(spool.release)  # the tables are gone unless written (below)
        with open_bag(path, cfg.bag) as bag:
            cfg = _resolved(cfg, bag)
            res = run_records(
                bag.records(batch_imu=True),
                cfg,
                source=str(path),
                time_range=bag.time_range,
                progress=progress,
                engine=engine,
                imu_only=not bag.has_cloud,
                signals=signals,
                spool=spool,
            )
            res.problems = list(bag.report.warnings()) + res.problems
            res.notes = list(bag.report.notes())
            if not res.partial and (why := bag.report.incomplete(len(res.estimator.updates))):
                res.partial, res.reason = True, why  # not read to the end, or no update (issue 14)
        if outdir is not None:
            signals.writing = True
            first = signals.received
            try:
                res.write(outdir)
                if spool is not None:  # read from the run folder from now on; the spool removed
                    spool.release(
                        {
                            "updates": res.written_path(rf.UPDATES),
                            "predictions": res.written_path(rf.PREDICTIONS),
                        }
                    )
            except BaseException as e:
                # a library may turn the KeyboardInterrupt into another error (open3d's import
                # raises ImportError): what counts is that the handler raised
                if not (isinstance(e, KeyboardInterrupt) or signals.raised):
                    raise
                signum = signals.received or signal.SIGINT
                again = " again" if first is not None else ""
                raise RunInterrupted(
                    signum,
                    f"{SIGNAL_REASONS[signum]}{again} while writing: the outputs could not be written; "
                    f"{outdir} is left as it was before this run",
                    res,
                ) from None
            finally:
                signals.writing = False
        if signals.received is not None:
            why = SIGNAL_REASONS[signals.received]
            if outdir is None:
                msg = f"{why}: stopped"
            elif res.partial:
                msg = f"{why}: the outputs of what was processed are in {outdir} (flagged partial)"
            else:  # the signal came while writing a complete run
                msg = f"{why} while writing: the complete outputs are in {outdir}"
            raise RunInterrupted(signals.received, msg, res, written=outdir is not None)
    if res.partial and res.reason.startswith("interrupted"):
        raise KeyboardInterrupt
    if res.partial:
        where = f"; the outputs of what was processed are in {outdir} (flagged partial)" if outdir else ""
        err = RunError(f"run of {path} stopped midway: {res.reason}{where}")
        err.result = res
        raise err
    return res
