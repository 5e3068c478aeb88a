"""An exception of a third-party reader (rosbags, mcap, ruamel / PyYAML, laspy, NumPy) as text for
a one-line error: its lines joined and its length bounded, since such messages quote the damaged
input over several lines (a YAML mark with a caret, a hint paragraph)."""

from __future__ import annotations

#: longest text kept of a third-party message [characters]
LIMIT = 300


def error_text(e: BaseException, limit: int = LIMIT, kind: bool = True) -> str:
    """``"Type: message"`` (``kind=False``: the message alone) on one line, at most ``limit``
    characters of message (cut with "...")."""
    msg = " ".join(str(e).split())
    if isinstance(e, MemoryError) and not msg:  # a reader sized a buffer from a damaged length
        msg = "a length read from the file asks for more memory than there is (damaged data?)"
    if len(msg) > limit:
        msg = msg[: limit - 3].rstrip() + "..."
    if not kind:
        return msg
    return f"{type(e).__name__}: {msg}" if msg else type(e).__name__


__all__ = ["error_text"]
