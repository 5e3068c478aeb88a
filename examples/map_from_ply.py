"""Cost map V_pc of an exported SLAM map (.ply): whole map, layers, figure, 3D mesh.

python examples/map_from_ply.py                 # makes a seeded synthetic map first
python examples/map_from_ply.py --ply site.ply --out out/
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from roughsense import (
    Config,
    make_terrain,
    map_cloud,
    plot_costmap,
    save_costmap,
    write_cloud,
    write_costmap_ply,
)


def synthetic_ply(path: Path, seed: int = 0, n_points: int = 150_000) -> Path:
    """A lunar-analogue patch (rocks, craters) sampled like an accumulated LiDAR map, 3 mm noise."""
    ter = make_terrain("lunalab", seed=seed, length=8.0)
    x0, x1, y0, y1 = ter.extent
    rng = np.random.default_rng(seed)
    x, y = rng.uniform(x0, x1, n_points), rng.uniform(y0, y1, n_points)
    z = ter.height_at(x, y) + rng.normal(0.0, 0.003, n_points)
    return write_cloud(path, np.column_stack([x, y, z]))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ply", help="point-cloud map (default: generate one)")
    ap.add_argument("--out", default="roughsense-examples/map_from_ply", help="output folder")
    a = ap.parse_args(argv)
    out = Path(a.out)
    ply = Path(a.ply) if a.ply else synthetic_ply(out / "site.ply")
    result = map_cloud(ply, Config())  # the paper's defaults: 0.25 m cells, RANSAC, RMSE
    cm = result.costmap
    s = result.summary()
    print(
        f"{ply}: {s['points']} points -> {s['known']} of {s['cells']} cells known, "
        f"V_pc median {s['median']:.3f}, max {s['max']:.3f} ({s['seconds']:.2f} s)"
    )
    print("layers:", ", ".join(cm.names))
    print(cm.to_dataframe(known_only="v_pc")[["x", "y", "v_pc", "v_pc_raw", "n_points", "slope_deg"]].head())
    for p in (
        save_costmap(cm, out / "costmap.npz"),
        plot_costmap(cm, "v_pc", path=out / "v_pc.png"),
        write_costmap_ply(cm, out / "v_pc.ply"),
    ):
        print("wrote", p)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
