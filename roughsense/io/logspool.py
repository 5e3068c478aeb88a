"""The update and prediction logs of a run streamed to disk while it runs (issue 14 item 6).

A :class:`LogSpool` is a folder with one append-only CSV per table (``updates.csv.part``,
``predictions.csv.part``): each chunk of update records an
:class:`~roughsense.core.runlog.UpdateLog` hands over is appended as CSV text (the header with the
first chunk), exactly as ``DataFrame.to_csv(index=False)`` of the whole table writes it. At the
end :meth:`LogSpool.copy_to` puts a table in a run folder (a file copy, atomic: constant memory
however long the run); :meth:`LogSpool.table` reads one back as a DataFrame.

``roughsense run`` keeps its spool in a hidden staging folder beside the output folder
(:func:`roughsense.io.atomic.make_staging`): removed when the run's result is released or the
process ends, and by the next run into that folder (its stale-staging cleaning) if the process
was killed.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import weakref
from pathlib import Path

from roughsense.io.atomic import atomic_path

TABLES = ("updates", "predictions")


class LogSpool:
    """Append-only CSV parts of the update and prediction tables in ``folder`` (created).
    ``chunk``: updates per hand-over (what the log keeps in memory at most); ``remove``: delete
    the folder when this object is released or at exit."""

    def __init__(self, folder: str | os.PathLike, chunk: int = 256, remove: bool = False):
        self.folder = Path(folder)
        self.chunk = max(1, int(chunk))
        self.folder.mkdir(parents=True, exist_ok=True)
        self.rows = dict.fromkeys(TABLES, 0)
        self._parts = {t: self.folder / f"{t}.csv.part" for t in TABLES}
        self._files = {t: open(self.part(t), "w", newline="") for t in TABLES}  # noqa: SIM115
        self._closer = weakref.finalize(self, _close, self._files, self.folder if remove else None)

    def part(self, table: str) -> Path:
        """The file holding ``table`` (the part being appended to, or after :meth:`release` the
        run folder's CSV)."""
        return self._parts[table]

    def add(self, updates, predictions) -> None:
        """Append the rows of the two tables (pandas DataFrames) of one chunk of updates."""
        for t, df in zip(TABLES, (updates, predictions)):
            f = self._files[t]
            if len(df) == 0 and f.tell():
                continue
            df.to_csv(f, index=False, header=f.tell() == 0)
            self.rows[t] += len(df)

    def sync(self) -> None:
        for f in self._files.values():
            if not f.closed:
                f.flush()

    def copy_to(self, table: str, path: str | os.PathLike) -> Path:
        """Write ``table`` as the CSV file ``path`` (atomically; a copy of the part)."""
        self.sync()
        if table not in self._parts:
            raise FileNotFoundError(f"the {table} log of this run was not written and its spool is removed")
        with atomic_path(path) as tmp:
            shutil.copyfile(self.part(table), tmp)
        return Path(path)

    def table(self, table: str):
        """``table`` read back as a DataFrame (floats exactly as they were)."""
        import pandas as pd

        self.sync()
        if table not in self._parts:
            raise FileNotFoundError(f"the {table} log of this run was not written and its spool is removed")
        # pandas >= 3 parses floats round-trip exactly (and deprecates asking for it)
        kw = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
        return pd.read_csv(self.part(table), **kw)

    def close(self) -> None:
        """Close the files and (``remove``) delete the folder."""
        self._closer()

    def release(self, written: dict | None = None) -> None:
        """The run is over: close and delete the spool now. ``written`` ({table: path} of the CSV
        files made from it) keeps :meth:`table` working, reading those instead; without it the
        tables are gone."""
        if not self._closer.alive and written is None:
            return  # released already
        self._closer()
        self._parts = {t: Path(p) for t, p in (written or {}).items()}


def _close(files: dict, folder: Path | None) -> None:
    for f in files.values():
        with contextlib.suppress(OSError):
            f.close()
    if folder is not None:
        shutil.rmtree(folder, ignore_errors=True)


__all__ = ["LogSpool", "TABLES"]
