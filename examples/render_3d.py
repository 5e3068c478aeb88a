"""Render a cost map in 3D to PNG offscreen (no display needed): cell planes coloured by a layer,
with the legend; optionally the map cloud coloured by cell.

    python examples/render_3d.py                           # maps a synthetic PLY first
    python examples/render_3d.py --costmap costmap.npz --cloud site.ply --layer v_pc --out out/
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from roughsense import Scene, load_costmap, map_cloud, read_cloud, render_png


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--costmap", help="cost map .npz (default: map a synthetic PLY first)")
    ap.add_argument("--cloud", help="point-cloud map to draw instead of the cell planes")
    ap.add_argument("--layer", default=None, help="layer (default v_corrected, else v_pc)")
    ap.add_argument("--out", default="roughsense-examples/render_3d", help="output folder")
    a = ap.parse_args(argv)
    out = Path(a.out)
    cloud = a.cloud
    if a.costmap:
        cm = load_costmap(a.costmap)
    else:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from map_from_ply import synthetic_ply

        cloud = synthetic_ply(out / "site.ply", n_points=60_000)
        cm = map_cloud(cloud).costmap
    scene = Scene(cm, a.layer or "")
    print("wrote", render_png(scene, out / "oblique.png", 960, 600, camera="oblique"))
    print("wrote", render_png(scene, out / "top.png", 960, 600, camera="top"))
    if cloud:
        print(
            "wrote",
            render_png(Scene(cm, a.layer or "", cloud=read_cloud(cloud).points), out / "cloud.png", 960, 600),
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
