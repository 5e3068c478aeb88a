"""numba and the map's first kernel loaded on a thread while the cloud file is read.

numba's import and its first kernel load from the disk cache (its typing and target registries)
are ~0.35 s of Python holding the GIL, once per process; reading a binary PLY / PCD is mostly
NumPy copying and checking with the GIL released. ``roughsense map`` starts :class:`KernelPreload`
before reading, so the two overlap on two cores; :meth:`KernelPreload.wait` returns the compile
log's snapshot taken before any kernel was loaded (compilation on a cold cache is still counted)."""

from __future__ import annotations

import threading


class KernelPreload:
    """Imports the mapping modules (numba) and loads the first whole-map kernel on a thread."""

    def __init__(self) -> None:
        self.snapshot: tuple[float, int] = (0.0, 0)
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="roughsense-kernel-preload", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            from roughsense.core.kernels.compile import compile_log

            self.snapshot = compile_log().snapshot()
            import numpy as np

            import roughsense.app.mapping  # noqa: F401 - numba and the map's modules
            from roughsense.core.kernels.binning import key_bounds

            key_bounds(np.empty((0, 3)), 1.0)  # numba's registries + the first kernel from its cache
        except BaseException as e:  # noqa: BLE001 - raised by wait(), in the caller's thread
            self.error = e

    def wait(self, quiet: bool = False) -> tuple[float, int]:
        """Wait for the thread; its error if it failed (unless ``quiet``: the caller has its
        own); the compile log's snapshot before it."""
        while self.thread.is_alive():
            self.thread.join(0.05)
        if self.error is not None and not quiet:
            raise self.error
        return self.snapshot


__all__ = ["KernelPreload"]
