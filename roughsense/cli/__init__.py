"""``roughsense`` command line: a thin layer over the Python API.

Subcommands live one per module in this package and are listed explicitly in ``COMMANDS``. Each
module defines ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``, and keeps
its heavy imports inside ``run`` so that ``roughsense --help`` stays fast.

Errors of the package (:class:`~roughsense.errors.RoughSenseError`) are printed as one line and
exit with status 2, as do a full disk and an unwritable output folder (:func:`~roughsense.io.atomic.write_error`).
SIGINT, SIGTERM and SIGHUP stop any command with exit 130, 143 or 129 and a line saying what was
written (:mod:`roughsense.app.signals`). No traceback reaches the user for bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys
import warnings
from collections.abc import Iterator, Sequence

# The per-update arrays are small (a window of a few hundred cells, a 48 x 48 kriging system):
# a multi-threaded BLAS only spin-waits on them, and on a loaded 2-core machine that multiplies
# the correction's latency by ten. The command line runs BLAS single-threaded unless told otherwise.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

COMMANDS: dict[str, str] = {
    "map": "roughsense.cli.map_cmd",
    "config": "roughsense.cli.config_cmd",
    "info": "roughsense.cli.info_cmd",
    "imu": "roughsense.cli.imu_cmd",
    "spectrum": "roughsense.cli.spectrum_cmd",
    "run": "roughsense.cli.run_cmd",
    "batch": "roughsense.cli.batch_cmd",
    "live": "roughsense.cli.live_cmd",
    "evaluate": "roughsense.cli.evaluate_cmd",
    "calibrate": "roughsense.cli.calibrate_cmd",
    "demo": "roughsense.cli.demo_cmd",
    "view": "roughsense.cli.view_cmd",
    "export": "roughsense.cli.export_cmd",
    "report": "roughsense.cli.report_cmd",
    "warmup": "roughsense.cli.warmup_cmd",
}


class RegistryChoices(Sequence):
    """The names of a registry (``module.attribute``, a mapping or a sequence of names) as argparse
    ``choices``, imported on first use: the choices come from the registry they select from, and
    ``roughsense --help`` does not import the module behind them. ``extra`` names are appended
    (e.g. ``"all"``). Give the argument a ``metavar`` (argparse lists the choices in the usage
    otherwise, at parser construction) and ``%(choices)s`` in its help."""

    def __init__(self, module: str, attribute: str, extra: tuple[str, ...] = ()):
        self.module, self.attribute, self.extra = module, attribute, tuple(extra)
        self._names: tuple[str, ...] | None = None

    @property
    def names(self) -> tuple[str, ...]:
        if self._names is None:
            registry = getattr(importlib.import_module(self.module), self.attribute)
            self._names = tuple(registry) + self.extra
        return self._names

    def __getitem__(self, i):  # type: ignore[override]
        return self.names[i]

    def __len__(self) -> int:
        return len(self.names)

    def __iter__(self) -> Iterator[str]:
        return iter(self.names)

    def __contains__(self, name: object) -> bool:
        return name in self.names

    def __str__(self) -> str:  # for a help text that names the choices without argparse checking them
        return ", ".join(self.names)


class ConfigChoices(RegistryChoices):
    """The values a config key accepts (its ``choices``), e.g. ``ConfigChoices("roughness",
    "engine")``: what the config validates, read from :mod:`roughsense.config` alone, so that a
    command's ``--help`` does not import the (compiled) modules behind the names."""

    def __init__(self, section: str, key: str, extra: tuple[str, ...] = ()):
        super().__init__("roughsense.config", "", extra)
        self.section, self.key = section, key

    @property
    def names(self) -> tuple[str, ...]:
        if self._names is None:
            import dataclasses

            from roughsense.config import Config

            sec = next(f for f in dataclasses.fields(Config) if f.name == self.section)
            fld = next(f for f in dataclasses.fields(sec.default_factory) if f.name == self.key)  # type: ignore[arg-type]
            self._names = tuple(fld.metadata["choices"]) + self.extra
        return self._names


def _format_warning(message, category, filename, lineno, line=None):
    return f"warning: {message}\n"


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (``error: roughsense map: argument --pose:
    invalid float value: '0x10' (roughsense map --help)``), exit 2, like every other error."""

    def error(self, message: str):  # type: ignore[override]
        msg = " ".join(message.split())
        self.exit(2, f"error: {self.prog}: {msg} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    from roughsense import __version__

    parser = _Parser(
        prog="roughsense", description="Terrain vibration cost maps from a rover's LiDAR map and IMU."
    )
    parser.add_argument("--version", action="version", version=f"roughsense {__version__}")
    _add_verbosity(parser, argparse.SUPPRESS)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        _add_verbosity(p, argparse.SUPPRESS)  # also after the command (unless it has its own -q / -v)
        p.set_defaults(_module=mod)
    return parser


#: commands whose -o names a folder (map and run check theirs themselves)
FOLDER_OUTPUT = ("imu", "spectrum", "demo", "batch", "evaluate", "live")

#: commands whose standard output is their product (kept under -q unless they write a file, -o)
STDOUT_IS_OUTPUT = ("config", "info")


def _add_verbosity(parser: argparse.ArgumentParser, default) -> None:
    for flags, kw in (
        (
            ("-q", "--quiet"),
            {"action": "store_true", "help": "errors and warnings only: no progress, no 'wrote ...'"},
        ),
        (
            ("-v", "--verbose"),
            {
                "action": "count",
                "help": "progress bars even without a terminal, warnings with "
                "their origin, log messages (-vv: debug)",
            },
        ),
    ):
        with contextlib.suppress(argparse.ArgumentError):  # a command's own -q / -v wins
            parser.add_argument(*flags, dest=f"_{flags[1][2:]}", default=default, **kw)


def _verbosity(args) -> tuple[bool, int]:
    quiet = bool(getattr(args, "_quiet", False))
    return quiet, 0 if quiet else int(getattr(args, "_verbose", 0) or 0)


def _apply_verbosity(quiet: bool, verbose: int) -> None:
    """Progress bars, warnings and logging for -q (none, one-line warnings) / -v (progress even
    without a terminal, warnings with their origin, the package's log at INFO, -vv DEBUG)."""
    import logging

    if verbose:
        os.environ["ROUGHSENSE_PROGRESS"] = "1"
        logging.basicConfig(format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
        logging.getLogger("roughsense").setLevel(logging.DEBUG if verbose > 1 else logging.INFO)
        warnings.simplefilter("default")
        return
    if quiet:
        os.environ["ROUGHSENSE_PROGRESS"] = "0"
        logging.getLogger("roughsense").setLevel(logging.WARNING)
    warnings.formatwarning = _format_warning


def main(argv: list[str] | None = None) -> int:
    from roughsense.app.signals import SignalGuard

    # SIGINT / SIGTERM / SIGHUP raise RunInterrupted (exit 130 / 143 / 129, a message, no
    # traceback) in Python code, held while an import or a numba kernel's callback is running
    from roughsense.io.atomic import written_mark

    if argv is None and not isinstance(sys.stdout, _PipeSafe):  # the process's own standard output
        sys.stdout = _PipeSafe(sys.stdout)
    try:
        with SignalGuard() as guard:
            guard.mark = written_mark()  # what this command writes: written_since(mark)
            try:
                _raise_early_signal()
                return _main(argv, guard)
            except KeyboardInterrupt as e:  # one that lands outside the command (parsing, imports)
                return _interrupted(e, guard)
    finally:
        if argv is None:  # the process's command line (the script, python -m roughsense)
            _ignore_signals_while_exiting()


def _raise_early_signal() -> None:
    """A signal the process entry (:mod:`roughsense.cli.entry`) held while the command line was
    being imported stops the command now, as if it had landed here."""
    entry = sys.modules.get("roughsense.cli.entry")
    if entry is not None and entry.pending:
        from roughsense.app.signals import RunInterrupted

        signum = entry.pending[0]
        entry.pending.clear()
        raise RunInterrupted(signum)


class _PipeSafe:
    """Standard output that a reader may close (``roughsense map ... | head``): the command's
    products are its files, so it goes on writing them, its lines to a closed pipe dropped (a
    BrokenPipeError traceback otherwise, and the outputs after that line never written)."""

    def __init__(self, stream):
        self._stream = stream
        self.broken = False

    def write(self, text: str) -> int:
        if not self.broken:
            try:
                return self._stream.write(text)
            except BrokenPipeError:
                self._drop()
        return len(text)

    def flush(self) -> None:
        if not self.broken:
            try:
                self._stream.flush()
            except BrokenPipeError:
                self._drop()

    def _drop(self) -> None:
        self.broken = True
        with contextlib.suppress(OSError, ValueError):  # the interpreter's last flush: to /dev/null
            fd = os.open(os.devnull, os.O_WRONLY)
            os.dup2(fd, self._stream.fileno())
            os.close(fd)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _ignore_signals_while_exiting() -> None:
    """The command is over and has said what it wrote; a signal while the interpreter shuts
    down (module teardown, atexit: tenths of a second) would otherwise kill it silently (exit
    -15 with complete outputs and no word): it is ignored, the command's exit code stands."""
    import signal

    from roughsense.app.signals import SIGNAL_REASONS

    for s in SIGNAL_REASONS:
        with contextlib.suppress(ValueError, OSError):  # not the main thread
            signal.signal(s, signal.SIG_IGN)


def _main(argv: list[str] | None, guard) -> int:
    from roughsense.errors import RoughSenseError

    parser = build_parser()  # the command modules are imported here
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 1
    quiet, verbose = _verbosity(args)
    _apply_verbosity(quiet, verbose)
    if getattr(args, "config", None):  # a preset's name, or a documented configs/NAME.yaml outside a checkout
        from roughsense.presets import resolve_config_path

        args.config = str(resolve_config_path(args.config))
    saved = sys.stdout
    if quiet and not (args.command in STDOUT_IS_OUTPUT and not getattr(args, "output", None)):
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - restored and closed below
    try:
        if args.command in FOLDER_OUTPUT and getattr(args, "output", None):
            from roughsense.io.atomic import check_folder_target

            check_folder_target(args.output)  # -o naming an existing file: one line, before any work
        return int(args._module.run(args) or 0)
    except RoughSenseError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a full disk, a read-only or immutable output folder: one line, exit 2
        from roughsense.io.atomic import write_error, written_since

        written = written_since(guard.mark)
        if (msg := write_error(e, getattr(args, "output", None), written)) is None:
            raise
        print(f"error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:  # RunInterrupted (any signal): its code and message
        return _interrupted(e, guard)
    finally:
        if sys.stdout is not saved:
            sys.stdout.close()
            sys.stdout = saved


def _interrupted(e: BaseException, guard) -> int:
    """The message and exit code of a command stopped by a signal (130 / 143 / 129)."""
    from roughsense.app.signals import reason
    from roughsense.io.atomic import written_since

    signum = getattr(e, "signum", None) or guard.received or 2
    message = getattr(e, "message", None)
    if not message or message == reason(signum):  # no word from the command on its outputs
        files = [p for p in written_since(guard.mark) if p.exists()]  # not a dropped staging's
        message = reason(signum) + (
            f": stopped; {len(files)} file(s) written, each complete ({', '.join(map(str, files[:3]))}"
            + (", ..." if len(files) > 3 else "")
            + "), the others not written"
            if files
            else ": stopped, nothing written"
        )
    print(message, file=sys.stderr)
    return int(getattr(e, "exit_code", 128 + int(signum)))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
