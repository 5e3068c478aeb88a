"""Issue 14 item 3: a signal that lands while the command line is still being imported (before
``roughsense.cli.main`` installs its guard) is held by the process entry and stops the command
with the usual line and exit code, instead of a silent kill (SIGTERM, SIGHUP) or an import
traceback (SIGINT). The signal is sent by the process to itself right after the entry installed
its handlers, i.e. at the earliest moment the entry covers: deterministic, no timing."""

from __future__ import annotations

import subprocess
import sys

import pytest

SCRIPT = """
import os, signal, sys
import roughsense.cli.entry as entry
entry.install()
os.kill(os.getpid(), signal.{name})
from roughsense.cli import main
sys.exit(main(["config"]))
"""


@pytest.mark.parametrize(
    ("name", "code", "words"),
    [
        ("SIGTERM", 143, "terminated (SIGTERM)"),
        ("SIGHUP", 129, "hung up (SIGHUP)"),
        ("SIGINT", 130, "interrupted (Ctrl-C)"),
    ],
)
def test_a_signal_during_the_imports_stops_the_command_with_its_line(name, code, words):
    p = subprocess.run(
        [sys.executable, "-c", SCRIPT.format(name=name)], capture_output=True, text=True, timeout=60
    )
    assert p.returncode == code
    assert p.stdout == ""  # the command never ran
    assert p.stderr.strip().splitlines() == [f"{words}: stopped, nothing written"]


def test_importing_the_command_line_from_python_leaves_the_signals_alone():
    code = (
        "import signal, roughsense.cli, roughsense.cli.entry;"
        "print(signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,"
        " signal.getsignal(signal.SIGINT) is signal.default_int_handler)"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.stdout.split() == ["True", "True"], p.stderr


def test_the_entry_points_go_through_the_entry():
    """The console script and ``python -m roughsense`` both install the early handlers."""
    from pathlib import Path

    import tomllib

    root = Path(__file__).resolve().parents[2]
    scripts = tomllib.loads((root / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["roughsense"] == "roughsense.cli.entry:main"
    for main in ("roughsense/__main__.py", "roughsense/cli/__main__.py"):
        assert "from roughsense.cli.entry import main" in (root / main).read_text()
