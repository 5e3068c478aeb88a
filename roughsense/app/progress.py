"""Progress bars for long work (tqdm on stderr; silent when disabled or when stderr is not a TTY
unless forced with ROUGHSENSE_PROGRESS=1)."""

from __future__ import annotations

import os
import sys


def enabled(flag: bool | None = None) -> bool:
    if flag is not None:
        return flag
    env = os.environ.get("ROUGHSENSE_PROGRESS")
    if env is not None:
        return env not in ("0", "", "false", "no")
    return sys.stderr.isatty()


def bar(total: float | None = None, desc: str = "", unit: str = "it", show: bool | None = None, **kw):
    """A tqdm bar (or a do-nothing stand-in when progress is off). Use as a context manager."""
    from tqdm.auto import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        disable=not enabled(show),
        file=sys.stderr,
        dynamic_ncols=True,
        leave=False,
        **kw,
    )
