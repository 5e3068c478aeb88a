"""A 3D view of a cost map rendered offscreen to PNG (no display needed).

    python examples/render_3d.py [--out DIR]
"""

from _common import out_dir, synthetic_map

from roughsense.mapping import map_cloud
from roughsense.viz import Scene, render_png

out = out_dir(__doc__, "out/example_3d")
cm = map_cloud(synthetic_map(), progress=False).costmap
scene = Scene(cm, view="v_pc")
print("wrote", render_png(scene, out / "v_pc_3d.png", width=960, height=640, camera="oblique"))
