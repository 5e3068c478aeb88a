"""The run's figures drawn by a second process (:mod:`roughsense.viz.figure_worker`), so that on
two cores matplotlib's import overlaps the replay and the drawing overlaps the other outputs.

:func:`start` launches it (``roughsense run``, before the replay, for a bag of at least
:data:`MIN_BAG_BYTES`: below that the replay is too short to hide its ~1.5 s start; and with a
core free: on a saturated machine it only competes with the replay, measured 0.92x; the
environment variable ``ROUGHSENSE_FIGURE_PROCESS`` = 1 / 0 forces it on / off). :func:`current`
gives it to the run's writer, which hands it the figure jobs (:meth:`FigureProcess.submit`) and
collects the paths (:meth:`Pending.result`); a job the process could not draw (it failed, died,
or never started) comes back as None and the writer draws it itself, as without this process.
:func:`stop` ends it (killed if still running).
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
from pathlib import Path

MIN_BAG_BYTES = 32 * 2**20
TIMEOUT_S = 300.0  # a figure process silent this long after its jobs is killed (the writer draws them)

_current: FigureProcess | None = None


def _bag_bytes(path) -> int:
    p = Path(path)
    try:
        if p.is_dir():
            return sum(f.stat().st_size for f in p.iterdir() if f.is_file())
        return p.stat().st_size
    except OSError:
        return 0


def wanted(bag) -> bool:
    """Whether a run of ``bag`` draws its figures in a second process."""
    env = os.environ.get("ROUGHSENSE_FIGURE_PROCESS")
    if env is not None:
        return env not in ("0", "", "false", "no")
    return _free_core() and _bag_bytes(bag) >= MIN_BAG_BYTES


def _free_core() -> bool:
    """Whether a core is free for the figure process: two or more, and the load average of the
    last minute leaves one (on a saturated machine a second process only competes with the
    replay)."""
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (AttributeError, OSError):  # not available on this platform
        load = 0.0
    return cores >= 2 and load <= cores - 1


class Pending:
    """Jobs handed to the process: :meth:`result` waits for their paths (None: draw it yourself)."""

    def __init__(self, proc: FigureProcess, n: int, writer: threading.Thread):
        self.proc, self.n, self.writer = proc, n, writer

    def result(self) -> list[Path | None]:
        none: list[Path | None] = [None] * self.n
        p = self.proc.popen
        if p is None or p.stdout is None:
            return none
        self.writer.join(TIMEOUT_S)
        out: list[bytes] = []
        reader = threading.Thread(target=lambda: out.append(p.stdout.read()), daemon=True)
        reader.start()
        reader.join(TIMEOUT_S)
        if reader.is_alive():
            self.proc.stop()
            return none
        p.wait()
        try:
            res = pickle.loads(out[0]) if out and out[0] else []
        except Exception:  # noqa: BLE001 - a process that died midway: draw them here
            return none
        if len(res) != self.n:
            return none
        return [Path(v) if status == "ok" else None for status, v in res]


class FigureProcess:
    """The figure-drawing child process (stdin / stdout pipes)."""

    def __init__(self) -> None:
        import roughsense

        root = str(Path(roughsense.__file__).resolve().parent.parent)
        env = dict(os.environ)
        env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [env.get("PYTHONPATH")])])
        try:
            self.popen: subprocess.Popen | None = subprocess.Popen(
                [sys.executable, "-m", "roughsense.viz.figure_worker"],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                env=env,
            )
        except OSError:
            self.popen = None
        self.used = False

    def submit(self, jobs: list[tuple[str, tuple, dict]]) -> Pending:
        """Hand ``jobs`` (name, args, kwargs) over (written by a thread: the process may still
        be importing) and return at once."""
        self.used = True
        p = self.popen

        def write() -> None:
            try:
                assert p is not None and p.stdin is not None
                p.stdin.write(pickle.dumps(jobs, protocol=pickle.HIGHEST_PROTOCOL))
                p.stdin.close()
            except (OSError, AssertionError, pickle.PicklingError, AttributeError, TypeError):
                pass

        t = threading.Thread(target=write, name="roughsense-figure-jobs", daemon=True)
        if p is not None and p.poll() is None:
            t.start()
        else:
            self.popen = None
        return Pending(self, len(jobs), t)

    def stop(self) -> None:
        p, self.popen = self.popen, None
        if p is None:
            return
        if p.poll() is None:
            p.kill()
        p.wait()
        for f in (p.stdin, p.stdout):
            try:
                if f is not None:
                    f.close()
            except OSError:
                pass


def start(bag) -> FigureProcess | None:
    """Launch the figure process for a run of ``bag`` if :func:`wanted` (idempotent)."""
    global _current
    if _current is None and wanted(bag):
        _current = FigureProcess()
    return _current


def current() -> FigureProcess | None:
    """The figure process this run started (None: draw in this process)."""
    return _current if _current is not None and not _current.used else None


def stop() -> None:
    """End the figure process (killed if it is still running)."""
    global _current
    p, _current = _current, None
    if p is not None:
        p.stop()


__all__ = ["MIN_BAG_BYTES", "FigureProcess", "Pending", "current", "start", "stop", "wanted"]
