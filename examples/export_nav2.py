"""Export a cost map layer for planners: Nav2 map_server files, a GridMap bag, a cell table.

    python examples/export_nav2.py [--out DIR]
"""

import numpy as np
from _common import out_dir, synthetic_map

from roughsense.export import read_nav2, write_gridmap_bag, write_nav2
from roughsense.mapping import map_cloud

out = out_dir(__doc__, "out/example_export")
cm = map_cloud(synthetic_map(), progress=False).costmap
files = write_nav2(cm, out / "vibration", layer="v_pc")               # PGM + YAML, costs 0..100, unknown 255
back = read_nav2(files.yaml)                                           # Nav2's documented loading semantics
print(f"Nav2: {files.yaml.name}, {back.data.shape[1]} x {back.data.shape[0]} cells at {back.resolution} m, "
      f"origin {back.origin[:2]}")
cost = np.round(np.clip(cm["v_pc"], 0, 1) * 100)
known = np.isfinite(cm["v_pc"])
print("round trip: max |cost difference| =", int(np.abs(back.data[known] - cost[known]).max()))
write_gridmap_bag(cm, out / "gridmap_bag", overwrite=True)            # grid_map_msgs/GridMap, all layers
cm.to_dataframe(known_only="v_pc").to_csv(out / "cells.csv", index=False)
print("wrote", files.yaml, out / "gridmap_bag", out / "cells.csv")
