"""Figures, Open3D scenes, the offscreen worker, the window and the notebook helpers."""

from roughsense.viz.display import register_display

register_display()  # inside IPython a CostMap displays as its figure
