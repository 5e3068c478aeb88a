"""``roughsense`` command line: a thin layer over the Python API.

Subcommands live one per module in this package and are listed explicitly in ``COMMANDS``. Each
module defines ``HELP`` (one line), ``add_arguments(parser)`` and ``run(args) -> int``, and keeps
its heavy imports inside ``run`` so that ``roughsense --help`` stays fast.

Errors of the package (:class:`~roughsense.errors.RoughSenseError`) are printed as one line and
exit with status 2; Ctrl-C exits with 130. No traceback reaches the user for bad input.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import warnings

COMMANDS: dict[str, str] = {
    "map": "roughsense.cli.map_cmd",
    "config": "roughsense.cli.config_cmd",
    "info": "roughsense.cli.info_cmd",
    "imu": "roughsense.cli.imu_cmd",
    "spectrum": "roughsense.cli.spectrum_cmd",
    "run": "roughsense.cli.run_cmd",
    "evaluate": "roughsense.cli.evaluate_cmd",
    "calibrate": "roughsense.cli.calibrate_cmd",
    "demo": "roughsense.cli.demo_cmd",
    "view": "roughsense.cli.view_cmd",
    "export": "roughsense.cli.export_cmd",
}


def _format_warning(message, category, filename, lineno, line=None):  # noqa: ARG001
    return f"warning: {message}\n"


def build_parser() -> argparse.ArgumentParser:
    from roughsense import __version__

    parser = argparse.ArgumentParser(
        prog="roughsense", description="Terrain vibration cost maps from a rover's LiDAR map and IMU."
    )
    parser.add_argument("--version", action="version", version=f"roughsense {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, modname in COMMANDS.items():
        mod = importlib.import_module(modname)
        p = sub.add_parser(name, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP))
        mod.add_arguments(p)
        p.set_defaults(_module=mod)
    return parser


def main(argv: list[str] | None = None) -> int:
    from roughsense.errors import RoughSenseError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        return 1
    warnings.formatwarning = _format_warning
    try:
        return int(args._module.run(args) or 0)
    except RoughSenseError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
