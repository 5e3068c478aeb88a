"""The CLI-level property (issue 14 items 1 and 7): ``roughsense map`` on a damaged cloud (cut,
count edited, text line, bit flips, splices) exits 0 with a map of exactly the points its header
declares (kept + dropped), or exits 2 with one line on stderr naming the file and writes no map."""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.cli import main
from tests.property._settings import bounded
from tests.property.test_cloud_readers import _structural, body_start, declared, mutated

o3d = pytest.importorskip("open3d")

KINDS = [("ply", False), ("ply", True), ("pcd", False), ("pcd", True)]


def source(kind) -> bytes:
    suffix, ascii = kind
    rng = np.random.default_rng(7)
    pts = np.c_[rng.uniform(0, 2, (800, 2)), rng.normal(0, 0.01, 800)] + (10.0, 20.0, 1.0)
    if ascii:
        pts = np.round(pts * 1024) / 1024  # exact in Open3D's 6-digit ASCII PLY
    return pts, suffix


@bounded(25)
@given(kind=st.sampled_from(KINDS), data=st.data())
def test_map_of_a_damaged_cloud_is_exact_or_exit_2(tmp_path_factory, capsys, kind, data):
    tmp = tmp_path_factory.mktemp("cli")
    pts, suffix = source(kind)
    src = tmp / f"src.{suffix}"
    o3d.io.write_point_cloud(
        str(src), o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts)), write_ascii=kind[1]
    )
    raw = src.read_bytes()
    how = data.draw(st.sampled_from(["structural", "mutated", "flips"]), label="damage")
    if how == "structural":
        damaged = _structural(data.draw, raw, suffix, kind[1])
    elif how == "mutated":
        damaged = data.draw(mutated(raw, body_start(raw, suffix)))
    else:  # bits of values flipped, the length kept (binary: any value; ASCII: digit -> digit)
        buf = bytearray(raw)
        start = body_start(raw, suffix)
        for i in data.draw(st.lists(st.integers(start, len(buf) - 1), min_size=1, max_size=6)):
            if kind[1]:
                if chr(buf[i]).isdigit():
                    buf[i] = ord("0") + (buf[i] - ord("0") + 1) % 10
            else:
                buf[i] ^= 1 << data.draw(st.integers(0, 7))
        damaged = bytes(buf)
    bad = tmp / f"site.{suffix}"
    bad.write_bytes(damaged)
    out = tmp / "out"
    capsys.readouterr()
    code = main(["map", str(bad), "-o", str(out)])
    stdout, err = capsys.readouterr()
    assert "Traceback" not in err
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
        assert len(lines) == 1 and str(bad) in lines[0], err
        assert not (out / "site_costmap.npz").exists()
        event("exit 2: " + re.sub(r"[0-9.e+-]+", "N", lines[0].split(": ", 2)[-1])[:70])
        return
    assert code == 0, (code, err)
    event("exit 0")
    m = re.search(rf"{re.escape(str(bad))}: (\d+) points \((\d+) dropped\)", stdout)
    assert m, stdout
    assert int(m.group(1)) + int(m.group(2)) == declared(damaged, suffix)
    assert (out / "site_costmap.npz").is_file()
