"""``roughsense map`` on a binary PLY / PCD imports only what its work needs (issue 15 item 2),
checked in a fresh interpreter: numba (the kernels), no matplotlib (the .png is drawn by
roughsense.viz.raster_map), no Open3D (the cloud is read by the binary reader, the .ply mesh written
with NumPy), no pandas, no rosbags, and not scipy.linalg (numba's BLAS probe, skipped by roughsense.core.kernels.numba_startup)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest


def _cloud(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 4.0, (6000, 2))
    return np.c_[xy, 0.02 * np.sin(3 * xy[:, 0]) + rng.normal(0.0, 0.005, len(xy))]


def _write(path, pts: np.ndarray) -> None:
    if path.suffix == ".ply":
        head = (
            f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pts)}\n"
            "property double x\nproperty double y\nproperty double z\nend_header\n"
        )
        data = pts.astype("<f8")
    else:
        head = (
            "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\n"
            f"TYPE F F F\nCOUNT 1 1 1\nWIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
            f"POINTS {len(pts)}\nDATA binary\n"
        )
        data = pts.astype("<f4")
    path.write_bytes(head.encode("ascii") + data.tobytes())


@pytest.mark.parametrize("suffix", [".ply", ".pcd"])
def test_map_of_a_binary_cloud_imports_no_open3d(tmp_path, suffix):
    src = tmp_path / f"site{suffix}"
    _write(src, _cloud())
    out = tmp_path / "out"
    code = (
        "import sys, io, json, contextlib\n"
        "from roughsense.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()) as so:\n"
        f"    rc = main(['map', {str(src)!r}, '--whole', '-o', {str(out)!r}])\n"
        "mods = set(sys.modules)\n"
        "top = sorted({m.split('.')[0] for m in mods} & {'open3d', 'numba', 'matplotlib', 'pandas', 'rosbags', 'dash', 'plotly'})\n"
        "print(json.dumps([rc, top, 'scipy.linalg' in mods, so.getvalue()]))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=240)
    assert p.returncode == 0, p.stderr[-2000:]
    rc, top, linalg, stdout = json.loads(p.stdout.strip().splitlines()[-1])
    assert rc == 0 and "6000 points" in stdout
    assert top == ["numba"]  # the .png drawn by NumPy + Pillow (roughsense.viz.raster_map)
    assert not linalg
    written = sorted(f.name for f in out.iterdir())
    assert written == ["config.yaml", "site_costmap.npz", "site_v_pc.ply", "site_v_pc.png"]
    # the NumPy-written mesh is the one Open3D reads (checked in this process, not the child)
    import open3d as o3d

    mesh = o3d.io.read_triangle_mesh(str(out / "site_v_pc.ply"))
    assert len(mesh.triangles) > 0 and len(mesh.vertex_colors) == len(mesh.vertices)
