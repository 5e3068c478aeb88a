"""Jupyter display of a :class:`~roughsense.core.costmap.CostMap` as its 2D figure.

The cost map (core) knows nothing of figures; this registers the figure as CostMap's
``image/png`` formatter with IPython. Importing :mod:`roughsense.viz` calls
:func:`register_display`; it is light (the figure modules load when a cost map is first shown)
and does nothing outside IPython.
"""

from __future__ import annotations

import sys


def costmap_png(costmap) -> bytes:
    """PNG bytes of a cost map's 2D figure of its default layer (90 dpi)."""
    from roughsense.viz.figures import figure_png
    from roughsense.viz.maps import plot_costmap

    return figure_png(plot_costmap(costmap, costmap.default_layer()), dpi=90)


def register_display(formatter=None) -> bool:
    """Register :func:`costmap_png` for CostMap in ``formatter`` (an IPython ``DisplayFormatter``;
    default: the running shell's). Returns False outside IPython (nothing to register with)."""
    if formatter is None:
        if "IPython" not in sys.modules:
            return False
        from IPython import get_ipython

        shell = get_ipython()
        if shell is None:
            return False
        formatter = shell.display_formatter
    formatter.formatters["image/png"].for_type_by_name("roughsense.core.costmap", "CostMap", costmap_png)
    return True


__all__ = ["costmap_png", "register_display"]
