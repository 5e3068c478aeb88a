"""SIGINT / SIGTERM / SIGHUP during ``roughsense run`` (issue 14, item 3): exit 130 / 143 / 129,
no traceback, and either the complete outputs of what was processed (``"partial": true``, the
reason, every file named in the summary) or a message saying they could not be written (the
folder then left as it was). Subprocess runs of a small simulated bag, the signal sent at chosen
points (by the process to itself, so the point is exact), and one sent from outside mid-replay."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from roughsense.config import Config
from roughsense.io.bags import write_bag
from tests.synth import make_run

ROOT = Path(__file__).resolve().parents[2]
CODES = {"SIGINT": 130, "SIGTERM": 143, "SIGHUP": 129}

# mode, signal name, n, then the roughsense arguments; the signal goes to this process at the n-th
# estimator update of the replay (feed), the n-th table written (write: once; write2: n and n + 1),
# during the kernel warm-up (warm), or comes from the test once FEEDING is printed (slow)
DRIVER = r"""
import os, signal, sys, time
from roughsense.app import pipeline
from roughsense.cli import main, run_cmd
from roughsense.core.estimator import Estimator

mode, sig, at = sys.argv[1], getattr(signal, sys.argv[2]), int(sys.argv[3])
n = {"feed": 0, "csv": 0, "replay": False}
real_feed, real_csv, real_warm = Estimator.feed, pipeline._csv, run_cmd.warm_kernels

def warm():
    if mode == "warm":
        os.kill(os.getpid(), sig)
    real_warm()
    n["replay"] = True  # count the replay's records only

def feed(self, rec):
    if not n["replay"]:
        return real_feed(self, rec)
    n["feed"] += 1
    if mode == "feed" and n["feed"] == at:
        os.kill(os.getpid(), sig)
    if mode == "slow":
        if n["feed"] == 1:
            print("FEEDING", flush=True)
        time.sleep(0.01)
    return real_feed(self, rec)

def csv(df, path):
    n["csv"] += 1
    if mode.startswith("write") and (n["csv"] == at or (mode == "write2" and n["csv"] == at + 1)):
        os.kill(os.getpid(), sig)
    return real_csv(df, path)

run_cmd.warm_kernels, Estimator.feed, pipeline._csv = warm, feed, csv
sys.exit(main(sys.argv[4:]))
"""


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    recs = make_run(seed=7, length=3.0)
    return write_bag(tmp_path_factory.mktemp("sigbag") / "run.mcap", recs, Config().bag, fmt="ros2-mcap")


def _run(mode, sig, at, bag, out, *extra):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-c", DRIVER, mode, sig, str(at), "run", str(bag), "-o", str(out), *extra]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=300)


def _check_partial(out, reason_word):
    s = json.loads((out / "summary.json").read_text())
    assert s["partial"] is True and reason_word in s["reason"]
    assert s["files"] == sorted(p.name for p in out.iterdir())
    assert "costmap.npz" in s["files"] and "updates.csv" in s["files"]
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")] == []
    return s


@pytest.mark.parametrize(
    ("sig", "word"), [("SIGINT", "Ctrl-C"), ("SIGTERM", "SIGTERM"), ("SIGHUP", "SIGHUP")]
)
def test_signal_mid_replay_writes_partial_outputs(bag, tmp_path, sig, word):
    out = tmp_path / "o"
    r = _run("feed", sig, 40, bag, out)
    assert r.returncode == CODES[sig], r.stderr
    assert "Traceback" not in r.stderr + r.stdout
    assert "flagged partial" in r.stderr and str(out) in r.stderr
    _check_partial(out, word)


def test_signal_during_warmup_writes_nothing(bag, tmp_path):
    out = tmp_path / "o"
    r = _run("warm", "SIGTERM", 0, bag, out)
    assert r.returncode == 143 and "Traceback" not in r.stderr
    assert "nothing written" in r.stderr
    assert not out.exists()


def test_one_signal_while_writing_completes_the_outputs(bag, tmp_path):
    out = tmp_path / "o"
    r = _run("write", "SIGINT", 2, bag, out)
    assert r.returncode == 130 and "Traceback" not in r.stderr
    assert "complete outputs" in r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["partial"] is False and s["files"] == sorted(p.name for p in out.iterdir())


def test_second_signal_while_writing_says_nothing_written(bag, tmp_path):
    out = tmp_path / "o"
    assert _run("none", "SIGINT", 0, bag, out).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    r = _run("write2", "SIGINT", 2, bag, out, "--force")
    assert r.returncode == 130 and "Traceback" not in r.stderr
    assert "could not be written" in r.stderr and "partial outputs written" not in r.stdout + r.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # the earlier run, untouched
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".o.")] == []


def test_sigint_from_outside_mid_replay(bag, tmp_path):
    out = tmp_path / "o"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-c", DRIVER, "slow", "SIGINT", "0", "run", str(bag), "-o", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        assert p.stdout.readline().strip() == "FEEDING"
        time.sleep(0.3)
        p.send_signal(signal.SIGINT)
        stdout, stderr = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 130, stderr
    assert "Traceback" not in stderr
    _check_partial(out, "Ctrl-C")


def test_error_raised_for_the_second_signal_while_writing_counts_as_interrupted(bag, tmp_path, monkeypatch):
    """open3d's import turns a KeyboardInterrupt into an ImportError: still "could not be written"."""
    from roughsense.app import pipeline

    out = tmp_path / "o"
    signals = pipeline.StopSignals()
    real = pipeline._csv
    calls = []

    def csv(df, path):
        calls.append(path)
        if len(calls) == 2:  # as the handler does on a second signal, then the library's own error
            signals.received, signals.raised = signal.SIGTERM, True
            raise ImportError("open3d: interrupted import")
        return real(df, path)

    monkeypatch.setattr(pipeline, "_csv", csv)
    with signals, pytest.raises(pipeline.RunInterrupted) as ei:
        pipeline.run_bag(bag, Config(), outdir=out, signals=signals)
    assert ei.value.exit_code == 143 and not ei.value.written
    assert "could not be written" in ei.value.message
    assert not out.exists() and [p for p in tmp_path.iterdir() if p.name.startswith(".o.")] == []


def test_ctrl_c_while_importing_the_commands(monkeypatch, capsys):
    import roughsense.cli as cli

    def boom():
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", boom)
    assert cli.main(["run", "x"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted (Ctrl-C): stopped, nothing written"
