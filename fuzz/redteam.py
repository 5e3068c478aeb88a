"""Red-team audit of the command line (issue 14): every concrete case of the issue's text, and
more of the same class, replayed against ``python -m roughsense`` in subprocesses, each checked
the way a hostile user would look at it.

    python fuzz/redteam.py                 # every case (a few minutes on 2 cores)
    python fuzz/redteam.py -k bag -k ply   # the cases whose name contains one of the words
    python fuzz/redteam.py --list          # the case names
    python fuzz/redteam.py --markdown out.md --seed 3

What is checked, per case:

* the exit code (2 for bad input or a partial run, 130 / 143 / 129 for SIGINT / SIGTERM / SIGHUP,
  0 where the input is usable: a far point, PyYAML's ``1.0e6``, ...);
* no ``Traceback`` (nor a Python exception's repr) on stdout or stderr;
* an error is ONE line, ``error: ...``, naming the file, key or value given (the case says which);
* no corrupt map: the output folder of a failed command holds what it held before (nothing, or the
  earlier complete run, byte for byte);
* no stale or mixed run folder: no hidden ``.NAME.tmp-* / .staging-* / .replaced-*`` left beside it,
  and a run folder's ``summary.json`` names exactly the files in it;
* the peak RSS of the process (``wait4``), bounded where the input claims a huge size.

Exit status: 0 when every case passed, 1 otherwise. The table goes to stdout (``--markdown`` also
writes it as Markdown). Fixtures are written with the project's own writers into a temporary
folder (``--keep`` keeps it). Root is needed for the immutable folder (``chattr +i``) and the
full disk (a 2 MB tmpfs); without it those cases use RLIMIT_FSIZE or are reported as skipped.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import json
import os
import random
import re
import resource
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

CODES = {"SIGINT": 130, "SIGTERM": 143, "SIGHUP": 129}
HIDDEN = re.compile(r"^\..+\.(tmp|staging|replaced)-\d+-")
PY_ERROR = re.compile(r"Traceback|^\w+(Error|Exception): |Fatal Python error|Segmentation fault", re.M)


# ----------------------------------------------------------------------------------- records
@dataclasses.dataclass
class Case:
    """One hostile invocation and what must hold after it."""

    name: str
    argv: list[str]
    expect: tuple[int, ...] = (2,)  #: accepted exit codes
    names: tuple[str, ...] = ()  #: words the error line must contain (file, key, value)
    out: Path | None = None  #: output folder (or file) that must be left as it was on failure
    expect_partial: bool = False  #: exit 2 with a run folder flagged partial (not an error line)
    signal: tuple[str, float] | None = None  #: (name, delay [s]) sent from outside
    env: dict = dataclasses.field(default_factory=dict)
    umask: int | None = None
    fsize: int | None = None  #: RLIMIT_FSIZE [bytes] (SIGXFSZ ignored: writes fail with EFBIG)
    rss_mb: float | None = None  #: peak RSS bound [MB]
    timeout: float = 180.0
    check: Callable[[Case, subprocess.CompletedProcess], list[str]] | None = None
    setup: Callable[[], None] | None = None
    teardown: Callable[[], None] | None = None
    skip: str = ""  #: why this case cannot run here
    driver: str | None = None  #: python source run instead of ``-m roughsense`` (argv follows)
    background: Callable[[], Callable[[], None]] | None = None  #: started with the process; returns its stop
    duration: Callable[[], float] | None = None  #: the signal's delay is this fraction of its run time
    close_stdout: bool = False  #: its standard output a pipe closed at once
    signal_after: object = None  #: a threading.Event: the signal's delay counts from when it is set
    before: object = None  #: the snapshot of ``out`` before the command (set when it runs)


@dataclasses.dataclass
class Result:
    case: str
    code: int | None
    seconds: float
    rss_mb: float
    ok: bool
    problems: list[str]
    first_line: str


# ----------------------------------------------------------------------------------- helpers
def snapshot(p: Path | None) -> object:
    """Names, sizes and content hashes under ``p`` (None: absent)."""
    if p is None or not p.exists():
        return None
    if p.is_file():
        return hashlib.sha1(p.read_bytes()).hexdigest()
    return {
        str(q.relative_to(p)): (hashlib.sha1(q.read_bytes()).hexdigest() if q.is_file() else "dir")
        for q in sorted(p.rglob("*"))
    }


def hidden_left(p: Path | None) -> list[str]:
    if p is None:
        return []
    where = [p.parent] + ([p] if p.is_dir() else [])
    return [q.name for d in where if d.is_dir() for q in d.iterdir() if HIDDEN.match(q.name)]


def run_folder_problems(out: Path) -> list[str]:
    """A run folder's summary names exactly its files; a partial one says why."""
    s = out / "summary.json"
    if not s.is_file():
        return [f"{out}: no summary.json"]
    try:
        summary = json.loads(s.read_text())
    except ValueError as e:
        return [f"{s}: not JSON ({e})"]
    have = sorted(x.name for x in out.iterdir())
    if summary.get("files") != have:
        return [f"summary files {summary.get('files')} != folder {have}"]
    if summary.get("partial") and not summary.get("reason"):
        return ["partial without a reason"]
    return []


def _preexec(case: Case) -> Callable[[], None]:
    def pre():
        os.setsid()  # its own process group: a signal to it reaches nobody else
        if case.umask is not None:
            os.umask(case.umask)
        if case.fsize is not None:
            signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (case.fsize, case.fsize))

    return pre


def execute(case: Case) -> Result:
    if case.skip:
        return Result(case.name, None, 0.0, 0.0, True, [f"skipped: {case.skip}"], "")
    before = case.before = snapshot(case.out)
    if case.setup:
        case.setup()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", ROUGHSENSE_PROGRESS="0", PYTHONPATH=str(ROOT))
    env.update(case.env)
    cmd = (
        [sys.executable, "-c", case.driver, *case.argv]
        if case.driver
        else [sys.executable, "-m", "roughsense", *case.argv]
    )
    delay = case.signal[1] * (case.duration() if case.duration else 1.0) if case.signal else 0.0
    t0 = time.monotonic()
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe:
        proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE if case.close_stdout else fo,
            stderr=fe,
            env=env,
            cwd=ROOT,
            preexec_fn=_preexec(case),
        )
        if case.close_stdout:  # `roughsense ... | head`: the reader gone before the first line
            proc.stdout.close()  # type: ignore[union-attr]
        stop = case.background() if case.background else None
        try:
            if case.signal:
                if case.signal_after is not None:
                    case.signal_after.wait(120)
                time.sleep(delay)
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, getattr(signal, case.signal[0]))
            deadline = time.monotonic() + case.timeout
            while True:
                pid, status, ru = os.wait4(proc.pid, os.WNOHANG)
                if pid:
                    break
                if time.monotonic() > deadline:
                    os.killpg(proc.pid, signal.SIGKILL)
                    pid, status, ru = os.wait4(proc.pid, 0)
                    break
                time.sleep(0.02)
            proc.returncode = os.waitstatus_to_exitcode(status)
        finally:
            if stop:
                stop()
            if case.teardown:
                case.teardown()
        seconds = time.monotonic() - t0
        fo.seek(0)
        fe.seek(0)
        stdout = fo.read().decode("utf-8", "replace")
        stderr = fe.read().decode("utf-8", "replace")
    r = subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)
    rss = ru.ru_maxrss / 1024.0
    problems = judge(case, r, before, seconds)
    if case.rss_mb is not None and rss > case.rss_mb:
        problems.append(f"peak RSS {rss:.0f} MB > {case.rss_mb:.0f} MB")
    lines = [x for x in stderr.splitlines() if x.strip()]
    first = next((x for x in lines if x.startswith("error:")), lines[-1] if lines else "")
    return Result(case.name, r.returncode, seconds, rss, not problems, problems, first)


def judge(case: Case, r: subprocess.CompletedProcess, before: object, seconds: float) -> list[str]:
    bad: list[str] = []
    if r.returncode not in case.expect:
        bad.append(f"exit {r.returncode}, expected {'/'.join(map(str, case.expect))}")
    if seconds >= case.timeout:
        bad.append(f"hung ({seconds:.0f} s)")
    text = r.stdout + r.stderr
    if m := PY_ERROR.search(text):
        bad.append(f"traceback / exception text: {text[m.start() : m.start() + 120]!r}")
    lines = [x for x in r.stderr.splitlines() if x.strip()]
    errors = [x for x in lines if x.startswith("error:")]
    if r.returncode == 2 and not case.expect_partial:
        others = [x for x in lines if not x.startswith(("error:", "warning:"))]
        if len(errors) != 1 or others:
            bad.append(f"not one error line: {lines[:4]}")
        for w in case.names:
            if errors and w not in errors[0]:
                bad.append(f"error line does not name {w!r}")
        if case.out is not None and snapshot(case.out) != before:
            after = snapshot(case.out)
            if errors and "written before it, each complete" in errors[0]:
                bad += _complete_maps(case.out)  # files it names as written: they must load
            elif not (before is None and after == {}):  # an empty folder created is tolerated
                bad.append(f"{case.out} changed by a failed command")
    if case.out is not None and (left := hidden_left(case.out)):
        bad.append(f"hidden files left: {left}")
    if case.check:
        bad += case.check(case, r)
    return bad


# ---------------------------------------------------------------------------------- fixtures
class Fixtures:
    """The intact inputs, written once with the project's writers."""

    def __init__(self, d: Path, rng: random.Random):
        import numpy as np

        from roughsense.config import Config
        from roughsense.io.bags import ros_messages, write_bag
        from roughsense.io.bags.mcap_ros1 import write_ros1_mcap
        from tests.synth import make_map, make_run

        self.d, self.rng = d, rng
        self.np = np
        pts = make_map(seed=3)
        self.pts = pts
        utm = pts + (5.4e6, 4.3e5, 120.0)
        self.n = len(pts)
        self.ply = self._ply("map.ply", pts)
        self.ply_utm = self._ply("utm.ply", utm)
        self.ply_ascii = d / "ascii.ply"
        head = f"ply\nformat ascii 1.0\nelement vertex {self.n}\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
        self.ply_ascii.write_text(head + "".join(f"{x:.6f} {y:.6f} {z:.6f}\n" for x, y, z in pts))
        self.pcd = d / "map.pcd"
        self.pcd.write_bytes(
            (
                f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
                f"WIDTH {self.n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {self.n}\nDATA binary\n"
            ).encode()
            + np.ascontiguousarray(pts, "<f8").tobytes()
        )
        self.npy = d / "map.npy"
        np.save(self.npy, pts)
        self.cfg = Config()
        recs = make_run(seed=7, length=3.0)
        self.bags = {
            "ros1": write_bag(d / "run.bag", recs, self.cfg.bag, fmt="ros1"),
            "ros2": write_bag(d / "run_sqlite", recs, self.cfg.bag, fmt="ros2"),
            "mcap": write_bag(d / "run.mcap", recs, self.cfg.bag, fmt="ros2-mcap"),
            "ros1mcap": write_ros1_mcap(d / "run_ros1.mcap", ros_messages(recs, self.cfg.bag, "ros1")),
        }
        self.recs = recs
        self.imu_csv = d / "imu.csv"
        t = np.arange(2000) / 200.0
        a = np.random.default_rng(1).normal(0, 0.5, (2000, 3)) + (0, 0, 9.81)
        self.imu_csv.write_text(
            "time,ax,ay,az\n" + "".join(f"{ti:.4f},{x:.5f},{y:.5f},{z:.5f}\n" for ti, (x, y, z) in zip(t, a))
        )
        # one complete run, to be copied where a case needs an earlier run
        self.run_done = d / "complete_run"
        r = subprocess.run(
            [
                sys.executable,
                "-m",
                "roughsense",
                "run",
                str(self.bags["mcap"]),
                "-o",
                str(self.run_done),
                "-q",
            ],
            capture_output=True,
            text=True,
            cwd=ROOT,
            env=dict(os.environ, PYTHONPATH=str(ROOT)),
        )
        if r.returncode:
            raise SystemExit(f"the reference run failed: {r.stderr}")
        self.costmap = self.run_done / "costmap.npz"

    def _ply(self, name: str, pts) -> Path:
        head = f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pts)}\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
        p = self.d / name
        p.write_bytes(head.encode() + self.np.ascontiguousarray(pts, "<f8").tobytes())
        return p

    def file(self, name: str, data: bytes | str) -> Path:
        p = self.d / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(data, str):
            p.write_text(data)
        else:
            p.write_bytes(data)
        return p

    def out(self, name: str) -> Path:
        return self.d / "out" / name

    def copy_run(self, name: str) -> Path:
        dst = self.d / "runs" / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        shutil.copytree(self.run_done, dst)
        return dst

    def bag_copy(self, fmt: str, name: str) -> tuple[Path, Path]:
        """A copy of a bag and its data file."""
        src = self.bags[fmt]
        dst = self.d / "bags" / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            shutil.copytree(src, dst)
            data = next(x for x in dst.iterdir() if x.suffix in (".db3", ".mcap"))
        else:
            dst = dst.with_suffix(src.suffix)
            shutil.copy(src, dst)
            data = dst
        return dst, data


# ------------------------------------------------------------------------------------- cases
def cut(data: bytes, frac: float) -> bytes:
    return data[: int(len(data) * frac)]


def cloud_cases(f: Fixtures) -> list[Case]:
    np = f.np
    ply, n = f.ply.read_bytes(), f.n
    cases = []

    def bad_map(name: str, data: bytes | str, suffix: str, *names: str, rss: float | None = 2000) -> None:
        p = f.file(f"clouds/{name}{suffix}", data)
        out = f.out(name)
        cases.append(
            Case(f"map/{name}", ["map", str(p), "-o", str(out)], names=(str(p), *names), out=out, rss_mb=rss)
        )

    hv = f"element vertex {n}\n".encode()
    bad_map("ply_cut_50", cut(ply, 0.5), ".ply")
    bad_map("ply_cut_99", ply[:-5], ".ply")
    bad_map("ply_header_40000", ply.replace(hv, f"element vertex {2 * n}\n".encode()), ".ply")
    bad_map("ply_header_fewer", ply.replace(hv, f"element vertex {n // 2}\n".encode()), ".ply")
    bad_map("ply_header_2p31", ply.replace(hv, b"element vertex 2147483648\n"), ".ply")
    bad_map("ply_header_2p64", ply.replace(hv, b"element vertex 18446744073709551617\n"), ".ply")
    bad_map("ply_header_negative", ply.replace(hv, b"element vertex -5\n"), ".ply")
    bad_map("ply_utm_cut_90", cut(f.ply_utm.read_bytes(), 0.9), ".ply")
    asc = f.ply_ascii.read_text()
    i = asc.index("\n", len(asc) // 2) + 1
    bad_map("ply_ascii_text_line", asc[:i] + "scan 17 lost\n" + asc[i:], ".ply")
    bad_map("ply_ascii_cut_70", asc[: int(len(asc) * 0.7)], ".ply")
    p = f.file("clouds/ply_ascii_nan_row.ply", asc[:i] + "nan nan nan\n" + asc[i:].split("\n", 1)[1])
    cases.append(
        Case(
            "map/ply_ascii_nan_row(usable)",
            ["map", str(p), "-o", str(f.out("nanrow"))],
            expect=(0,),
            check=lambda c, r: [] if "(1 dropped)" in r.stdout else ["the NaN point not reported"],
        )
    )
    bad_map("ply_header_only", ply[: ply.index(b"end_header\n") + 11], ".ply")
    bad_map("ply_no_end_header", ply[:60], ".ply")
    bad_map("ply_empty", b"", ".ply")
    bad_map("ply_garbage", bytes(random.Random(5).randrange(256) for _ in range(4096)), ".ply")
    bad_map("ply_big_endian_lie", ply.replace(b"binary_little_endian", b"binary_big_endian"), ".ply")
    bad_map("ply_float_lie", ply.replace(b"property double", b"property float"), ".ply")
    allnan = np.full((100, 3), np.nan)
    head = "ply\nformat binary_little_endian 1.0\nelement vertex 100\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
    bad_map("ply_all_nan", head.encode() + allnan.tobytes(), ".ply")
    pcd = f.pcd.read_bytes()
    bad_map("pcd_cut_50", cut(pcd, 0.5), ".pcd")
    bad_map(
        "pcd_header_40000",
        pcd.replace(f"WIDTH {n}\n".encode(), f"WIDTH {2 * n}\n".encode()).replace(
            f"POINTS {n}\n".encode(), f"POINTS {2 * n}\n".encode()
        ),
        ".pcd",
    )
    bad_map(
        "pcd_header_2p31",
        pcd.replace(f"WIDTH {n}\n".encode(), b"WIDTH 2147483648\n").replace(
            f"POINTS {n}\n".encode(), b"POINTS 2147483648\n"
        ),
        ".pcd",
    )
    rows = "".join(f"{x:.5f} {y:.5f} {z:.5f}\n" for x, y, z in f.pts)
    bad_map("pts_under_claim", f"{n // 2}\n" + rows, ".pts")
    bad_map("pts_over_claim", f"{2 * n}\n" + rows, ".pts")
    out = f.out("pipe")
    cases.append(
        Case(
            "map/stdout_closed_by_its_reader",
            ["map", str(f.ply), "-o", str(out)],
            expect=(0,),
            close_stdout=True,
            check=lambda c, r, out=out: (
                []
                if len(list(out.glob("map_*"))) == 3 and (out / "config.yaml").is_file()
                else ["outputs missing"]
            ),
        )
    )
    # .npy
    p = f.d / "clouds" / "strings.npy"
    np.save(p, np.array([["a", "b", "c"]] * 10))
    cases.append(
        Case(
            "map/npy_of_strings",
            ["map", str(p), "-o", str(f.out("npy_s"))],
            names=(str(p),),
            out=f.out("npy_s"),
        )
    )
    p = f.d / "clouds" / "pickled.npy"
    np.save(p, np.array([{"x": 1}, None], dtype=object), allow_pickle=True)
    cases.append(
        Case(
            "map/npy_pickled", ["map", str(p), "-o", str(f.out("npy_p"))], names=(str(p),), out=f.out("npy_p")
        )
    )
    p = f.d / "clouds" / "twocols.npy"
    np.save(p, f.pts[:, :2])
    cases.append(
        Case(
            "map/npy_two_columns",
            ["map", str(p), "-o", str(f.out("npy_2"))],
            names=(str(p),),
            out=f.out("npy_2"),
        )
    )
    npy = f.npy.read_bytes()
    bad_map("npy_cut_50", cut(npy, 0.5), ".npy")
    hdr_end = npy.index(b"\n") + 1
    huge = npy[:hdr_end].replace(
        f"({n}, 3)".encode(), b"(4000000000, 3)".ljust(len(f"({n}, 3)"))[: len(f"({n}, 3)")]
    )
    bad_map("npy_header_huge", huge + npy[hdr_end:], ".npy")
    # .xyz text
    bad_map("xyz_token", "0 0 0\n1 1 1\n2 two 2\n" * 100, ".xyz")
    # LAS / LAZ
    from roughsense.io.las import write_las

    las = write_las(f.d / "clouds" / "ok.las", f.pts)
    bad_map("las_cut_50", cut(las.read_bytes(), 0.5), ".las")
    laz6 = write_las(f.d / "clouds" / "ok6.laz", f.pts, point_format=6)
    laz3 = write_las(f.d / "clouds" / "ok3.laz", f.pts, point_format=3)
    for tag, path in (("laz6", laz6), ("laz3", laz3)):
        data = bytearray(path.read_bytes())
        struct.pack_into("<Q", data, 247, 2**32)  # LAS 1.4 point count (64-bit)
        if struct.unpack_from("<B", data, 104)[0] & 0x3F < 6:
            struct.pack_into("<I", data, 107, 0)  # legacy count 0 (over 2**32 - 1)
        bad_map(f"{tag}_header_2p32", bytes(data), ".laz", rss=1500)
        bad_map(f"{tag}_cut_50", cut(path.read_bytes(), 0.5), ".laz")
        data = bytearray(path.read_bytes())
        struct.pack_into("<Q", data, 247, 2 * f.n)
        bad_map(f"{tag}_header_double", bytes(data), ".laz", rss=1500)
    # usable: a far point (memory must follow the points, not the extent)
    far = f._ply("far_3km.ply", np.vstack([f.pts, [[3000.0, 3000.0, 0.0]]]))
    cases.append(
        Case("map/far_point_3km", ["map", str(far), "-o", str(f.out("far"))], expect=(0,), rss_mb=1500)
    )
    # not a cloud
    cases.append(
        Case(
            "map/a_folder",
            ["map", str(f.d / "clouds"), "-o", str(f.out("dir"))],
            names=(str(f.d / "clouds"),),
            out=f.out("dir"),
        )
    )
    missing = f.d / "clouds" / "missing.ply"
    cases.append(
        Case(
            "map/missing_file",
            ["map", str(missing), "-o", str(f.out("miss"))],
            names=(str(missing),),
            out=f.out("miss"),
        )
    )
    return cases


def _flip(data: bytes, rng: random.Random, k: int) -> bytes:
    b = bytearray(data)
    for _ in range(k):
        i = rng.randrange(len(b))
        b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def _mutate(data: bytes, rng: random.Random) -> bytes:
    b = bytearray(data)
    i = rng.randrange(len(b) - 300)
    how = rng.choice(["ff", "zero", "shuffle", "dup"])
    if how == "ff":
        b[i : i + 200] = b"\xff" * 200
    elif how == "zero":
        b[i : i + 200] = b"\0" * 200
    elif how == "shuffle":
        seg = list(b[i : i + 200])
        rng.shuffle(seg)
        b[i : i + 200] = bytes(seg)
    else:
        b[i:i] = b[i : i + 100]
    return bytes(b)


def bag_run_check(case: Case, r: subprocess.CompletedProcess) -> list[str]:
    """A damaged bag: exit 2 with one line, or a partial run (partial: true, the reason), or exit 0
    with the damage reported in the summary's problems (or nothing read differently)."""
    out = case.out
    assert out is not None
    if r.returncode == 2 and snapshot(out) == case.before:
        return []  # refused in one line, the folder as it was
    if r.returncode == 0 or (out / "summary.json").is_file():
        if not out.is_dir():
            return ["exit 0 without a run folder"]
        bad = run_folder_problems(out)
        s = json.loads((out / "summary.json").read_text()) if (out / "summary.json").is_file() else {}
        if r.returncode == 0 and s.get("partial"):
            bad.append("partial run with exit 0")
        if r.returncode == 2 and not s.get("partial"):
            bad.append("exit 2 but the summary says complete")
        if r.returncode == 0 and s.get("updates") != 12 and not s.get("problems"):
            bad.append(f"exit 0, {s.get('updates')} updates (intact: 12), no problem reported")
        return bad
    return []


def _copied(f: Fixtures, fmt: str, tag: str) -> Path:
    """The path :meth:`Fixtures.bag_copy` gave the copy ``{fmt}_{tag}``."""
    src = f.bags[fmt]
    p = f.d / "bags" / f"{fmt}_{tag}"
    return p.with_suffix(src.suffix) if src.is_file() else p


def bag_cases(f: Fixtures, rng: random.Random, n_mutants: int) -> list[Case]:
    cases = []

    def run_case(name: str, bag: Path, expect=(0, 2), *names: str, **kw) -> None:
        out = f.out(name)
        cases.append(
            Case(
                f"run/{name}",
                ["run", str(bag), "-o", str(out)],
                expect=expect,
                names=names,
                out=out,
                expect_partial=True,
                check=bag_run_check,
                **kw,
            )
        )

    for fmt in f.bags:
        for k in range(n_mutants):
            bag, data = f.bag_copy(fmt, f"{fmt}_flip{k}")
            data.write_bytes(_flip(data.read_bytes(), rng, rng.choice([1, 3, 20])))
            run_case(f"{fmt}_bitflip_{k}", bag)
            bag, data = f.bag_copy(fmt, f"{fmt}_mut{k}")
            data.write_bytes(_mutate(data.read_bytes(), rng))
            run_case(f"{fmt}_mutated_{k}", bag)
        for frac in (0.3, 0.6, 0.95):
            bag, data = f.bag_copy(fmt, f"{fmt}_cut{int(frac * 100)}")
            data.write_bytes(cut(data.read_bytes(), frac))
            run_case(f"{fmt}_cut_{int(frac * 100)}", bag)
        bag, data = f.bag_copy(fmt, f"{fmt}_empty")
        data.write_bytes(b"")
        out = f.out(f"{fmt}_empty")
        cases.append(
            Case(f"run/{fmt}_empty_file", ["run", str(bag), "-o", str(out)], names=(str(bag.name),), out=out)
        )
        cases.append(
            Case(
                f"info/{fmt}_cut_30",
                ["info", "--check", str(_copied(f, fmt, "cut30"))],
                expect=(0, 2),
            )
        )
    # ROS 2 metadata.yaml: deleted, !!python tag, nonsense counts
    for fmt in ("ros2", "mcap"):
        bag, _ = f.bag_copy(fmt, f"{fmt}_nometa")
        (bag / "metadata.yaml").unlink()
        run_case(f"{fmt}_metadata_deleted", bag, (0, 2), str(bag))
        bag, _ = f.bag_copy(fmt, f"{fmt}_pytag")
        meta = (bag / "metadata.yaml").read_text()
        (bag / "metadata.yaml").write_text(
            "x: !!python/object/apply:os.system ['touch /tmp/roughsense-pwned']\n" + meta
        )
        run_case(f"{fmt}_metadata_python_tag", bag, (2,), str(bag))
        bag, _ = f.bag_copy(fmt, f"{fmt}_count")
        (bag / "metadata.yaml").write_text(
            re.sub(r"message_count: \d+", "message_count: -99999999999999999999", meta)
        )
        run_case(f"{fmt}_metadata_bad_count", bag, (0, 2))
    # every cloud undecodable: a cloud topic whose payloads are bytes(range(7))
    from roughsense.io.bags import BagMessage, ros_messages, write_messages

    msgs = [m for m in ros_messages(f.recs, f.cfg.bag, "ros1") if "cloud" not in m.topic]
    clouds = [m for m in ros_messages(f.recs, f.cfg.bag, "ros1") if "cloud" in m.topic]
    junk = [BagMessage(m.topic, m.msgtype, m.t_ns, bytes(range(7))) for m in clouds]
    p = write_messages(f.d / "bags" / "undecodable.bag", sorted(msgs + junk, key=lambda m: m.t_ns), "ros1")
    out = f.out("undecodable")
    cases.append(
        Case(
            "run/every_cloud_undecodable",
            ["run", str(p), "-o", str(out)],
            expect_partial=True,
            out=out,
            check=lambda c, r, out=out: (
                ([] if "could not be decoded" in r.stderr and "no update" in r.stderr else ["no word on why"])
                + (
                    []
                    if (out / "summary.json").is_file()
                    and json.loads((out / "summary.json").read_text())["partial"]
                    else ["no partial run folder"]
                )
            ),
        )
    )
    # the IMU topic configured as the cloud's: a wrong type, one line naming the topic and types
    cfg = f.file("cfg/wrong_type.yaml", f"bag:\n  imu_topic: {f.cfg.bag.cloud_topic}\n")
    out = f.out("wrong_type")
    cases.append(
        Case(
            "run/topic_of_the_wrong_type",
            ["run", str(f.bags["ros1"]), "--config", str(cfg), "-o", str(out)],
            names=(f.cfg.bag.cloud_topic, "PointCloud2", "Imu"),
            out=out,
        )
    )
    # a run over a complete one, without --force; then with --force on a damaged bag
    done = f.copy_run("kept")
    cases.append(
        Case(
            "run/over_a_complete_run_no_force",
            ["run", str(f.bags["ros1"]), "-o", str(done)],
            names=(str(done), "--force"),
            out=done,
        )
    )
    bag, data = f.bag_copy("ros1", "force_cut")
    data.write_bytes(cut(data.read_bytes(), 0.5))
    done2 = f.copy_run("forced")
    cases.append(
        Case(
            "run/force_over_complete_with_cut_bag",
            ["run", str(bag), "-o", str(done2), "--force"],
            expect=(2,),
            expect_partial=True,
            out=done2,
            check=bag_run_check,
        )
    )
    return cases


def config_cases(f: Fixtures) -> list[Case]:
    cases = []

    def bad_cfg(
        name: str,
        data: bytes | str,
        *names: str,
        cmd: str = "map",
        rss: float = 1000,
        expect=(2,),
        timeout=60.0,
    ) -> None:
        c = f.file(f"cfg/{name}.yaml", data)
        out = f.out(f"cfg_{name}")
        argv = (
            ["map", str(f.ply), "--config", str(c), "-o", str(out)]
            if cmd == "map"
            else ["config", "--config", str(c)]
        )
        cases.append(
            Case(
                f"config/{name}" + ("" if cmd == "map" else "(config)"),
                argv,
                expect=expect,
                names=(str(c), *names) if expect == (2,) else (),
                out=out if cmd == "map" else None,
                rss_mb=rss,
                timeout=timeout,
            )
        )

    bad_cfg("not_utf8", b"grid:\n  resolution: \xff\xfe\n", "UTF-8")
    bad_cfg("utf16", "grid:\n  resolution: 0.5\n".encode("utf-16"))
    bad_cfg("deep_nesting", "grid: " + "[" * 5000 + "]" * 5000 + "\n")
    bad_cfg("deep_mapping", "grid: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n")
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    prev = "a"
    for name in "bcdefghi":
        lines.append(f"k{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
        prev = name
    bad_cfg(
        "billion_laughs",
        "grid:\n" + "\n".join("  " + x for x in lines) + f"\n  resolution: *{prev}\n",
        "aliases",
        rss=800,
        timeout=30,
    )
    bad_cfg("billion_laughs_top", "\n".join(lines) + f"\nroughness: *{prev}\n", rss=800, timeout=30)
    bad_cfg(
        "python_tag", "grid:\n  resolution: !!python/object/apply:os.system ['touch /tmp/roughsense-pwned']\n"
    )
    bad_cfg("python_name_tag", "grid: !!python/name:os.system\n")
    bad_cfg("huge_seed", "roughness:\n  seed: " + "9" * 400 + "\n", "roughness.seed")
    bad_cfg("tiny_resolution", "grid:\n  resolution: 1.0e-6\n", "grid.resolution")
    bad_cfg("negative_resolution", "grid:\n  resolution: -0.25\n", "grid.resolution")
    bad_cfg("nan_resolution", "grid:\n  resolution: .nan\n", "grid.resolution")
    bad_cfg("unknown_key", "grid:\n  resolutoin: 0.25\n", "resolutoin")
    bad_cfg("unknown_section", "gird:\n  resolution: 0.25\n", "gird")
    bad_cfg("list_not_mapping", "- 1\n- 2\n")
    bad_cfg("section_a_string", "grid: fine\n", "grid")
    bad_cfg("duplicate_key", "grid:\n  resolution: 0.25\n  resolution: 0.5\n", "resolution")
    bad_cfg("bad_syntax", "grid:\n  resolution: [0.25\n")
    bad_cfg("bool_as_number", "grid:\n  resolution: yes\n", "grid.resolution")
    bad_cfg("huge_float", "grid:\n  resolution: 1e400\n", "grid.resolution")
    bad_cfg("big_file", "# " + "x" * (64 << 20) + "\n", rss=1500)
    # PyYAML's 1.0e6 is a number (YAML 1.2), also written 1e6
    for tag, v in (("1.0e6", "1.0e6"), ("1e6", "1e6"), ("1.0E+6", "1.0E+6")):
        c = f.file(f"cfg/pyyaml_{tag}.yaml", f"imu:\n  imu_max: {v}\n")

        def numeric(case: Case, r: subprocess.CompletedProcess) -> list[str]:
            return (
                []
                if re.search(r"imu_max: (1(\.0+)?e\+?0?6|1000000(\.0)?)\b", r.stdout)
                else ["imu_max not read as 1e6"]
            )

        cases.append(
            Case(f"config/pyyaml_{tag}(config)", ["config", "--config", str(c)], expect=(0,), check=numeric)
        )
    bad_cfg("empty_file", "", expect=(0,))
    cfgdir = f.d / "cfg" / "a_folder"
    cfgdir.mkdir(parents=True, exist_ok=True)
    cases.append(
        Case(
            "config/a_folder",
            ["map", str(f.ply), "--config", str(cfgdir), "-o", str(f.out("cfgdir"))],
            names=(str(cfgdir),),
            out=f.out("cfgdir"),
        )
    )
    missing = f.d / "cfg" / "missing.yaml"
    cases.append(Case("config/missing", ["config", "--config", str(missing)], names=(str(missing),)))
    return cases


def value_cases(f: Fixtures) -> list[Case]:
    np = f.np
    cases = []
    for v in ("nan", "inf", "-inf", "1e300", "NaN", "0x10", "1e"):
        out = f.out(f"pose_{v}")
        cases.append(
            Case(
                f"map/--pose {v}",
                ["map", str(f.ply), "--pose", "0", v, "0", "-o", str(out)],
                names=("--pose",),
                out=out,
            )
        )
    # IMU CSV
    good = f.imu_csv.read_text().splitlines()

    def bad_imu(name: str, text: str | bytes, *names: str) -> None:
        p = f.file(f"imu/{name}.csv", text)
        out = f.out(f"imu_{name}")
        cases.append(Case(f"imu/{name}", ["imu", str(p), "-o", str(out)], names=(str(p), *names), out=out))

    def usable_imu(name: str, text: str | bytes, said: str) -> None:
        """Usable data, the damage reported: exit 0 and a warning that says what was done."""
        p = f.file(f"imu/{name}.csv", text)
        out = f.out(f"imu_{name}")
        cases.append(
            Case(
                f"imu/{name}(usable)",
                ["imu", str(p), "-o", str(out)],
                expect=(0,),
                check=lambda c, r, said=said: [] if said in r.stderr else [f"no warning saying {said!r}"],
            )
        )

    row = good[100].split(",")[0]
    usable_imu(
        "digits_400",
        "\n".join(good[:100] + [row + "," + "9" * 400 + ",0,9.8"] + good[101:]) + "\n",
        "dropped 1 rows",
    )
    usable_imu(
        "digits_400_time",
        "\n".join(good[:100] + ["9" * 400 + ",0,0,9.8"] + good[101:]) + "\n",
        "dropped 1 rows",
    )
    usable_imu(
        "word_in_cell", "\n".join(good[:100] + [row + ",abc,0,9.8"] + good[101:]) + "\n", "dropped 1 rows"
    )
    usable_imu("time_backwards", "\n".join([good[0]] + good[1:][::-1]) + "\n", "sorted")
    bad_imu(
        "not_utf8",
        ("\n".join(good[:100]) + "\n").encode()
        + b"0.5,\xff\xfe,1,2\n"
        + ("\n".join(good[101:]) + "\n").encode(),
        "utf-8",
    )
    bad_imu("missing_column", "\n".join([x.rsplit(",", 1)[0] for x in good]) + "\n", "az")
    bad_imu("header_only", good[0] + "\n")
    bad_imu("empty", "")
    bad_imu("binary", bytes(random.Random(3).randrange(256) for _ in range(3000)))
    bad_imu("all_nan", "\n".join([good[0]] + [f"{i / 200:.4f},nan,nan,nan" for i in range(500)]) + "\n")
    # cost maps: npz with a string layer, pickled, a zip bomb, cut
    from roughsense.io.costmap_file import load_costmap, save_costmap

    cm = load_costmap(f.costmap)
    import io
    import zipfile

    def rezip(name: str, replace: dict[str, bytes], declared: dict[str, int] | None = None) -> Path:
        src = zipfile.ZipFile(f.costmap)
        dst = f.d / "npz" / name
        dst.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as z:
            for info in src.infolist():
                z.writestr(info.filename, replace.get(info.filename, src.read(info.filename)))
        return dst

    def npy_bytes(a, pickle=False) -> bytes:
        buf = io.BytesIO()
        np.save(buf, a, allow_pickle=pickle)
        return buf.getvalue()

    layer = next(n for n in zipfile.ZipFile(f.costmap).namelist() if n.startswith("layer__"))
    shape = cm.geometry.shape
    s = rezip("string_layer.npz", {layer: npy_bytes(np.full(shape, "x", dtype="<U3"))})
    p = rezip("pickled_layer.npz", {layer: npy_bytes(np.full(shape, None, dtype=object), pickle=True)})
    wrong = rezip("wrong_shape.npz", {layer: npy_bytes(np.zeros((3, 3), np.float32))})
    cutnpz = f.file("npz/cut.npz", cut(f.costmap.read_bytes(), 0.5))
    hdr = rezip(
        "bad_header.npz",
        {"header.npy": npy_bytes(np.array('{"format": "roughsense-costmap", "geometry": 7}'))},
    )
    bomb = zip_bomb(f.d / "npz" / "bomb.npz", f.costmap, layer, gb=21)
    for tag, npz, rss in (
        ("string_layer", s, None),
        ("pickled_layer", p, None),
        ("wrong_shape", wrong, None),
        ("cut", cutnpz, None),
        ("bad_header", hdr, None),
        ("zip_bomb_21GB", bomb, 800),
    ):
        out = f.out(f"export_{tag}")
        cases.append(
            Case(
                f"export/npz_{tag}",
                ["export", str(npz), "-f", "nav2", "-o", str(out / "m.yaml")],
                names=(str(npz),),
                out=out,
                rss_mb=rss,
                timeout=120,
            )
        )
        cases.append(
            Case(
                f"calibrate/npz_{tag}",
                ["calibrate", str(npz), "-o", str(f.out(f"cal_{tag}.yaml"))],
                names=(str(npz),),
                out=f.out(f"cal_{tag}.yaml"),
                rss_mb=rss,
                timeout=120,
            )
        )
    del save_costmap
    # -o naming an existing file / a folder where a file is wanted
    afile = f.file("targets/afile", "keep me\n")
    adir = f.d / "targets" / "adir"
    adir.mkdir(parents=True, exist_ok=True)
    for cmd in (
        ["map", str(f.ply)],
        ["run", str(f.bags["ros1"])],
        ["imu", str(f.imu_csv)],
        ["evaluate", str(f.run_done)],
        ["demo"],
        ["spectrum", "--stationary", str(f.imu_csv), "--moving", str(f.imu_csv)],
    ):
        cases.append(
            Case(f"{cmd[0]}/-o existing file", [*cmd, "-o", str(afile)], names=(str(afile),), out=afile)
        )
    cases.append(
        Case(
            "map/-o under a file",
            ["map", str(f.ply), "-o", str(afile / "sub")],
            names=(str(afile),),
            out=afile,
        )
    )
    cases.append(Case("config/-o DIR", ["config", "-o", str(adir)], names=(str(adir),), out=adir))
    cases.append(
        Case(
            "config/--preset -o DIR",
            ["config", "--preset", "borealtc", "-o", str(adir)],
            names=(str(adir),),
            out=adir,
        )
    )
    cases.append(
        Case("calibrate/-o DIR", ["calibrate", str(f.costmap), "-o", str(adir)], names=(str(adir),), out=adir)
    )
    cases.append(
        Case(
            "export/-o a file's subfolder",
            ["export", str(f.costmap), "-f", "nav2", "-o", str(afile / "m.yaml")],
            names=(str(afile),),
            out=afile,
        )
    )
    # option values out of range
    for opts in (["--bands", "nan", "3"], ["--bands", "5", "2"], ["--max-shift", "0"]):
        cases.append(
            Case(
                f"evaluate/{' '.join(opts)}",
                ["evaluate", str(f.run_done), *opts],
                names=(opts[0],),
                out=f.run_done,
            )
        )
    for opts in (["--percentile", "nan"], ["--percentile", "200"]):
        cases.append(
            Case(
                f"calibrate/{' '.join(opts)}",
                ["calibrate", str(f.run_done), *opts],
                names=(opts[0][2:],),
                out=f.run_done,
            )
        )
    for opts in (["--margin", "nan"], ["--max-cost", "1e300"], ["--filter", "keepout", "--threshold", "nan"]):
        o = f.out("exp_opts")
        cases.append(
            Case(
                f"export/{' '.join(opts)}",
                ["export", str(f.costmap), "-f", "nav2", "-o", str(o / "m.yaml"), *opts],
                out=o,
            )
        )
    for opts in (["--tile-size", "nan"], ["--workers", "0", "--tile-size", "10"]):
        o = f.out("map_opts")
        cases.append(
            Case(f"map/{' '.join(opts)}", ["map", str(f.ply), "-o", str(o), *opts], names=(opts[0],), out=o)
        )
    for v in ("nan", "-1", "inf"):
        o = f.out("imu_speed")
        cases.append(
            Case(
                f"imu/--constant-speed {v}",
                ["imu", str(f.imu_csv), "--constant-speed", v, "-o", str(o)],
                names=("constant speed",),
                out=o,
            )
        )
    cases.append(
        Case("info/--csv DIR", ["info", str(f.bags["ros1"]), "--csv", str(adir)], names=("--csv",), out=adir)
    )
    # evaluate / export of things that are not a (complete) run folder
    notrun = f.d / "targets" / "not_a_run"
    notrun.mkdir(parents=True, exist_ok=True)
    (notrun / "x.txt").write_text("x")
    cases.append(
        Case("evaluate/not_a_run_folder", ["evaluate", str(notrun)], names=(str(notrun),), out=notrun)
    )
    broken = f.copy_run("broken_updates")
    (broken / "predictions.csv").write_bytes(
        cut((broken / "predictions.csv").read_bytes(), 0.5) + b"\x00\xff,zz\n"
    )
    cases.append(
        Case("evaluate/predictions_csv_cut", ["evaluate", str(broken)], names=(str(broken),), out=broken)
    )
    return cases


def zip_bomb(dst: Path, costmap: Path, layer: str, gb: int) -> Path:
    """A copy of the cost map whose layer ``layer`` is a float32 array of ``gb`` GB of zeros,
    deflated (~1000:1): the grid of its header is changed to match, so only its size gives it away."""
    import zipfile

    import numpy as np

    if dst.exists():
        return dst
    n = gb * (1 << 30) // 4
    side = int(n**0.5)
    src = zipfile.ZipFile(costmap)
    header = json.loads(str(np.load(costmap)["header"]))
    header["geometry"]["shape"] = (
        [side, side] if "shape" in header["geometry"] else header["geometry"].get("shape")
    )
    dst.parent.mkdir(parents=True, exist_ok=True)
    npy_head = f"{{'descr': '<f4', 'fortran_order': False, 'shape': ({side}, {side}), }}"
    npy_head = npy_head.ljust(118) + "\n"
    head = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(npy_head)) + npy_head.encode()
    total = len(head) + side * side * 4
    # deflate: the header, then the same full-flushed block of zeros repeated
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    body = [c.compress(head) + c.flush(zlib.Z_FULL_FLUSH)]
    block = b"\0" * (1 << 24)
    first = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    second = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    blocks, rest = divmod(side * side * 4, len(block))
    body += [first] + [second] * (blocks - 1)
    body.append(c.compress(b"\0" * rest) + c.flush())
    data = b"".join(body)
    crc = 0  # not computed (21 GB); a reader that inflates it all fails at the end, too late
    with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            if info.filename == "header.npy":
                import io

                buf = io.BytesIO()
                np.save(buf, np.array(json.dumps(header)))
                z.writestr("header.npy", buf.getvalue())
            elif info.filename != layer:
                z.writestr(info.filename, src.read(info.filename))
        zi = zipfile.ZipInfo(layer, date_time=(2026, 1, 1, 0, 0, 0))
        zi.compress_type = zipfile.ZIP_DEFLATED
        zi.file_size, zi.compress_size, zi.CRC = total, len(data), crc
        z.fp.seek(0, 2)  # type: ignore[union-attr]
        zi.header_offset = z.fp.tell()  # type: ignore[union-attr]
        zi.flag_bits = 0
        z.fp.write(zi.FileHeader(zip64=True))  # type: ignore[union-attr]
        z.fp.write(data)  # type: ignore[union-attr]
        z.start_dir = z.fp.tell()  # type: ignore[union-attr]
        z.filelist.append(zi)
        z.NameToInfo[layer] = zi
    return dst


def disk_cases(f: Fixtures) -> list[Case]:
    cases = []
    root = os.geteuid() == 0
    # an immutable folder (root: chattr +i; others: mode 0500)
    locked = f.d / "locked"
    locked.mkdir(exist_ok=True)
    (locked / "keep.txt").write_text("earlier\n")
    can_chattr = (
        root
        and shutil.which("chattr")
        and subprocess.run(["chattr", "+i", str(locked)], capture_output=True).returncode == 0
    )
    if can_chattr:
        subprocess.run(["chattr", "-i", str(locked)], capture_output=True)
    lock = (
        (lambda: subprocess.run(["chattr", "+i", str(locked)], check=True))
        if root
        else (lambda: locked.chmod(0o500))
    )
    unlock = (
        (lambda: subprocess.run(["chattr", "-i", str(locked)], check=True))
        if root
        else (lambda: locked.chmod(0o700))
    )
    skip = "" if (can_chattr or not root) else "root without chattr +i: permissions do not stop root"
    for cmd in (["map", str(f.ply)], ["run", str(f.bags["mcap"])], ["imu", str(f.imu_csv)]):
        for where in (locked, locked / "new"):
            cases.append(
                Case(
                    f"{cmd[0]}/immutable_folder{'/new' if where != locked else ''}",
                    [*cmd, "-o", str(where)],
                    names=(str(locked),),
                    out=locked,
                    setup=lock,
                    teardown=unlock,
                    skip=skip,
                )
            )
    cases.append(
        Case(
            "config/-o in immutable folder",
            ["config", "-o", str(locked / "c.yaml")],
            names=(str(locked),),
            out=locked,
            setup=lock,
            teardown=unlock,
            skip=skip,
        )
    )
    # a full disk: a 2 MB tmpfs (root), and RLIMIT_FSIZE (anyone)
    disk = f.d / "disk"
    disk.mkdir(exist_ok=True)
    mounted = (
        root
        and subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)], capture_output=True
        ).returncode
        == 0
    )
    if mounted:
        f.umount = disk  # type: ignore[attr-defined]
    for cmd, big in (
        (["map", str(f.ply)], "m"),
        (["run", str(f.bags["mcap"])], "r"),
        (["imu", str(f.imu_csv)], "i"),
    ):
        out = disk / big
        fill = disk / "fill"

        def setup(fill=fill):
            st = os.statvfs(fill.parent)
            free = st.f_bavail * st.f_frsize
            with open(fill, "wb") as fh:
                fh.write(b"\0" * max(free - 60_000, 0))

        cases.append(
            Case(
                f"{cmd[0]}/full_disk_tmpfs",
                [*cmd, "-o", str(out)],
                names=(str(out),),
                out=out,
                setup=setup,
                teardown=lambda fill=fill: fill.unlink(missing_ok=True),
                skip="" if mounted else "no tmpfs (needs root)",
            )
        )
        out2 = f.out(f"fsize_{big}")
        cases.append(
            Case(
                f"{cmd[0]}/RLIMIT_FSIZE_20kB",
                [*cmd, "-o", str(out2)],
                names=(str(out2),),
                out=out2,
                fsize=20_000,
            )
        )
    done = f.copy_run("fsize_over")
    cases.append(
        Case(
            "run/--force RLIMIT_FSIZE over complete",
            ["run", str(f.bags["ros1"]), "-o", str(done), "--force"],
            names=(str(done),),
            out=done,
            fsize=30_000,
        )
    )
    return cases


def umask_cases(f: Fixtures) -> list[Case]:
    cases = []
    for mask in (0o022, 0o027, 0o077):
        for cmd, out in (
            (["run", str(f.bags["mcap"])], f.out(f"umask_run_{mask:03o}")),
            (["map", str(f.ply)], f.out(f"umask_map_{mask:03o}")),
        ):

            def modes(case: Case, r, out=out, mask=mask) -> list[str]:
                bad = []
                for q in [out, *out.rglob("*")]:
                    want = (0o777 if q.is_dir() else 0o666) & ~mask
                    have = q.stat().st_mode & 0o777
                    if have != want:
                        bad.append(f"{q.name}: mode {have:03o}, umask {mask:03o} wants {want:03o}")
                return bad[:3]

            cases.append(
                Case(
                    f"{cmd[0]}/umask_{mask:03o}", [*cmd, "-o", str(out)], expect=(0,), umask=mask, check=modes
                )
            )
    return cases


# --------------------------------------------------------------------------------- signals
def signal_cases(f: Fixtures, rng: random.Random, n: int) -> list[Case]:
    """Signals at random moments: map (a 200k-point cloud), run, evaluate, export; each over an
    earlier complete run where there is a folder to keep."""
    np = f.np
    big = f._ply("big.ply", np.vstack([f.pts + (dx, 0, 0) for dx in np.arange(0, 100, 10)]))
    cases = []
    durations: dict[str, float] = {}

    def timer(kind: str, argv: list[str]) -> Callable[[], float]:
        """The command's run time without a signal, measured once (into a scratch output)."""

        def measure() -> float:
            if kind not in durations:
                scratch = f.d / "timing" / kind
                if kind in ("run", "evaluate"):
                    shutil.rmtree(scratch, ignore_errors=True)
                    shutil.copytree(f.run_done, scratch)
                a = [str(scratch) if x in (str(case_out(argv)),) else x for x in argv]
                env = dict(os.environ, PYTHONPATH=str(ROOT), ROUGHSENSE_PROGRESS="0")
                t0 = time.monotonic()
                subprocess.run(
                    [sys.executable, "-m", "roughsense", *a], capture_output=True, cwd=ROOT, env=env
                )
                durations[kind] = time.monotonic() - t0
            return durations[kind]

        return measure

    def case_out(argv: list[str]) -> str:
        return argv[argv.index("-o") + 1] if "-o" in argv else argv[1]

    def check_signal(case: Case, r: subprocess.CompletedProcess, kept=None) -> list[str]:
        out = case.out
        assert out is not None and case.signal is not None
        if r.returncode == 0:  # finished before the signal
            return run_folder_problems(out) if (out / "summary.json").exists() else []
        bad = []
        if not r.stderr.strip():
            bad.append("stopped without a word")
        elif r.returncode == 2:
            bad.append("exit 2 after a signal")
        if kept is not None and out.exists() and snapshot(out) != kept:
            s = out / "summary.json"
            if not s.is_file():
                bad.append("the earlier run changed and has no summary")
            else:
                summary = json.loads(s.read_text())
                if not summary.get("partial") and "complete outputs" not in r.stderr:
                    # a signal while writing lets the writing finish: complete, and said so
                    bad.append("earlier run replaced by one not flagged partial, without a word")
                bad += run_folder_problems(out)
        return bad

    def mk(kind: str, k: int) -> Case:
        sig = rng.choice(list(CODES))
        if kind == "map":
            out = f.out(f"sig_map_{k}")
            argv, delay = ["map", str(big), "-o", str(out)], rng.uniform(0.03, 1.0)
            kept = None
        elif kind == "run":
            out = f.copy_run(f"sig_run_{k}")
            argv, delay = (
                ["run", str(f.bags[rng.choice(list(f.bags))]), "-o", str(out), "--force"],
                rng.uniform(0.03, 1.0),
            )
            kept = snapshot(out)
        elif kind == "evaluate":
            out = f.copy_run(f"sig_eval_{k}")
            argv, delay = ["evaluate", str(out)], rng.uniform(0.03, 1.0)
            kept = snapshot(out)
        else:
            out = f.out(f"sig_export_{k}")
            argv, delay = (
                ["export", str(f.costmap), "-f", "nav2", "-o", str(out / "m.yaml")],
                rng.uniform(0.03, 1.0),
            )
            kept = None
        return Case(
            f"signal/{kind}_{sig}_at_{delay:.0%}",
            argv,
            expect=(0, CODES[sig]),
            out=out,
            signal=(sig, delay),
            duration=timer(kind, argv),
            check=lambda c, r, kept=kept: check_signal(c, r, kept),
        )

    for k in range(n):
        for kind in ("map", "run", "evaluate", "export"):
            cases.append(mk(kind, k))
    cases += live_cases(f, rng, max(1, n // 2))
    # SIGKILL at a random moment, then a new run into the same folder
    for k in range(max(1, n // 2)):
        out = f.copy_run(f"kill_{k}")
        delay = rng.uniform(0.1, 1.0)
        argv = ["run", str(f.bags["mcap"]), "-o", str(out), "--force"]
        cases.append(
            Case(
                f"signal/run_SIGKILL_at_{delay:.0%}",
                argv,
                expect=(0, -9),
                out=None,
                signal=("SIGKILL", delay),
                duration=timer("run", argv),
                check=lambda c, r, out=out: (
                    [] if (out / "summary.json").is_file() else ["the earlier run is gone after SIGKILL"]
                ),
            )
        )
        cases.append(
            Case(
                f"signal/run_after_SIGKILL_{k}",
                ["run", str(f.bags["ros1"]), "-o", str(out), "--force"],
                expect=(0,),
                out=out,
                check=lambda c, r, out=out: run_folder_problems(out),
            )
        )
        mout = f.out(f"kill_map_{k}")
        cases.append(
            Case(
                f"signal/map_SIGKILL_at_{delay:.0%}",
                ["map", str(big), "-o", str(mout)],
                expect=(0, -9),
                signal=("SIGKILL", delay),
                duration=timer("map", ["map", str(big), "-o", str(mout)]),
                check=lambda c, r, mout=mout: _complete_maps(mout),
            )
        )
        cases.append(
            Case(f"signal/map_after_SIGKILL_{k}", ["map", str(big), "-o", str(mout)], expect=(0,), out=mout)
        )
    return cases


def _complete_maps(out: Path) -> list[str]:
    """Every file of a killed map command is complete (loads) or absent; no hidden ones loaded."""
    from roughsense.io.costmap_file import load_costmap

    bad = []
    for p in out.glob("*_costmap.npz") if out.is_dir() else []:
        try:
            load_costmap(p)
        except Exception as e:  # noqa: BLE001 - any failure is the finding
            bad.append(f"{p.name} incomplete: {e}")
    return bad


def live_cases(f: Fixtures, rng: random.Random, n: int) -> list[Case]:
    """``roughsense live`` on the loopback fed by the bag's player, stopped by a signal."""
    try:
        from roughsense.live.dds import Participant, loopback_config
        from roughsense.live.player import Player, read_bag_messages
    except ImportError as e:
        return [Case("live/signal", [], skip=f"live extra not installed ({e})")]
    import threading

    os.environ["CYCLONEDDS_URI"] = loopback_config()  # this process's player and the live command
    topics = [f.cfg.bag.imu_topic, f.cfg.bag.tf_topic, f.cfg.bag.cloud_topic, f.cfg.bag.cmd_vel_topic]
    cases = []
    for k in range(n):
        sig = rng.choice(list(CODES))
        delay = rng.uniform(0.0, 6.0)  # after the player starts (the bag plays for 6 s)
        domain = rng.randrange(100, 200)
        out = f.out(f"live_{k}")
        started = threading.Event()

        def background(domain=domain, started=started):
            def play():
                with Participant(domain) as dp:
                    player = Player(dp, read_bag_messages(f.bags["ros2"]), cfg=f.cfg.bag)
                    if player.wait_for_subscribers(90, topics=topics):
                        started.set()
                        player.play()

            th = threading.Thread(target=play, daemon=True)
            th.start()
            return lambda: th.join(timeout=30)

        def check(case: Case, r, out=out, started=started) -> list[str]:
            bad = [] if started.is_set() else ["live never subscribed to the player's topics"]
            if not out.is_dir():
                return bad + ([] if "nothing" in r.stderr else ["no outputs and no word on them"])
            return bad + run_folder_problems(out)

        cases.append(
            Case(
                f"signal/live_{sig}_at_{delay:.2f}s_of_play",
                ["live", "--loopback", "--no-plots", "-o", str(out)],
                expect=(CODES[sig],),
                out=out,
                signal=(sig, delay),
                signal_after=started,
                env={"ROS_DOMAIN_ID": str(domain)},
                background=background,
                check=check,
                timeout=150,
            )
        )
    return cases


def failed_run_export_cases(f: Fixtures) -> list[Case]:
    """A run that failed over a complete one (the earlier run kept, exported as it is), a run
    that stopped midway over a complete one (the new partial run, never a mix), and ``export``
    of each: a partial run's map is exported with a warning saying so."""
    from roughsense.io.bags import BagMessage, ros_messages, write_messages

    bag, data = f.bag_copy("ros1", "export_cut")
    data.write_bytes(cut(data.read_bytes(), 0.5))
    msgs = list(ros_messages(f.recs, f.cfg.bag, "ros1"))
    junk = [
        BagMessage(m.topic, m.msgtype, m.t_ns, bytes(range(7))) if "cloud" in m.topic else m for m in msgs
    ]
    partial_bag = write_messages(f.d / "bags" / "export_partial.bag", junk, "ros1")
    failed, partial = f.copy_run("export_failed"), f.copy_run("export_partial")
    kept = snapshot(failed)
    # a run stopped midway (by Ctrl-C, say): its map and summary flagged partial
    from roughsense.io.costmap_file import load_costmap, save_costmap

    stopped = f.copy_run("export_stopped")
    cm = load_costmap(stopped / "costmap.npz")
    save_costmap(
        type(cm)(cm.geometry, dict(cm.layers), {**cm.meta, "partial": True}), stopped / "costmap.npz"
    )
    summary = json.loads((stopped / "summary.json").read_text())
    summary.update(partial=True, reason="interrupted (Ctrl-C) after 5 updates")
    (stopped / "summary.json").write_text(json.dumps(summary))

    def exported(word: str):
        def check(case: Case, r) -> list[str]:
            return [] if word in r.stderr else [f"export did not say {word!r}"]

        return check

    def mixed(case: Case, r, out=partial) -> list[str]:
        s = json.loads((out / "summary.json").read_text())
        bad = run_folder_problems(out)
        if not s.get("partial"):
            bad.append("the folder is not the new partial run")
        return bad

    return [
        Case(
            "run/failed_over_complete(--force)",
            ["run", str(bag), "-o", str(failed), "--force"],
            out=failed,
            names=(str(bag),),
        ),
        Case(
            "export/of_the_kept_run",
            ["export", str(failed), "-f", "nav2", "-o", str(f.out("exp_kept") / "m.yaml")],
            expect=(0,),
            check=lambda c, r: [] if snapshot(failed) == kept else ["the kept run changed"],
        ),
        Case(
            "run/stopped_midway_over_complete(--force)",
            ["run", str(partial_bag), "-o", str(partial), "--force"],
            expect_partial=True,
            out=partial,
            check=mixed,
        ),
        Case(
            "export/of_the_partial_run_without_map",
            ["export", str(partial), "-f", "nav2", "-o", str(f.out("exp_part") / "m.yaml")],
            names=(str(partial), "partial run"),
            out=f.out("exp_part"),
        ),
        Case(
            "export/of_a_stopped_run",
            ["export", str(stopped), "-f", "nav2", "-o", str(f.out("exp_stop") / "m.yaml")],
            expect=(0,),
            check=exported("partial run (interrupted (Ctrl-C) after 5 updates)"),
        ),
    ]


# ------------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-k", action="append", default=[], help="only cases whose name contains this")
    ap.add_argument("--list", action="store_true")
    ap.add_argument("--seed", type=int, default=14)
    ap.add_argument("--mutants", type=int, default=2, help="bit-flipped and mutated bags per format")
    ap.add_argument("--signals", type=int, default=2, help="random signal moments per command")
    ap.add_argument("--keep", action="store_true", help="keep the fixtures folder")
    ap.add_argument("--markdown", type=Path)
    a = ap.parse_args(argv)
    rng = random.Random(a.seed)
    d = Path(tempfile.mkdtemp(prefix="roughsense-redteam-"))
    t0 = time.monotonic()
    f = Fixtures(d, rng)
    try:
        cases = (
            cloud_cases(f)
            + config_cases(f)
            + value_cases(f)
            + bag_cases(f, rng, a.mutants)
            + disk_cases(f)
            + umask_cases(f)
            + failed_run_export_cases(f)
            + signal_cases(f, rng, a.signals)
        )
        if a.k:
            cases = [c for c in cases if any(w in c.name for w in a.k)]
        if a.list:
            print("\n".join(c.name for c in cases))
            return 0
        print(f"{len(cases)} cases; fixtures in {d} ({time.monotonic() - t0:.0f} s)", flush=True)
        results = []
        for c in cases:
            r = execute(c)
            r.first_line = r.first_line.replace(str(d) + "/", "")  # paths relative to the fixtures
            r.problems = [x.replace(str(d) + "/", "") for x in r.problems]
            results.append(r)
            mark = "skip" if r.code is None else "ok" if r.ok else "FAIL"
            print(
                f"{mark:4} {r.case:48} exit {r.code!s:4} {r.seconds:6.1f} s {r.rss_mb:6.0f} MB  "
                f"{'; '.join(r.problems) if r.problems else r.first_line[:110]}",
                flush=True,
            )
        if Path("/tmp/roughsense-pwned").exists():
            results.append(
                Result("yaml/python_tag_executed", None, 0, 0, False, ["/tmp/roughsense-pwned exists"], "")
            )
        failed = [r for r in results if not r.ok]
        print(
            f"\n{len(results) - len(failed)} of {len(results)} cases passed "
            f"({sum(r.code is None for r in results)} skipped) in {time.monotonic() - t0:.0f} s"
        )
        if a.markdown:
            rows = ["| case | exit | s | MB | result |", "|---|---|---|---|---|"]
            for r in results:
                res = "skipped" if r.code is None else ("ok" if r.ok else "FAIL: " + "; ".join(r.problems))
                rows.append(
                    f"| {r.case} | {r.code} | {r.seconds:.1f} | {r.rss_mb:.0f} | {res} {('`' + r.first_line[:100].replace('|', '/') + '`') if r.ok and r.first_line else ''} |"
                )
            a.markdown.write_text("\n".join(rows) + "\n")
        return 1 if failed else 0
    finally:
        if getattr(f, "umount", None):
            subprocess.run(["umount", "-l", str(f.umount)], capture_output=True)  # type: ignore[attr-defined]
        if not a.keep:
            shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
