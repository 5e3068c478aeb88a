"""Figures, Open3D scenes, the offscreen worker, the window and the notebook helpers. May import
core and io, never app, cli or simulate. The names below are imported on first use."""

from roughsense.lazy import attach
from roughsense.viz.display import register_display

register_display()  # inside IPython a CostMap displays as its figure

__getattr__, __dir__, __all__ = attach(
    __name__,
    {
        "Scene": "roughsense.viz.scene",
        "CAMERAS": "roughsense.viz.camera",
        "render_png": "roughsense.viz.offscreen",
        "check_offscreen": "roughsense.viz.offscreen",
        "has_display": "roughsense.viz.window",
        "show_window": "roughsense.viz.window",
        "make_viewer": "roughsense.viz.window",
        "NullViewer": "roughsense.viz.window",
        "show_map": "roughsense.viz.notebook",
        "show_3d": "roughsense.viz.notebook",
        "render_3d": "roughsense.viz.notebook",
        "plotly_3d": "roughsense.viz.notebook",
        "open_run": "roughsense.viz.notebook",
        "RunView": "roughsense.viz.notebook",
        "save_figure": "roughsense.viz.figures",
        "plot_costmap": "roughsense.viz.maps",
        "plot_run_maps": "roughsense.viz.maps",
        "plot_imu_scores": "roughsense.viz.plots_imu",
        "plot_spectra": "roughsense.viz.plots_imu",
        "plot_error_vs_distance": "roughsense.viz.plots_eval",
        "plot_bands": "roughsense.viz.plots_eval",
        "register_display": "roughsense.viz.display",
    },
)
