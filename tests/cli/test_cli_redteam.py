"""Cases found by the red-team audit (``fuzz/redteam.py``, issue 14), kept as fast tests: each is
one line on stderr naming the input, exit 2 (or a usable result that says what it did)."""

from __future__ import annotations

import errno
import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from roughsense.cli import main
from roughsense.config import Config
from roughsense.io.atomic import write_error
from roughsense.io.bags import write_bag
from roughsense.io.clouds import write_cloud
from tests.conftest import noisy_plane
from tests.synth import make_run

ROOT = Path(__file__).resolve().parents[2]


def _one_line(err: str) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    return lines[0]


def test_config_key_given_twice(tmp_path, capsys):
    c = tmp_path / "c.yaml"
    c.write_text("grid:\n  resolution: 0.25\n  min_points: 5\n  resolution: 0.5\n")
    assert main(["config", "--config", str(c)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert str(c) in line and "key 'resolution' given twice (lines 2 and 4)" in line


@pytest.mark.parametrize(
    "argv,words",
    [
        (["map", "m.ply", "--pose", "0", "0x10", "0"], ["roughsense map: argument --pose", "'0x10'"]),
        (["map", "m.ply", "--pose", "0", "-inf", "0"], ["roughsense map: argument --pose"]),
        (["mapp"], ["invalid choice: 'mapp'"]),
        (["export", "x.npz", "-f", "nav2"], ["-o/--output"]),
    ],
)
def test_usage_errors_are_one_line(capsys, argv, words):
    with pytest.raises(SystemExit) as e:
        main(argv)
    assert e.value.code == 2
    line = _one_line(capsys.readouterr().err)
    assert line.endswith("--help)")
    for w in words:
        assert w in line, line


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    recs = make_run(seed=7, length=1.5)
    return write_bag(tmp_path_factory.mktemp("rtbag") / "run.bag", recs, Config().bag, fmt="ros1")


def test_topic_of_the_wrong_type_is_one_line(bag, tmp_path, capsys):
    c = tmp_path / "c.yaml"
    c.write_text("bag:\n  imu_topic: /cloud_map\n")
    assert main(["run", str(bag), "--config", str(c), "-o", str(tmp_path / "o")]) == 2
    line = _one_line(capsys.readouterr().err)
    assert (
        "topic /cloud_map (IMU, bag.imu_topic) has type sensor_msgs/msg/PointCloud2, expected "
        "sensor_msgs/msg/Imu (the bag's topics of that type: /livox/imu (sensor_msgs/msg/Imu, "
    ) in line
    assert str(bag) in line and not (tmp_path / "o").exists()


def test_write_error_names_what_was_written(tmp_path):
    a, b = tmp_path / "m_costmap.npz", tmp_path / "config.yaml"
    a.write_bytes(b"x")
    b.write_text("y")
    e = OSError(errno.EFBIG, "File too large", str(tmp_path / "m_v_pc.png"))
    m = write_error(e, tmp_path, [a, b, tmp_path / "gone.csv"])  # gone: a dropped staging's
    assert m is not None and m.startswith(f"cannot write {tmp_path / 'm_v_pc.png'}: file too large")
    assert (
        "written before it, each complete: 2 file(s) (m_costmap.npz, config.yaml); the others unchanged" in m
    )
    assert "are unchanged" in write_error(e, tmp_path, [])  # type: ignore[operator]


def test_map_on_a_file_size_limit_names_the_files_written(tmp_path):
    """RLIMIT_FSIZE (any user; a full disk needs root for a tmpfs): the cost map and config fit,
    the figure does not: one line naming both written files, each complete, exit 2."""
    cloud = write_cloud(tmp_path / "m.ply", noisy_plane(20, 4.0, 0.01, seed=3))
    out = tmp_path / "out"

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (40_000, 40_000))

    env = dict(os.environ, PYTHONPATH=str(ROOT), ROUGHSENSE_PROGRESS="0")
    r = subprocess.run(
        [sys.executable, "-m", "roughsense", "map", str(cloud), "-o", str(out), "-q"],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        preexec_fn=limit,
        timeout=120,
    )
    assert r.returncode == 2, r.stderr
    line = _one_line(r.stderr)
    assert "file too large" in line and "written before it, each complete" in line
    from roughsense.io.costmap_file import load_costmap

    names = {p.name for p in out.iterdir()}
    assert "m_costmap.npz" in names and "m_costmap.npz" in line
    load_costmap(out / "m_costmap.npz")  # complete
    assert not [n for n in names if n.startswith(".")]


def test_export_of_a_partial_run_warns(bag, tmp_path, capsys):
    from roughsense.io.costmap_file import load_costmap, save_costmap

    run = tmp_path / "run"
    assert main(["run", str(bag), "-o", str(run), "-q"]) == 0
    cm = load_costmap(run / "costmap.npz")
    save_costmap(type(cm)(cm.geometry, dict(cm.layers), {**cm.meta, "partial": True}), run / "costmap.npz")
    s = json.loads((run / "summary.json").read_text())
    s.update(partial=True, reason="interrupted (Ctrl-C) after 3 updates")
    (run / "summary.json").write_text(json.dumps(s))
    capsys.readouterr()
    with pytest.warns(
        UserWarning, match=r"is the map of a partial run \(interrupted \(Ctrl-C\) after 3 updates\)"
    ):
        assert main(["export", str(run), "-f", "nav2", "-o", str(tmp_path / "e" / "m.yaml")]) == 0
    assert (tmp_path / "e" / "m.yaml").is_file()


def test_signal_while_the_interpreter_exits_keeps_the_exit_code(tmp_path):
    """A SIGTERM after the command has finished (here from an atexit hook, i.e. during the
    interpreter's shutdown) killed the process silently (exit -15) over complete outputs."""
    code = (
        "import atexit, os, signal, sys\n"
        "atexit.register(lambda: os.kill(os.getpid(), signal.SIGTERM))\n"
        "from roughsense.cli import main\n"
        f"sys.argv = ['roughsense', 'config', '-o', {str(tmp_path / 'c.yaml')!r}]\n"
        "sys.exit(main())\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 0, (r.returncode, r.stderr)
    assert (tmp_path / "c.yaml").is_file() and "Traceback" not in r.stderr


def test_standard_output_closed_by_its_reader(tmp_path):
    """``roughsense map ... | head -1``: a BrokenPipeError traceback at the first line printed
    after the pipe closed, and the outputs after it never written. Now every output is written."""
    cloud = write_cloud(tmp_path / "m.ply", noisy_plane(20, 3.0, 0.01, seed=4))
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT), ROUGHSENSE_PROGRESS="0")
    p = subprocess.Popen(
        [sys.executable, "-m", "roughsense", "map", str(cloud), "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        cwd=ROOT,
    )
    p.stdout.close()  # type: ignore[union-attr]  # the reader is gone before the first line
    err = p.stderr.read().decode()  # type: ignore[union-attr]
    assert p.wait(timeout=120) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert sorted(x.name for x in out.iterdir()) == [
        "config.yaml",
        "m_costmap.npz",
        "m_v_pc.ply",
        "m_v_pc.png",
    ]


@pytest.mark.parametrize(
    "opts,words",
    [
        (["--bands", "nan", "3"], "--bands nan 3: expected two finite shifts in cells, 0 < S1 < S2"),
        (["--bands", "5", "2"], "--bands 5 2: expected"),
        (["--bands", "-1", "2"], "--bands -1 2: expected"),
        (["--max-shift", "0"], "--max-shift 0: expected a number of cells >= 1"),
    ],
)
def test_evaluate_options_checked_first(tmp_path, capsys, opts, words):
    assert main(["evaluate", str(tmp_path), *opts]) == 2  # before the folder is read
    assert words in _one_line(capsys.readouterr().err)


def test_info_csv_naming_a_folder_is_refused_before_the_bag_is_read(tmp_path, capsys):
    assert main(["info", str(tmp_path / "none.bag"), "--csv", str(tmp_path)]) == 2
    assert f"--csv {tmp_path}: is a folder" in _one_line(capsys.readouterr().err)
