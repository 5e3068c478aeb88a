"""SIGINT, SIGTERM and SIGHUP: stop cleanly, never inside code that cannot take an exception.

Python raises ``KeyboardInterrupt`` wherever the main thread happens to be when Ctrl-C lands. Two
places turn that into a crash or a traceback: numba-compiled kernels call back into Python
(``numba.core.serialize``) and mishandle an exception raised there (a segfault, or ``SystemError:
CPUDispatcher(...) returned a result with an exception set``); and a C extension being imported
(Open3D's pybind modules) turns it into ``ImportError: initialization failed``. SIGTERM and SIGHUP
kill the process outright by default (no message, half the outputs).

* :class:`SignalGuard` (installed by :func:`roughsense.cli.main` around every command): the three
  signals raise :class:`RunInterrupted` (a ``KeyboardInterrupt``; ``exit_code`` 130 / 143 / 129)
  as Ctrl-C does, except while an import or numba's Python side is on the stack: there the signal
  is held and raised at the first line of Python outside them (a trace function armed by the
  handler, removed once it has raised). :meth:`SignalGuard.deferred` holds them for a block.
* :class:`StopSignals` (``roughsense run``, ``roughsense live``): the signals only set a flag,
  checked between records; a further signal while writing raises (the staged outputs dropped).

Main thread only: elsewhere nothing is installed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator

SIGNAL_REASONS = {
    signal.SIGINT: "interrupted (Ctrl-C)",
    signal.SIGTERM: "terminated (SIGTERM)",
    signal.SIGHUP: "hung up (SIGHUP)",
}


def reason(signum: int) -> str:
    """``interrupted (Ctrl-C)``, ``terminated (SIGTERM)``, ``hung up (SIGHUP)`` (else ``signal N``)."""
    return SIGNAL_REASONS.get(signum, f"signal {int(signum)}")


class RunInterrupted(KeyboardInterrupt):
    """A command stopped by SIGINT / SIGTERM / SIGHUP. ``exit_code`` is 128 + the signal number
    (130 / 143 / 129); ``message`` says what became of the outputs (default: the reason);
    ``result`` is the (partial) result of a run, or None; ``written``: its outputs were written."""

    def __init__(self, signum: int, message: str = "", result: object | None = None, written: bool = False):
        message = message or reason(signum)
        super().__init__(message)
        self.signum, self.message, self.result, self.written = int(signum), message, result, written
        self.exit_code = 128 + int(signum)


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


# -- where an exception must not be raised ---------------------------------------------------------
_NUMBA = f"{os.sep}numba{os.sep}"


#: finalizers the garbage collector runs in whatever frame it interrupted: an exception raised in
#: one is printed ("Exception ignored in ...", a traceback) and dropped, the signal lost
_FINALIZER_FILES = (os.sep + "weakref.py", os.sep + "_weakrefset.py")


def unsafe_frame(frame) -> bool:
    """An import (``importlib._bootstrap``), numba's Python code (called back from a compiled
    kernel) or a finalizer (``__del__``, a weakref callback) is on the stack of ``frame``: an
    exception raised here would become an ImportError, a SystemError or a segfault, or be
    printed and dropped."""
    f = frame
    while f is not None:
        code = f.f_code
        name = code.co_filename
        if name.startswith("<frozen importlib") or _NUMBA in name:
            return True
        if code.co_name == "__del__" or name.endswith(_FINALIZER_FILES):
            return True
        f = f.f_back
    return False


class _RaiseWhenSafe:
    """Raise :class:`RunInterrupted` for a held signal at the first line of Python outside an
    import or numba's callbacks: a trace function armed by the handler, removed once it raised."""

    pending: int | None = None
    _depth = 0
    _armed = False
    _saved_trace: Callable | None = None
    _old_hook: Callable | None = None

    def _arm(self, frame) -> None:
        if self._armed:
            return
        self._armed, self._saved_trace = True, sys.gettrace()
        sys.settrace(self._trace)
        f = frame
        while f is not None:  # the frames already running: their next line is traced too
            f.f_trace = self._trace
            f = f.f_back

    def _disarm(self) -> None:
        if self._armed:
            self._armed = False
            sys.settrace(self._saved_trace)

    def _catch_dropped(self) -> None:
        """An interrupt raised inside a finalizer (a weakref callback, ``__del__``) is dropped by
        Python (``sys.unraisablehook``): taken back as pending, raised at the next safe line."""
        self._old_hook = sys.unraisablehook

        def hook(u) -> None:
            if isinstance(u.exc_value, RunInterrupted) and self._old_hook is not None:
                self.pending = self.pending or u.exc_value.signum
                self._arm(sys._getframe(1))
                return
            (self._old_hook or sys.__unraisablehook__)(u)

        sys.unraisablehook = hook

    def _release_dropped(self) -> None:
        if getattr(self, "_old_hook", None) is not None:
            sys.unraisablehook = self._old_hook
            self._old_hook = None

    def _trace(self, frame, event, arg):
        if self.pending is None or self._depth:
            return self._trace
        if unsafe_frame(frame):  # a new frame there: not traced line by line (its caller is)
            return None if event == "call" else self._trace
        signum, self.pending = self.pending, None
        self._disarm()
        raise RunInterrupted(signum)


class SignalGuard(_RaiseWhenSafe):
    """SIGINT / SIGTERM / SIGHUP raise :class:`RunInterrupted` in Python code, never in an import
    or in numba's callbacks (held there and raised at the first safe line), never inside a
    :meth:`deferred` block (raised at its end). :attr:`received` is the first signal received."""

    def __init__(self) -> None:
        self.received: int | None = None
        self.pending: int | None = None
        self.mark = 0  #: what the command had written when it started (io.atomic.written_mark)
        self._depth = 0
        self._armed = False
        self._saved_trace: Callable | None = None
        self._old: dict = {}

    def __enter__(self) -> SignalGuard:
        if _in_main_thread():
            for s in SIGNAL_REASONS:
                self._old[s] = signal.signal(s, self._handle)
            _ACTIVE.append(self)
            self._catch_dropped()
        return self

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}
        self._disarm()
        self._release_dropped()
        if self in _ACTIVE:
            _ACTIVE.remove(self)

    def _handle(self, signum, frame) -> None:
        if self.received is None:
            self.received = signum
        if self._depth or unsafe_frame(frame):
            self.pending = self.pending or signum
            if not self._depth:
                self._arm(frame)
            return
        self.pending = None
        raise RunInterrupted(signum)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[SignalGuard]:
        """Hold the signals for the block; one received meanwhile is raised at its end."""
        self._depth += 1
        try:
            yield self
        finally:
            self._depth -= 1
        self.check()

    def check(self) -> None:
        """Raise the held signal, if any (outside a :meth:`deferred` block)."""
        if self.pending is not None and not self._depth:
            signum, self.pending = self.pending, None
            self._disarm()
            raise RunInterrupted(signum)


_ACTIVE: list[SignalGuard] = []


def held() -> contextlib.AbstractContextManager:
    """:meth:`SignalGuard.deferred` of the guard installed (by the command line), else a no-op:
    for a block of writes that must end complete (a signal meanwhile is raised at its end)."""
    return _ACTIVE[-1].deferred() if _ACTIVE and _in_main_thread() else contextlib.nullcontext()


class StopSignals(_RaiseWhenSafe):
    """While entered (main thread only; elsewhere nothing is installed), SIGINT, SIGTERM and SIGHUP
    only set :attr:`received` (and call ``on_signal(signum)``, e.g. an event's ``set``): the
    handler runs in Python and never raises, so a signal that lands inside numba-compiled code
    waits for the kernel to return (no ``SystemError``, no crash) and the replay stops at the next
    record. Once :attr:`writing` is set, a further signal after the first raises
    :class:`RunInterrupted` (the user insists: the staged outputs are dropped and the folder is
    left as it was), at once or, inside an import or a numba callback, at the first safe line."""

    def __init__(self, on_signal: Callable[[int], object] | None = None):
        self.received: int | None = None
        self.writing = False
        self.raised = False  #: a KeyboardInterrupt was raised while writing
        self.on_signal = on_signal
        self._old: dict = {}

    def __enter__(self) -> StopSignals:
        if _in_main_thread():
            for s in SIGNAL_REASONS:
                self._old[s] = signal.signal(s, self._handle)
            self._catch_dropped()
        return self

    def _handle(self, signum, frame) -> None:
        if self.writing and self.received is not None:
            self.received, self.raised = signum, True
            if unsafe_frame(frame):  # in an import or a numba callback: at the first safe line
                self.pending = signum
                self._arm(frame)
                return
            raise RunInterrupted(signum)
        if self.received is None:
            self.received = signum
        if self.on_signal is not None:
            self.on_signal(signum)

    def __exit__(self, *exc) -> None:
        for s, old in self._old.items():
            signal.signal(s, old)
        self._old = {}
        self._disarm()
        self._release_dropped()


__all__ = ["SIGNAL_REASONS", "RunInterrupted", "SignalGuard", "StopSignals", "held", "reason", "unsafe_frame"]
