"""Top-down figures of a cost map (one layer, or a run's V_pc | V_imu | V_corrected) and of a
run's RLS fit; the conventions (backend, saving) are :mod:`roughsense.viz.figures`."""

from __future__ import annotations

import numpy as np

from roughsense.core.layers import SCORE_LAYERS, UNIT_RANGE_LAYERS, label
from roughsense.viz.colors import CMAP, STATUS_VIEW, UNKNOWN_COLOR
from roughsense.viz.figures import pyplot, save_figure

PATH_COLOR = "crimson"
#: the cell colour behind the observed-cell key (a dark viridis shade, as under most outlines)
OBSERVED_KEY_BACKGROUND = "#3b528b"
OBSERVED_INSET = 0.08  # observed-cell outlines are inset by this fraction of a cell


def layer_title(name: str) -> str:
    """The title of a layer, the same in every figure, 3D legend and report: its label from
    :mod:`roughsense.core.layers` (``cell status`` for the status view)."""
    return "cell status" if name == STATUS_VIEW else label(name)


def _legend_classes():
    """The legend key of the observed cells (a white outline on a map-coloured cell, so that it
    shows on a white legend) and its handler."""
    from matplotlib.legend_handler import HandlerBase
    from matplotlib.patches import Patch, Rectangle

    class ObservedKey(Patch):
        """Legend handle of the observed cells."""

    class ObservedKeyHandler(HandlerBase):
        def create_artists(self, legend, orig_handle, xdescent, ydescent, width, height, fontsize, trans):
            side = min(width, height * 1.8)
            x0 = -xdescent + (width - side) / 2.0
            bg = Rectangle((x0, -ydescent), side, height, facecolor=OBSERVED_KEY_BACKGROUND, transform=trans)
            pad = 0.2 * height
            fg = Rectangle(
                (x0 + pad, -ydescent + pad),
                side - 2 * pad,
                height - 2 * pad,
                facecolor="none",
                edgecolor="white",
                linewidth=1.3,
                transform=trans,
            )
            return [bg, fg]

    return ObservedKey, ObservedKeyHandler


def observed_key(text: str = "observed cells (IMU)"):
    """The legend handle of the observed cells and the ``handler_map`` that draws it."""
    key_cls, handler_cls = _legend_classes()
    return key_cls(label=text), {key_cls: handler_cls()}


def map_legend_handles(ax) -> tuple[list, dict]:
    """(handles, handler_map) of every mark drawn on a map axes by :func:`draw_layer`: unknown
    (hatched grey), observed cells, driven path, start and end of the path — each only if drawn."""
    from matplotlib.patches import Patch

    gids = {a.get_gid() for a in ax.get_children()}
    handles = [Patch(facecolor=UNKNOWN_COLOR, hatch="///", edgecolor="grey", label="unknown (no data)")]
    hmap: dict = {}
    if "observed" in gids:
        key, hmap = observed_key()
        handles.append(key)
    for line in ax.lines:
        if line.get_gid() in ("path", "start", "end"):
            handles.append(line)
    return handles, hmap


def draw_layer(
    ax,
    costmap,
    layer: str = "v_pc",
    vmin=None,
    vmax=None,
    cmap: str = CMAP,
    path_xy=None,
    observed: bool = True,
    colorbar: bool = True,
):
    """Draw one layer of a cost map on ``ax`` (unknown hatched grey, observed cells outlined in
    white, the driven path crimson with its start and end marked); returns the image. Each mark
    has a legend entry (:func:`map_legend_handles`)."""
    plt = pyplot()
    a = costmap[layer]
    g = costmap.geometry
    if vmin is None and vmax is None and layer in UNIT_RANGE_LAYERS:
        vmin, vmax = 0.0, 1.0
    ax.set_facecolor(UNKNOWN_COLOR)
    ax.add_patch(
        plt.Rectangle(
            (g.extent[0], g.extent[2]),
            g.extent[1] - g.extent[0],
            g.extent[3] - g.extent[2],
            facecolor=UNKNOWN_COLOR,
            edgecolor="none",
            hatch="///",
            zorder=0,
            alpha=0.6,
            gid="unknown",
        )
    )
    im = ax.imshow(
        np.ma.masked_invalid(a),
        origin="lower",
        extent=g.extent,
        cmap=cmap,
        vmin=vmin,
        vmax=vmax,
        interpolation="nearest",
        zorder=1,
    )
    if observed and "observed" in costmap and layer != "observed":
        obs = costmap["observed"] > 0
        if obs.any():
            from matplotlib.collections import PolyCollection

            xc, yc = g.centers()
            h = g.resolution * (0.5 - OBSERVED_INSET)
            x, y = xc[obs], yc[obs]
            squares = np.stack(
                [
                    np.column_stack([x + dx * h, y + dy * h])
                    for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1))
                ],
                axis=1,
            )
            ax.add_collection(
                PolyCollection(
                    squares,
                    facecolors="none",
                    edgecolors="white",
                    linewidths=0.7,
                    zorder=2,
                    gid="observed",
                )
            )
    if path_xy is not None and len(path_xy):
        pxy = np.asarray(path_xy)
        ax.plot(
            pxy[:, 0], pxy[:, 1], "-", color=PATH_COLOR, lw=1.2, zorder=3, label="driven path", gid="path"
        )
        ax.plot(
            pxy[0, 0],
            pxy[0, 1],
            "o",
            ms=5,
            mfc="white",
            mec=PATH_COLOR,
            mew=1.3,
            zorder=4,
            label="start",
            gid="start",
        )
        ax.plot(
            pxy[-1, 0],
            pxy[-1, 1],
            "o",
            ms=5,
            mfc=PATH_COLOR,
            mec="white",
            mew=0.8,
            zorder=4,
            label="end",
            gid="end",
        )
    ax.set_aspect("equal")
    ax.set_xlabel(f"x [m] ({g.frame})")
    ax.set_ylabel(f"y [m] ({g.frame})")
    if colorbar:
        cb = plt.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        cb.set_label(label(layer))
    return im


def plot_costmap(costmap, layer: str = "v_pc", path=None, title: str | None = None, path_xy=None, **kw):
    """A top-down figure of one layer with a colour bar and a legend of every mark (unknown,
    observed cells, path, start, end); saved to ``path`` if given (returns the path), else
    returned as a Figure. A PNG of a numeric layer without path or observed cells is drawn
    without matplotlib (:mod:`roughsense.viz.raster_map`, the same figure at a tenth of the cost)."""
    if path is not None and str(path).lower().endswith(".png"):
        from roughsense.viz import raster_map

        if raster_map.can_draw(costmap, layer, path_xy, **kw):
            return raster_map.write_layer_png(costmap, layer, path, title)
    plt = pyplot()
    g = costmap.geometry
    w = max(4.0, min(12.0, 2.0 + g.nx / max(g.ny, 1) * 5.0))
    fig, ax = plt.subplots(figsize=(w, 5.2))
    draw_layer(ax, costmap, layer, path_xy=path_xy, **kw)
    s = costmap.summary(layer)
    ax.set_title(title or f"{layer_title(layer)}\n{s['known']} of {s['cells']} cells known")
    handles, hmap = map_legend_handles(ax)
    ax.legend(handles=handles, handler_map=hmap, loc="upper right", fontsize=8, framealpha=0.85)
    if path is None:
        return fig
    return save_figure(fig, path)


def crop_to_known(costmap, layer: str = "v_pc", margin: int = 2):
    """The cost map cropped to the cells where ``layer`` is known (+ ``margin`` cells), so that
    run maps are readable; the whole map if that layer is absent or nowhere known."""
    if layer not in costmap:
        return costmap
    return costmap.cropped_to_known([layer], margin)


def plot_run_maps(costmap, path_xy=None, path=None, partial: bool = False):
    """V_pc (prediction), V_imu (observed cells), V_corrected, with the driven path, one colour
    bar per panel and one legend of every mark below them."""
    plt = pyplot()
    layers = [n for n in ("v_pc", "v_imu", "v_corrected") if n in costmap] or [
        n for n in SCORE_LAYERS if n in costmap
    ]
    view = crop_to_known(costmap)
    aspect = view.geometry.nx / max(view.geometry.ny, 1)
    horizontal = aspect < 1.6
    n = len(layers)
    if horizontal:
        size = (min(5.0 * n, 16), 5.2 / max(min(aspect, 1.6), 0.5) * 0.9 + 0.5)
        fig, axes = plt.subplots(1, n, figsize=size, layout="constrained")
    else:
        size = (min(12, 3 + 2.2 * aspect), 2.0 + 2.6 * n / max(aspect / 2.5, 1) + 0.5)
        fig, axes = plt.subplots(n, 1, figsize=size, layout="constrained")
    axes = np.atleast_1d(axes)
    for ax, name in zip(axes, layers):
        draw_layer(ax, view, name, path_xy=path_xy, observed=(name != "v_imu"))
        s = view.summary(name)
        what = "observed cells" if name == "v_imu" else "cells known"
        ax.set_title(f"{layer_title(name)}\n{s['known']} {what}", fontsize=9)
    return finish_map_figure(fig, axes[0], partial, path, loc="outside lower center")


def finish_map_figure(fig, map_ax, partial: bool, path=None, loc: str = "outside lower center"):
    """The end of every map figure: one legend below it for every mark of the maps (taken from
    ``map_ax``), the partial-run banner, and the figure saved (or returned when ``path`` is None)."""
    handles, hmap = map_legend_handles(map_ax)
    fig.legend(handles=handles, handler_map=hmap, loc=loc, ncols=len(handles), fontsize=8, frameon=False)
    if partial:
        fig.suptitle("PARTIAL RUN (stopped early)", color="crimson")
    if path is None:
        return fig
    return save_figure(fig, path)


def plot_rls(updates, path=None):
    """alpha, beta and the (V_pc, V_imu) of each observed cell over time."""
    plt = pyplot()
    df = updates
    t = df["t"] - df["t"].iloc[0]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    a1.plot(t, df["alpha"], label="alpha")
    a1.plot(t, df["beta"], label="beta")
    a1.set_ylabel("RLS parameters")
    a1.legend(loc="best", fontsize=8)
    a1.grid(alpha=0.3)
    obs = df["v_imu"].notna()
    a2.plot(t[obs], df["v_imu"][obs], ".", ms=4, label="V_imu (observed)")
    a2.plot(t[obs], df["v_pc"][obs], ".", ms=4, label="V_pc (predicted before)")
    if "v_corrected_prior" in df:
        a2.plot(t[obs], df["v_corrected_prior"][obs], ".", ms=4, label="V_corrected (predicted before)")
    a2.set_xlabel("time since first update [s]")
    a2.set_ylabel("score of the cell left")
    a2.set_ylim(-0.02, 1.02)
    a2.legend(loc="best", fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    if path is None:
        return fig
    return save_figure(fig, path)


__all__ = [
    "layer_title",
    "observed_key",
    "map_legend_handles",
    "draw_layer",
    "crop_to_known",
    "plot_costmap",
    "plot_run_maps",
    "plot_rls",
]
