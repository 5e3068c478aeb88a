"""What C and Rust code print meanwhile, captured: Open3D's RPly errors, a lazrs panic's message
and backtrace. They write to file descriptors 1 and 2 directly, past Python's streams; the
readers judge or drop the text and report in one line."""

from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from collections.abc import Iterator


@contextlib.contextmanager
def captured_output() -> Iterator[list[str]]:
    """Capture what is printed meanwhile: through Python's sys.stdout / sys.stderr (Open3D's
    logger prints there) and by C code to file descriptors 1 and 2 (RPly's errors). The text is
    in the yielded list's first item afterwards."""
    said = [""]
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    py = io.StringIO()
    try:
        saved = (os.dup(1), os.dup(2))
    except OSError:  # no descriptors to redirect (embedded interpreter): Python's streams only
        with contextlib.redirect_stdout(py), contextlib.redirect_stderr(py):
            yield said
        said[0] = py.getvalue()
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 1)
        os.dup2(tmp.fileno(), 2)
        try:
            with contextlib.redirect_stdout(py), contextlib.redirect_stderr(py):
                yield said
        finally:
            _c_flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            tmp.seek(0)
            said[0] = py.getvalue() + tmp.read(1 << 16).decode("utf-8", "replace")


def _c_flush() -> None:
    """fflush(NULL): C stdio buffers (Open3D prints through them) reach the captured descriptor."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except Exception:
        pass


__all__ = ["captured_output"]
