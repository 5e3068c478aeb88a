"""What an :class:`~roughsense.core.estimator.Estimator` logs over a run, in memory that stays flat.

- :class:`UpdateLog` — the update records, in order. In memory by default (a short run, a test);
  with a *spool* (anything with ``add(updates, predictions)``, e.g.
  :class:`roughsense.io.logspool.LogSpool`, which appends them to files) every ``chunk`` records
  are handed over as the two tables (one row per update; one row per predicted cell) and dropped
  from memory. What stays is the per-block timing of each update (32 bytes an update, for the
  timing table) and the records not handed over yet.
- :class:`Track` — the poses used (t, x, y, z) in a growable float64 array (32 bytes a pose,
  against ~160 for a list of tuples).

No I/O here: the spool does it.
"""

from __future__ import annotations

from array import array
from collections.abc import Callable, Iterator

import numpy as np


class UpdateLog:
    """The update records of a run (see the module doc). ``frames(records)`` gives the
    ``(updates, predictions)`` tables of a list of records; ``blocks`` the names of the timed
    blocks (``record.timing_us`` keys); ``chunk`` (default: the spool's ``chunk``, else 256)
    records are handed over at a time."""

    def __init__(self, frames: Callable, blocks: tuple[str, ...], spool=None, chunk: int | None = None):
        self.frames = frames
        self.blocks = tuple(blocks)
        self.spool = spool
        self.chunk = max(1, int(chunk or getattr(spool, "chunk", None) or 256))
        self._mem: list = []
        self._n_out = 0  #: records handed to the spool
        self._has_left = array("b")
        self._timing = array("d")

    # -- a sequence --------------------------------------------------------------------------
    def append(self, rec) -> None:
        self._mem.append(rec)
        self._has_left.append(rec.left_kx is not None)
        self._timing.extend(float(rec.timing_us.get(b, float("nan"))) for b in self.blocks)
        if self.spool is not None and len(self._mem) >= self.chunk:
            self.flush()

    def flush(self) -> None:
        """Hand the records still in memory to the spool (no-op without one)."""
        if self.spool is None or not self._mem:
            return
        self.spool.add(*self.frames(self._mem))
        self._n_out += len(self._mem)
        self._mem = []

    @property
    def spilled(self) -> int:
        """Records handed to the spool (no longer in memory)."""
        return self._n_out

    def __len__(self) -> int:
        return self._n_out + len(self._mem)

    def __bool__(self) -> bool:
        return len(self) > 0

    def __iter__(self) -> Iterator:
        """The records in memory (all of them without a spool)."""
        self._in_memory()
        return iter(self._mem)

    def __getitem__(self, i):
        """Record ``i`` (negative: from the end) or a slice, while in memory."""
        if isinstance(i, slice):
            self._in_memory()
            return self._mem[i]
        n = len(self)
        j = i + n if i < 0 else i
        if not 0 <= j < n:
            raise IndexError(f"update {i} of {n}")
        if j < self._n_out:
            raise IndexError(f"update {i} was handed to the spool (read the tables instead)")
        return self._mem[j - self._n_out]

    def __eq__(self, other) -> bool:
        if isinstance(other, UpdateLog):
            return self is other
        return self._n_out == 0 and self._mem == list(other)

    __hash__ = None  # type: ignore[assignment]

    def _in_memory(self) -> None:
        if self._n_out:
            raise IndexError(f"{self._n_out} update(s) were handed to the spool (read the tables instead)")

    # -- what the timing table needs ---------------------------------------------------------
    def timing(self) -> tuple[np.ndarray, np.ndarray]:
        """``(has_left, times)``: whether each update observed a cell left, and its block times
        [us], shape (n, len(blocks)) (NaN where a block did not run)."""
        t = np.frombuffer(self._timing, dtype=np.float64).reshape(-1, len(self.blocks)).copy()
        return np.frombuffer(self._has_left, dtype=np.int8).astype(bool), t


class Track:
    """Poses (t, x, y, z) in a growable array: ``append``, ``len``, ``track[i]`` (a row),
    ``np.asarray(track)`` (n, 4)."""

    def __init__(self, capacity: int = 1024):
        self._a = np.empty((max(16, int(capacity)), 4))
        self._n = 0

    def append(self, row) -> None:
        if self._n == self._a.shape[0]:
            b = np.empty((2 * self._n, 4))
            b[: self._n] = self._a
            self._a = b
        self._a[self._n] = row
        self._n += 1

    def __len__(self) -> int:
        return self._n

    def __getitem__(self, i):
        return self.array()[i]

    def __iter__(self):
        return iter(self.array())

    def array(self) -> np.ndarray:
        """The poses, (n, 4), a view (no copy)."""
        return self._a[: self._n]

    def __array__(self, dtype=None, copy=None):
        a = self.array()
        return a.astype(dtype) if dtype is not None else (a.copy() if copy else a)


__all__ = ["UpdateLog", "Track"]
