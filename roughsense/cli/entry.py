"""The process entry point (the ``roughsense`` script, ``python -m roughsense``).

Installed before anything else is imported: a SIGINT, SIGTERM or SIGHUP that lands while the
command line is still being imported (the tenths of a second before :func:`roughsense.cli.main`
installs its :class:`~roughsense.app.signals.SignalGuard`) is held here instead of killing the
process without a word (SIGTERM, SIGHUP) or printing an import traceback (SIGINT);
:func:`roughsense.cli.main` then stops the command at once with the usual line and exit code
(130 / 143 / 129). Only the process's own entry installs these handlers: importing
:mod:`roughsense.cli` from Python (tests, notebooks) leaves the signals alone.
"""

from __future__ import annotations

import signal

#: signals received before the command line took over, in order
pending: list[int] = []


def _hold(signum, frame) -> None:
    pending.append(int(signum))


def install() -> None:
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        try:
            signal.signal(s, _hold)
        except (ValueError, OSError):  # not the main thread
            return


def main() -> int:
    install()
    from roughsense.cli import main as cli_main

    return cli_main()
