"""The command line runs BLAS single-threaded unless the environment says otherwise (set when
``roughsense.cli`` is imported, before anything imports numpy)."""

import os
import subprocess
import sys

PROBE = (
    "import os, sys\n"
    "from roughsense import cli\n"
    "try:\n"
    "    cli.main(['--version'])\n"
    "except SystemExit:\n"
    "    pass\n"
    "print(os.environ.get('OPENBLAS_NUM_THREADS'), os.environ.get('MKL_NUM_THREADS'), 'numpy' in sys.modules)\n"
)


def _run(env_extra: dict) -> str:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, check=True)
    return out.stdout.strip().splitlines()[-1]


def test_blas_single_threaded_by_default_and_before_numpy():
    assert _run({}) == "1 1 False"  # numpy not imported yet: the setting takes effect


def test_the_users_setting_wins():
    assert _run({"OPENBLAS_NUM_THREADS": "2"}) == "2 1 False"
