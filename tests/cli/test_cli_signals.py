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


def test_second_signal_while_writing_says_nothing_written(bag, complete_run, tmp_path):
    import shutil

    out = tmp_path / "o"
    shutil.copytree(complete_run, out)  # an earlier complete run (made once for the module)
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


# -- every command (issue 14 item 3): roughsense.cli.main's SignalGuard -----------------------------
# mode, signal name, n, then the roughsense arguments. The signal goes to this process:
#   numba:   in the n-th Python callback of a numba-compiled kernel (numba.core.serialize's
#            _numba_unpickle, called from inside the kernel: where Ctrl-C used to segfault map;
#            numba-replay: the n-th from the replay's first record on);
#            the wrapper is compiled under numba's file name, as the real callback is
#   import:  while open3d's compiled module is being imported (an ImportError traceback before)
#   written: once the n-th file is put in place (the others not yet written)
#   hang:    prints WRITING at the n-th table of a run and waits there (SIGKILL from the test)
#   hangtemp: prints WRITING when the n-th file is written (its temporary file, before the
#            rename) and waits there
DRIVER_ANY = r"""
import os, signal, sys, time
mode, sig, at = sys.argv[1], getattr(signal, sys.argv[2]), int(sys.argv[3])
n = {"calls": 0}
if mode.startswith("numba"):
    import numba.core.serialize as ser
    real = ser._numba_unpickle
    n["counting"] = mode == "numba"
    if mode == "numba-replay":  # count the callbacks from the replay's first record on
        from roughsense.cli import run_cmd
        from roughsense.core.estimator import Estimator
        real_feed, real_warm = Estimator.feed, run_cmd.warm_kernels
        def warm():
            real_warm()
            n["replay"] = True
        def feed(self, rec):
            n["counting"] = n.get("replay", False)
            return real_feed(self, rec)
        Estimator.feed, run_cmd.warm_kernels = feed, warm
    src = "def wrap(*a):\n    n['calls'] += n['counting']\n    if n['counting'] and n['calls'] == at:\n        os.kill(os.getpid(), sig)\n    return real(*a)\n"
    ns = {"n": n, "at": at, "os": os, "sig": sig, "real": real}
    exec(compile(src, ser.__file__, "exec"), ns)
    ser._numba_unpickle = ns["wrap"]
elif mode == "import":
    import importlib.abc
    class Hook(importlib.abc.MetaPathFinder):  # a module imported by open3d's C++ module init
        def find_spec(self, name, path=None, target=None):
            if name == "open3d.pybind":
                n["calls"] = 1
            elif n["calls"] == 1 and not name.startswith("open3d"):
                n["calls"] = 2
                print("SIGNAL FROM", name, file=sys.stderr)
                os.kill(os.getpid(), sig)
            return None
    sys.meta_path.insert(0, Hook())
elif mode == "written":
    from roughsense.io import atomic
    real = atomic._note_written
    def note(p):
        real(p)
        n["calls"] += 1
        if n["calls"] == at:
            os.kill(os.getpid(), sig)
    atomic._note_written = note
elif mode == "hang":
    from roughsense.app import pipeline
    real_csv = pipeline._csv
    def csv(df, path):
        n["calls"] += 1
        if n["calls"] == at and ".staging-" in str(path):
            print("WRITING", flush=True)
            time.sleep(600)
        return real_csv(df, path)
    pipeline._csv = csv
elif mode == "hangtemp":
    from roughsense.io import atomic
    real_umask = atomic.honour_umask
    def umask(path, directory=False):
        n["calls"] += 1
        if n["calls"] == at:
            print("WRITING", path, flush=True)
            time.sleep(600)
        return real_umask(path, directory)
    atomic.honour_umask = umask
from roughsense.cli import main
sys.exit(main(sys.argv[4:]))
"""


def _any(mode, sig, at, *args, timeout=300):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-c", DRIVER_ANY, mode, sig, str(at), *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT, timeout=timeout)


@pytest.fixture(scope="module")
def cloud(tmp_path_factory):
    """A 20k-point binary PLY (read with Open3D, binned and fitted by numba kernels)."""
    import numpy as np

    from tests.synth import make_map

    pts = make_map(seed=3)
    path = tmp_path_factory.mktemp("sigcloud") / "site.ply"
    n = len(pts)
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {n}\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
    path.write_bytes(header.encode() + np.ascontiguousarray(pts, "<f8").tobytes())
    return path


def _clean(r):
    text = r.stdout + r.stderr
    assert "Traceback" not in text and "Error" not in text and "Open3D" not in text, r.stderr
    assert r.returncode > 0, "killed by a signal instead of exiting"


@pytest.mark.parametrize(("sig", "at"), [("SIGINT", 1), ("SIGTERM", 3), ("SIGHUP", 6)])
def test_map_signal_inside_a_compiled_kernel(cloud, tmp_path, sig, at):
    """The kernel returns, the signal is raised in Python: exit 130/143/129, no segfault."""
    r = _any("numba", sig, at, "map", str(cloud), "-o", str(tmp_path / "m"))
    _clean(r)
    assert r.returncode == CODES[sig]
    assert r.stderr.strip().endswith("stopped, nothing written")
    assert not any((tmp_path / "m").glob("*costmap*"))


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_map_signal_while_importing_open3d(cloud, tmp_path, sig):
    """Held until the import is complete (no ImportError, no half-initialised Open3D), then raised."""
    r = _any("import", sig, 0, "map", str(cloud), "--engine", "open3d", "-o", str(tmp_path / "m"))
    _clean(r)
    assert r.returncode == CODES[sig]
    assert "nothing written" in r.stderr


def test_map_signal_while_writing_names_the_complete_files(cloud, tmp_path):
    import numpy as np

    out = tmp_path / "m"
    r = _any("written", "SIGHUP", 2, "map", str(cloud), "-o", str(out))
    _clean(r)
    assert r.returncode == 129
    # the outputs are written concurrently (app/concurrent_writes): the signal after the second
    # one lets those under way finish, and the message names exactly the files there (no temp file)
    import re

    m = re.search(r"(\d) file\(s\) written, each complete \((.*)\), the others not written", r.stderr)
    assert m and int(m.group(1)) >= 2, r.stderr
    named = sorted(Path(f).name for f in m.group(2).split(", "))
    assert sorted(p.name for p in out.iterdir()) == named
    assert set(named) <= {"config.yaml", "site_costmap.npz", "site_v_pc.ply", "site_v_pc.png"}
    if "site_costmap.npz" in named:
        with np.load(out / "site_costmap.npz") as z:  # complete: every layer loads
            assert all(z[k].size for k in z.files)


@pytest.fixture(scope="module")
def complete_run(bag, tmp_path_factory):
    """A complete run folder of ``bag`` (in process), to copy under a test's run."""
    from roughsense.app.pipeline import run_bag

    out = tmp_path_factory.mktemp("complete") / "o"
    run_bag(bag, Config(), outdir=out)
    return out


def test_sigkill_while_writing_a_run_over_a_complete_one(bag, complete_run, tmp_path):
    """The folder keeps the complete run; the killed run's staging is removed by the next run."""
    import shutil

    from roughsense.app.pipeline import run_bag

    out = tmp_path / "o"
    shutil.copytree(complete_run, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0", PYTHONPATH=str(ROOT))
    cmd = [
        sys.executable,
        "-c",
        DRIVER_ANY,
        "hang",
        "SIGKILL",
        "3",
        "run",
        str(bag),
        "-o",
        str(out),
        "--force",
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        assert p.stdout.readline().strip() == "WRITING", p.stderr.read() if p.poll() is not None else ""
        p.kill()
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert {q.name: q.read_bytes() for q in out.iterdir()} == before  # the complete run, untouched
    assert [q for q in tmp_path.iterdir() if q.name.startswith(".o.staging-")], "no staging left?"
    res = run_bag(bag, Config(), outdir=out, force=True)  # the next run removes the killed one's
    assert [q.name for q in tmp_path.iterdir() if q.name.startswith(".o.")] == []
    assert sorted(q.name for q in out.iterdir()) == sorted(q.name for q in res.written)
    s = json.loads((out / "summary.json").read_text())
    assert s["partial"] is False and s["files"] == sorted(q.name for q in out.iterdir())


def test_evaluate_adds_to_the_run_as_a_whole(complete_run, tmp_path, capsys):
    """The eval_* files are committed with the run (the summary names them); the run's own files
    are the same files (hard links), unchanged."""
    import shutil

    from roughsense.cli import main

    out = tmp_path / "o"
    shutil.copytree(complete_run, out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.name != "summary.json"}
    assert main(["evaluate", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    s = json.loads((out / "summary.json").read_text())
    assert s["files"] == names and "eval_summary.json" in names and "eval_pairs.csv" in names
    assert {n: (out / n).read_bytes() for n in before} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_signal_during_the_evaluation_leaves_the_run_as_it_was(complete_run, tmp_path):
    import shutil

    out = tmp_path / "o"
    shutil.copytree(complete_run, out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    r = _any("written", "SIGTERM", 2, "evaluate", str(out))
    _clean(r)
    assert r.returncode == 143 and r.stderr.strip().endswith("stopped, nothing written")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_lazy_import_gives_back_the_keyboard_interrupt(monkeypatch):
    import importlib

    from roughsense import lazy

    def init_failed(name):  # as an extension's init interrupted by Ctrl-C raises it
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as e:
            raise ImportError("initialization failed") from e

    monkeypatch.setattr(importlib, "import_module", init_failed)
    with pytest.raises(KeyboardInterrupt):
        lazy.import_module("open3d")
    monkeypatch.setattr(importlib, "import_module", lambda name: (_ for _ in ()).throw(ImportError("no")))
    with pytest.raises(ImportError, match="no"):
        lazy.import_module("nothing")


def test_sigkill_while_writing_a_map(cloud, tmp_path):
    """Each file complete or absent (the one being written is a hidden temporary file); the next
    write into the folder removes the killed process's temporary file."""
    import numpy as np

    from roughsense.cli import main

    out = tmp_path / "m"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0", PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "-c", DRIVER_ANY, "hangtemp", "SIGKILL", "2", "map", str(cloud), "-o", str(out)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT)
    try:
        line = p.stdout.readline().split()
        assert line[:1] == ["WRITING"], p.stderr.read() if p.poll() is not None else line
        p.kill()
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    names = sorted(q.name for q in out.iterdir())
    temps = [n for n in names if n.startswith(".")]
    done = [n for n in names if not n.startswith(".")]
    # the outputs are written concurrently (app/concurrent_writes): the one held is a temporary
    # file, others may be complete or temporary too (all the killed process's, removed below)
    assert Path(line[1]).name in temps and all(f".tmp-{p.pid}-" in t for t in temps)
    assert set(done) <= {"config.yaml", "site_costmap.npz", "site_v_pc.ply", "site_v_pc.png"}
    if "site_costmap.npz" in done:
        with np.load(out / "site_costmap.npz") as z:
            assert all(z[k].size for k in z.files)
    assert main(["map", str(cloud), "-o", str(out), "-q"]) == 0
    names = sorted(q.name for q in out.iterdir())
    assert not [n for n in names if n.startswith(".")]  # the killed one's temporary file removed
    assert names == ["config.yaml", "site_costmap.npz", "site_v_pc.ply", "site_v_pc.png"]


def test_guard_holds_signals_in_a_deferred_block_and_raises_at_its_end():
    from roughsense.app.signals import RunInterrupted, SignalGuard, held

    done, before = [], signal.getsignal(signal.SIGTERM)
    with SignalGuard() as g:
        with pytest.raises(RunInterrupted) as ei, held():
            os.kill(os.getpid(), signal.SIGHUP)
            for _ in range(1000):  # Python code runs on: the signal is held
                done.append(1)
        assert len(done) == 1000 and ei.value.exit_code == 129 and g.received == signal.SIGHUP
        with pytest.raises(RunInterrupted) as ei:  # outside a block: raised at once, as Ctrl-C is
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(10**6):
                time.sleep(0.01)
        assert ei.value.exit_code == 143 and "SIGTERM" in ei.value.message
    assert signal.getsignal(signal.SIGTERM) is before  # put back


def test_run_ctrl_c_inside_a_compiled_kernel_mid_replay(bag, tmp_path):
    """Was ``SystemError: CPUDispatcher(...) returned a result with an exception set``, exit 2: the
    flag stops the replay at the next record, the partial outputs are written."""
    out = tmp_path / "o"
    r = _any("numba-replay", "SIGINT", 5, "run", str(bag), "-o", str(out))
    _clean(r)
    assert r.returncode == 130 and "flagged partial" in r.stderr
    _check_partial(out, "Ctrl-C")


def test_export_signal_after_its_first_file_ends_the_pair_complete(complete_run, tmp_path):
    """A Nav2 map is a .yaml and its image: a signal after the first is held until both are written."""
    r = _any(
        "written", "SIGTERM", 1, "export", str(complete_run), "--format", "nav2", "-o", str(tmp_path / "map")
    )
    _clean(r)
    assert r.returncode == 143 and "2 file(s) written, each complete" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["map.pgm", "map.yaml"]


@pytest.mark.parametrize("kind", ["__del__", "weakref"])
def test_signal_inside_a_finalizer_is_raised_after_it(kind):
    """A signal handled while the garbage collector runs a finalizer (found by fuzz/redteam.py:
    SIGTERM during `evaluate`, matplotlib's weakref callbacks): raised in there, it was printed
    ("Exception ignored in ...", a traceback) and dropped, the command going on to exit 0."""
    import weakref

    from roughsense.app.signals import RunInterrupted, SignalGuard

    class Obj:
        def __del__(self):
            if kind == "__del__":
                os.kill(os.getpid(), signal.SIGTERM)

    after = []
    with SignalGuard(), pytest.raises(RunInterrupted) as ei:
        x = Obj()
        if kind == "weakref":
            d = weakref.WeakValueDictionary()
            d["x"] = x
            _ = weakref.ref(x, lambda r: os.kill(os.getpid(), signal.SIGTERM))
        del x  # the finalizer runs here; the signal must survive it
        after.append("next line")
        after.append("and the one after")
    assert ei.value.signum == signal.SIGTERM and len(after) <= 1
