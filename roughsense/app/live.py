"""Live on the rover: a ROS 2 graph over DDS in, the corrected cost map out, the run folder at the end.

    >>> from roughsense.app.live import run_live
    >>> res = run_live(cfg, outdir="live-run", record="live-run/received.mcap", duration=600)
    >>> res.costmap["v_corrected"], res.latency, res.live["dropped"]

:func:`run_live` runs a :class:`~roughsense.live.node.LiveNode` (subscribe with ROS 2's naming and
QoS, decode like a bag, the same estimator as ``roughsense run``, publish OccupancyGrid /
GridMap) until ``duration`` seconds after the first message, a stop request, Ctrl-C or SIGTERM.
Then it writes the outputs of ``roughsense run`` (:meth:`roughsense.app.pipeline.RunResult.write`:
cost map, logs, figures, timing table, summary) for what was received, and beside them
``live_latency.csv`` (one row per update, message in → map out, :mod:`roughsense.live.node`),
``live_timing.csv`` (those blocks: n, mean, median, p95, max) and ``live_topics.csv`` (per
topic: QoS, messages, delays, DDS drops); ``summary.json`` has a ``live`` entry with the same
counts. A run stopped by Ctrl-C / SIGTERM is flagged ``"partial": true`` with the reason, as a
bag replay stopped by Ctrl-C is; one that reached ``duration`` is complete. ``record``: the
messages received, as a ROS 2 bag (``.mcap`` file, else a sqlite3 folder) that ``roughsense
run`` replays into the same records.
"""

from __future__ import annotations

import os
import signal
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from roughsense.app.pipeline import RunResult
from roughsense.app.signals import SIGNAL_REASONS, held, reason
from roughsense.config import Config
from roughsense.errors import RunError
from roughsense.io import runfolder as rf
from roughsense.io.atomic import atomic_write_text

LIVE_LATENCY = "live_latency.csv"
LIVE_TIMING = "live_timing.csv"
LIVE_TOPICS = "live_topics.csv"


@dataclass
class LiveResult(RunResult):
    """A :class:`~roughsense.app.pipeline.RunResult` of a live run, with its latencies
    (``latency``: one row per update; ``live_timing``: per block) and :attr:`live` (per-topic
    counts, drops, what was published)."""

    live: dict = field(default_factory=dict)
    latency: object = None
    live_timing: object = None
    signum: int | None = None  #: the signal that stopped the run (SIGINT / SIGTERM / SIGHUP), if any

    def summary(self) -> dict:
        from roughsense.io.costmap_file import to_jsonable

        s = super().summary()
        s["live"] = to_jsonable(self.live)
        return s

    def _write_into(self, out: Path, plots: bool) -> list[Path]:
        """The live tables, then the outputs of a run (summary last), in the run's staging folder:
        committed with them as a whole; the summary then names the live tables too."""
        import pandas as pd

        w: list[Path] = []
        for name, df in (
            (LIVE_LATENCY, self.latency),
            (LIVE_TIMING, self.live_timing),
            (LIVE_TOPICS, pd.DataFrame([{"topic": k, **v} for k, v in self.live.get("topics", {}).items()])),
        ):
            if df is not None:
                w.append(atomic_write_text(out / name, df.to_csv(index=False)))
        w.extend(super()._write_into(out, plots))
        rf.list_in_summary(out)
        return w


class _Signals:
    """SIGINT / SIGTERM / SIGHUP set ``stop`` (in the main thread only; elsewhere nothing is
    installed); a second one raises KeyboardInterrupt (the user insists: stop waiting)."""

    def __init__(self, stop: threading.Event):
        self.stop = stop
        self.received: int | None = None
        self._old: dict = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for s in SIGNAL_REASONS:
                self._old[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.received is not None:  # a second signal: give up waiting
            raise KeyboardInterrupt
        self.received = signum
        self.stop.set()

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)


def run_live(
    cfg: Config | None = None,
    outdir: str | os.PathLike | None = None,
    record: str | os.PathLike | None = None,
    duration: float | None = None,
    engine: str | None = None,
    stop: threading.Event | None = None,
    on_start=None,
    plots: bool = True,
) -> LiveResult:
    """Run live until ``duration`` [s] after the first message, ``stop`` is set, Ctrl-C or
    SIGTERM (see the module doc); write the outputs to ``outdir`` if given. ``on_start(node)`` is
    called once the node has joined the domain and created its readers and writers.

    The cyclonedds binding missing, or a domain that cannot be joined, raises
    :class:`~roughsense.live.dds.LiveError` before anything runs; an error midway writes the
    partial outputs and raises :class:`~roughsense.errors.RunError` (with ``.result``)."""
    from roughsense.live.dds import require_cyclonedds

    require_cyclonedds()
    cfg = cfg or Config()
    stop = stop or threading.Event()
    if duration is not None and not duration > 0:
        from roughsense.errors import ArgumentError

        raise ArgumentError(f"--duration {duration}: expected a number of seconds > 0")
    spool = None
    if outdir is not None:  # the logs stream to a hidden folder beside the outputs (flat memory)
        from roughsense.io.atomic import make_staging
        from roughsense.io.logspool import LogSpool

        spool = LogSpool(make_staging(outdir), remove=True)
    try:
        return _run_node(cfg, outdir, record, duration, engine, stop, on_start, plots, spool)
    finally:
        if spool is not None:
            spool.release()  # no-op once the tables were written into the run folder


def _run_node(cfg, outdir, record, duration, engine, stop, on_start, plots, spool) -> LiveResult:
    from roughsense.live.node import LiveNode

    node = LiveNode(cfg, duration=duration, record=record, engine=engine, stop=stop, spool=spool)
    res = LiveResult(node.estimator, cfg, source=f"ROS 2 graph on DDS domain {node.domain_id}")
    error: Exception | None = None
    t0 = time.perf_counter()
    with _Signals(stop) as sig:
        try:
            if on_start is not None:
                on_start(node)
            node.run()
        except KeyboardInterrupt:
            res.partial, res.reason = True, reason(sig.received or 2)
        except Exception as e:  # noqa: BLE001 - written as a partial run, then re-raised as RunError
            res.partial, res.reason = True, f"{type(e).__name__}: {e}"
            error = e
        finally:
            node.close()
        if sig.received is not None and not res.partial:
            res.partial, res.reason = True, reason(sig.received)
        res.signum = sig.received
    res.seconds = time.perf_counter() - t0
    res.problems = list(node.source.report.warnings()) + list(node.estimator.problems)
    res.notes = [f"listening on DDS domain {node.domain_id}"] + list(node.source.report.notes())
    res.live = node.report()
    res.latency = node.latency_table()
    res.live_timing = node.timing_table()
    if node.recorder is not None and node.recorded is None:
        res.problems.append(f"--record {record}: the bag could not be written: {node.recorder.error}")
    if outdir is not None:
        with held():  # a signal while writing: the outputs end complete, then it is raised
            res.write(outdir, plots=plots)
            if spool is not None:  # read from the run folder from now on; the spool removed
                spool.release(
                    {"updates": res.written_path(rf.UPDATES), "predictions": res.written_path(rf.PREDICTIONS)}
                )
    if error is not None:
        where = f"; the outputs of what was received are in {outdir} (flagged partial)" if outdir else ""
        err = RunError(f"live run stopped midway: {res.reason}{where}")
        err.result = res
        raise err from error
    return res


__all__ = ["LiveResult", "run_live", "LIVE_LATENCY", "LIVE_TIMING", "LIVE_TOPICS"]
