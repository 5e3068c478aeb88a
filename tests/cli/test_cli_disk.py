"""A full disk and an unwritable output folder (issue 14 items 6, 7): one line naming the file and
its folder, exit 2, nothing already written lost, no temporary file left; and ``-o DIR`` where a
file is expected. The full disk is a 2 MB tmpfs (root only: skipped with the reason otherwise);
the unwritable folder is immutable (``chattr +i``) for root, who bypasses permissions, else mode
0500."""

import os
import shutil
import subprocess

import numpy as np
import pytest

from roughsense.cli import main
from roughsense.config import Config
from roughsense.io.bags import write_bag
from tests.synth import make_map, make_run


@pytest.fixture(scope="module")
def cloud(tmp_path_factory):
    path = tmp_path_factory.mktemp("diskcloud") / "site.npy"
    np.save(path, make_map(seed=4))
    return path


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    return write_bag(
        tmp_path_factory.mktemp("diskbag") / "run.mcap",
        make_run(seed=7, length=3.0),
        Config().bag,
        fmt="ros2-mcap",
    )


@pytest.fixture
def tiny_disk(tmp_path):
    """A 2 MB tmpfs mounted for the test (root only)."""
    if os.geteuid() != 0:
        pytest.skip("a full disk is a 2 MB tmpfs, and mounting one needs root")
    if shutil.which("mount") is None:
        pytest.skip("no mount command")
    d = tmp_path / "disk"
    d.mkdir()
    r = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(d)], capture_output=True, text=True
    )
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", "-l", str(d)], capture_output=True)


def _fill(disk, leave: int) -> None:
    """Fill the disk up to ``leave`` free bytes."""
    st = os.statvfs(disk)
    free = st.f_bavail * st.f_frsize
    with open(disk / "filler", "wb") as f:
        f.write(b"\0" * max(0, free - leave))


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _one_line_error(err: str, *words: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def test_map_on_a_full_disk(cloud, tiny_disk, capsys):
    out = tiny_disk / "m"
    assert main(["map", str(cloud), "-o", str(out)]) == 0
    before = _snapshot(out)
    _fill(tiny_disk, leave=16 * 1024)
    capsys.readouterr()
    assert main(["map", str(cloud), "-o", str(out), "--layer", "z"]) == 2
    _one_line_error(capsys.readouterr().err, "no space left", str(out))
    after = _snapshot(out)
    assert {k: after[k] for k in before} == before  # nothing already written lost
    assert not [n for n in after if n.startswith(".")]  # no temporary file left


def test_run_on_a_full_disk_keeps_the_earlier_run(bag, tiny_disk, capsys):
    out = tiny_disk / "o"
    assert main(["run", str(bag), "-o", str(out)]) == 0
    before = _snapshot(out)
    _fill(tiny_disk, leave=64 * 1024)
    capsys.readouterr()
    assert main(["run", str(bag), "-o", str(out), "--force"]) == 2
    _one_line_error(capsys.readouterr().err, "no space left", str(out))
    assert _snapshot(out) == before
    assert sorted(p.name for p in tiny_disk.iterdir()) == ["filler", "o"]  # no staging left


@pytest.fixture
def unwritable(tmp_path):
    """A folder holding one file that cannot be written: immutable for root, else mode 0500."""
    d = tmp_path / "locked"
    d.mkdir()
    (d / "keep.txt").write_text("earlier output\n")
    if os.geteuid() == 0:
        if shutil.which("chattr") is None:
            pytest.skip("root bypasses permissions and chattr is not available to make the folder immutable")
        r = subprocess.run(["chattr", "+i", str(d)], capture_output=True, text=True)
        if r.returncode:
            pytest.skip(f"root bypasses permissions and chattr +i fails here: {r.stderr.strip()}")
        try:
            yield d
        finally:
            subprocess.run(["chattr", "-i", str(d)], capture_output=True)
    else:
        d.chmod(0o500)
        try:
            yield d
        finally:
            d.chmod(0o700)


@pytest.mark.parametrize("where", ["folder", "subfolder"])
def test_map_into_an_unwritable_folder(cloud, unwritable, capsys, where):
    out = unwritable if where == "folder" else unwritable / "new"
    assert main(["map", str(cloud), "-o", str(out)]) == 2
    _one_line_error(capsys.readouterr().err, str(out), "-o")
    assert sorted(p.name for p in unwritable.iterdir()) == ["keep.txt"]
    assert (unwritable / "keep.txt").read_text() == "earlier output\n"


def test_run_into_an_unwritable_folder(bag, unwritable, tmp_path, capsys):
    """A run's staging folder is created beside OUTDIR: an immutable parent is refused in one line."""
    assert main(["run", str(bag), "-o", str(unwritable / "o")]) == 2
    _one_line_error(capsys.readouterr().err, str(unwritable))
    assert sorted(p.name for p in unwritable.iterdir()) == ["keep.txt"]


@pytest.mark.parametrize(
    "argv",
    [
        ["config", "-o", "{d}"],
        ["config", "--preset", "borealtc", "-o", "{d}"],
        ["calibrate", "{npz}", "-o", "{d}"],
    ],
)
def test_output_file_given_as_a_folder(tmp_path, capsys, argv):
    from roughsense.core.costmap import CostMap
    from roughsense.core.grid import GridGeometry
    from roughsense.io.costmap_file import save_costmap

    g = GridGeometry.window_around(0.0, 0.0, 0.5, 2.0, "map")
    layers = {"v_pc": np.linspace(0.1, 0.9, g.size, dtype=np.float32).reshape(g.shape)}
    npz = save_costmap(CostMap(g, layers), tmp_path / "c_costmap.npz")
    d = tmp_path / "d"
    d.mkdir()
    assert main([a.format(d=d, npz=npz) for a in argv]) == 2
    _one_line_error(capsys.readouterr().err, f"-o {d}", "is a folder")
    assert list(d.iterdir()) == []


def test_output_file_under_a_file(tmp_path, capsys):
    f = tmp_path / "f.txt"
    f.write_text("x")
    assert main(["config", "-o", str(f / "c.yaml")]) == 2
    _one_line_error(capsys.readouterr().err, str(f), "existing file")


@pytest.mark.parametrize(
    "argv",
    [
        ["evaluate", "{d}", "-o", "{f}"],
        ["demo", "-o", "{f}"],
        ["batch", "{d}", "-o", "{f}"],
        ["imu", "{f}", "-o", "{f}/sub"],
        ["spectrum", "--stationary", "{f}", "--moving", "{f}", "-o", "{f}"],
    ],
)
def test_output_folder_given_as_a_file(tmp_path, capsys, argv):
    """-o naming an existing file (or a folder under one) where a folder is expected: one line."""
    f = tmp_path / "f.txt"
    f.write_text("kept\n")
    d = tmp_path / "d"
    d.mkdir()
    assert main([a.format(f=f, d=d) for a in argv]) == 2
    _one_line_error(capsys.readouterr().err, str(f), "expected a folder")
    assert f.read_text() == "kept\n" and list(d.iterdir()) == []


def test_write_error_messages():
    import errno

    from roughsense.io.atomic import write_error

    m = write_error(OSError(errno.ENOSPC, "No space left on device", "/data/.o.staging-12-ab/costmap.npz"))
    assert m.startswith("cannot write /data/o/costmap.npz: no space left") and "/data/o are unchanged" in m
    m = write_error(OSError(errno.EEXIST, "File exists", "/data/out"))
    assert m.startswith("cannot write /data/out: a file of that name exists")
    assert "in out/" in write_error(OSError(errno.EROFS, "Read-only file system"), "out/")
    assert write_error(OSError(errno.ENOENT, "No such file", "x")) is None
