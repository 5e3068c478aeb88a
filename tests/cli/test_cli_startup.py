"""Start-up stays light: ``roughsense --help``, ``config`` and the commands' ``--help`` import no
numerics, plotting or Open3D (checked in a fresh interpreter); ``roughsense warmup``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from roughsense.cli import ConfigChoices, main

HEAVY = ("numba", "open3d", "matplotlib", "scipy", "pandas", "rosbags")


def imported_by(argv: list[str]) -> list[str]:
    code = (
        "import sys, io, contextlib, json\n"
        "from roughsense.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({argv!r})\n"
        "    except SystemExit:\n"
        "        pass\n"
        f"print(json.dumps(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["config"], ["map", "--help"], ["run", "--help"], ["info", "--help"], ["warmup", "--help"]],
)
def test_help_and_config_import_nothing_heavy(argv):
    assert imported_by(argv) == []


def test_engine_choices_are_the_engines():
    from roughsense.core.roughness import ENGINES

    assert tuple(ConfigChoices("roughness", "engine")) == tuple(ENGINES)


def test_warmup_runs(capsys):
    assert main(["warmup", "--part", "map"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("warmup: ")


def test_warmup_of_the_run_covers_the_observation_kernel():
    """In a fresh interpreter, ``warm(("run",))`` gives the estimator's kernels their signatures
    (loaded from the cache or compiled), the cell observation's included: a real run's first
    update then compiles nothing (its timing table's compile_s stays 0)."""
    code = (
        "from roughsense.cli.warmup_cmd import warm\n"
        "warm(('run',))\n"
        "from roughsense.core import vibration as vb\n"
        "print(len(vb._moving_sum.signatures))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip().splitlines()[-1] == "1"
