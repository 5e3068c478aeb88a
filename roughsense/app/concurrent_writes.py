"""Independent outputs written at the same time: each writer on its own thread, the last one on
the caller's. The writers' heavy parts (zlib, PNG encoding, file writes, NumPy copies) release the
GIL, so on two cores the outputs of ``roughsense map`` take about the time of the longest one
instead of their sum. Each writer writes its own file atomically; the first failure (in the
writers' order) is raised once every writer has finished, so no thread is left writing."""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from pathlib import Path


def write_concurrently(writers: Sequence[Callable[[], Path]]) -> list[Path]:
    """Run ``writers`` (no-argument callables returning the path written) concurrently; their
    paths in the same order."""
    results: list[Path | None] = [None] * len(writers)
    errors: list[BaseException | None] = [None] * len(writers)

    def call(i: int) -> None:
        try:
            results[i] = writers[i]()
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread below
            errors[i] = e

    threads = [
        threading.Thread(target=call, args=(i,), name=f"roughsense-write-{i}", daemon=True)
        for i in range(len(writers) - 1)
    ]
    for t in threads:
        t.start()
    interrupted: BaseException | None = None
    try:
        if writers:
            call(len(writers) - 1)
    except BaseException as e:  # noqa: BLE001 - a signal's exception: raised once all are done
        interrupted = e
    for t in threads:  # every writer finishes its file (also when a signal lands in a join)
        while t.is_alive():
            try:
                t.join()
            except BaseException as e:  # noqa: BLE001 - as above
                interrupted = interrupted or e
    if interrupted is not None:
        raise interrupted
    for e in errors:
        if e is not None:
            raise e
    return [p for p in results if p is not None]


__all__ = ["write_concurrently"]
