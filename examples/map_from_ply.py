"""Cost map V_pc of an exported PLY map, whole and around a rover pose.

    python examples/map_from_ply.py [--out DIR]
"""

import numpy as np
from _common import out_dir, synthetic_map

from roughsense.config import Config
from roughsense.io.clouds import write_cloud
from roughsense.mapping import map_cloud

out = out_dir(__doc__, "out/example_map")
ply = write_cloud(out / "site.ply", synthetic_map())          # stands in for your exported map
cfg = Config()

whole = map_cloud(ply, cfg)                                   # every cell of the map
cm = whole.costmap
cm.save(out / "site_costmap.npz")
cm.save_png(out / "site_v_pc.png", "v_pc")
cm.save_ply(out / "site_v_pc.ply", "v_pc")                    # open with open3d.visualization.draw
s = whole.summary()
print(f"whole map: {s['known']} of {s['cells']} cells, V_pc median {s['median']:.3f}, max {s['max']:.3f}, "
      f"{s['seconds']:.2f} s")

local = map_cloud(ply, cfg, pose=(6.0, 6.0, 0.3))              # the 5 m window around the rover
print(f"window around (6, 6): {local.costmap.geometry.shape} cells, "
      f"V_pc median {local.summary()['median']:.3f}")
half = cm.geometry.nx // 2                                    # the synthetic map: smooth left, rocky right
print(f"V_pc median: smooth half {np.nanmedian(cm['v_pc'][:, :half]):.3f}, "
      f"rock field {np.nanmedian(cm['v_pc'][:, half:]):.3f}")
