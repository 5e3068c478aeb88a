"""Nav2 ``map_server`` map files: write one layer as ``NAME.yaml`` + image, and read such files back.

Default ``mode: raw``: pixel = cost 0..100, 255 = unknown, read back by Nav2 to the same
OccupancyGrid values. ``scale`` (PNG with alpha) and ``trinary`` (PGM, thresholds) are there for
stacks that want them. The value range of the costs (:mod:`.costs`) is written to the YAML's
``roughsense`` block so that the values can be recovered.

The reader :func:`read_nav2` implements the loading rules Nav2 documents for ``map_server``
(``nav2_map_server::loadMapFromFile``): pixel lightness is the mean of R, G, B (and of the alpha
in trinary mode), ``occ = 1 - lightness`` (``lightness`` if ``negate``), then trinary
(``occ > occupied_thresh`` → 100, ``occ < free_thresh`` → 0, else -1), scale (transparent → -1,
else the same thresholds and ``rint(100 (occ - free) / (occupied - free))`` between them) or raw
(the 8-bit value itself if it is 0..100, else -1); image row 0 is the top (largest y) row.

    >>> files = write_nav2(costmap, "maps/site", layer="v_corrected")   # site.yaml + site.pgm
    >>> grid = read_nav2(files.yaml)            # Nav2Map: int8 data, resolution, origin, ...
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.errors import ArgumentError, CostMapError, InputFileError
from roughsense.io.atomic import atomic_path, atomic_write_text
from roughsense.io.export.costs import check_layer, costs_to_values, grid_costmap, layer_costs

NAV2_MODES = ("raw", "scale", "trinary")
RAW_UNKNOWN_PIXEL = 255  # raw mode: any value > 100 reads as unknown
TRINARY_UNKNOWN_PIXEL = 205  # map_saver's unknown shade: occ = 0.196, between the thresholds


@dataclass(frozen=True)
class Nav2Files:
    """The two files of a Nav2 map."""

    yaml: Path
    image: Path


@dataclass(frozen=True)
class Nav2Map:
    """A map as Nav2's ``map_server`` loads it: ``data`` int8 ``(height, width)`` with row 0 at
    the origin (bottom), 0..100 or -1, like ``OccupancyGrid.data`` reshaped."""

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    mode: str
    negate: int
    occupied_thresh: float
    free_thresh: float
    image: Path
    extra: dict = field(default_factory=dict)

    def to_costmap(self, layer: str | None = None) -> CostMap:
        """The grid as a one-layer CostMap (values from the ``roughsense`` block's range, else
        cost / 100). The origin must lie on the resolution's lattice (it does for our exports)."""
        rs = self.extra if isinstance(self.extra, dict) else {}
        layer = layer or rs.get("layer", "cost")
        lo, hi = float(rs.get("value_min", 0.0)), float(rs.get("value_max", 1.0))
        return grid_costmap(
            self.data,
            self.resolution,
            self.origin[:2],
            rs.get("frame", "map"),
            {layer: costs_to_values(self.data, lo, hi)},
            {"source": str(self.image)},
        )


def nav2_paths(path: str | os.PathLike, layer: str, image_suffix: str) -> tuple[Path, Path]:
    """``PATH.yaml`` + ``PATH.<suffix>``; an existing folder gets ``<layer>.yaml`` inside it."""
    p = Path(path)
    if p.is_dir():
        p = p / layer
    if p.suffix.lower() in (".yaml", ".yml"):
        return p, p.with_suffix(image_suffix)
    return p.parent / (p.name + ".yaml"), p.parent / (p.name + image_suffix)


def write_nav2(
    costmap: CostMap,
    path: str | os.PathLike,
    layer: str | None = None,
    mode: str = "raw",
    vmin: float | None = None,
    vmax: float | None = None,
    occupied_thresh: float = 0.65,
    free_thresh: float = 0.25,
) -> Nav2Files:
    """Write one layer as Nav2 ``map_server`` files (YAML + image), atomically.

    ``mode="raw"`` (default): an 8-bit PGM whose pixel is the cost 0..100 and 255 where unknown;
    Nav2 loads exactly those costs (-1 for 255). ``mode="scale"``: an RGBA PNG, grey
    ``255 * (1 - cost / 100)``, transparent where unknown, with ``free_thresh: 0`` and
    ``occupied_thresh: 1`` so that Nav2's linear scale returns the cost. ``mode="trinary"``: a PGM
    like map_saver's — white (254) where cost <= 100 * free_thresh, black (0) where cost >=
    100 * occupied_thresh, grey (unknown) elsewhere: Nav2 then reads 0, 100 and -1 only.
    """
    if mode not in NAV2_MODES:
        raise ArgumentError(f"Nav2 mode '{mode}': expected one of {', '.join(NAV2_MODES)}")
    if not (0.0 <= free_thresh < occupied_thresh <= 1.0):
        raise CostMapError(
            f"Nav2 thresholds: expected 0 <= free_thresh ({free_thresh}) < occupied_thresh "
            f"({occupied_thresh}) <= 1"
        )
    layer = check_layer(costmap, layer)
    cost, lo, hi = layer_costs(costmap, layer, vmin, vmax)
    g = costmap.geometry
    if g.size == 0:
        raise CostMapError("cost map has no cells to export")
    img = np.flipud(cost)  # image row 0 = top = largest y
    known = img >= 0
    if mode == "raw":
        pix = np.where(known, img, RAW_UNKNOWN_PIXEL).astype(np.uint8)
        thresholds = (occupied_thresh, free_thresh)
        suffix = ".pgm"
    elif mode == "scale":
        grey = np.rint(255.0 * (1.0 - np.clip(img, 0, 100) / 100.0)).astype(np.uint8)
        thresholds = (1.0, 0.0)
        suffix = ".png"
    else:
        # like Nav2's map_saver: free 254, lethal 0, anything else an "unknown" grey that Nav2
        # reads as unknown under these thresholds (205 when free_thresh < 0.196, else mid-grey)
        unknown_pix = trinary_unknown_pixel(occupied_thresh, free_thresh)
        free_i, occ_i = int(np.rint(free_thresh * 100)), int(np.rint(occupied_thresh * 100))
        pix = np.full(img.shape, unknown_pix, np.uint8)
        pix[known & (img <= free_i)] = 254
        pix[known & (img >= occ_i)] = 0
        thresholds = (occupied_thresh, free_thresh)
        suffix = ".pgm"
    yaml_path, img_path = nav2_paths(path, layer, suffix)
    if mode == "scale":
        rgba = np.empty(img.shape + (4,), np.uint8)
        rgba[..., :3] = np.where(known, grey, TRINARY_UNKNOWN_PIXEL)[..., None]
        rgba[..., 3] = np.where(known, 255, 0)
        _write_png(img_path, rgba)
    else:
        _write_pgm(img_path, pix, f"RoughSense layer {layer}, Nav2 mode {mode}")
    x0, y0 = g.origin
    unknown_desc = {"raw": str(RAW_UNKNOWN_PIXEL), "scale": "transparent"}.get(mode)
    if unknown_desc is None:
        unknown_desc = str(trinary_unknown_pixel(occupied_thresh, free_thresh))
    doc = (
        f"# Nav2 map_server map: RoughSense layer '{layer}' ({mode} mode)\n"
        f"# cost = round(100 * clip((value - value_min) / (value_max - value_min), 0, 1)); unknown -> -1\n"
        f"image: {img_path.name}\n"
        f"mode: {mode}\n"
        f"resolution: {_num(g.resolution)}\n"
        f"origin: [{_num(x0)}, {_num(y0)}, 0.0]\n"
        f"negate: 0\n"
        f"occupied_thresh: {_num(thresholds[0])}\n"
        f"free_thresh: {_num(thresholds[1])}\n"
        f"roughsense:\n"
        f"  layer: {layer}\n"
        f"  frame: {g.frame}\n"
        f"  value_min: {_num(lo)}\n"
        f"  value_max: {_num(hi)}\n"
        f"  known_cells: {int(known.sum())}\n"
        f"  unknown_pixel: {unknown_desc}\n"
    )
    atomic_write_text(yaml_path, doc)
    return Nav2Files(yaml_path, img_path)


def trinary_unknown_pixel(occupied_thresh: float, free_thresh: float) -> int:
    """Grey written for unknown cells in trinary mode: 205 (map_saver's) if Nav2 reads it as
    unknown under the thresholds, else the grey halfway between them."""
    occ205 = 1.0 - TRINARY_UNKNOWN_PIXEL / 255.0
    if free_thresh <= occ205 <= occupied_thresh:
        return TRINARY_UNKNOWN_PIXEL
    return int(np.rint(255.0 * (1.0 - (free_thresh + occupied_thresh) / 2.0)))


def _num(v: float) -> str:
    return repr(float(v))


def _write_pgm(path: Path, pix: np.ndarray, comment: str) -> None:
    h, w = pix.shape
    header = f"P5\n# {comment}\n{w} {h}\n255\n".encode("ascii")
    with atomic_path(path) as tmp:
        tmp.write_bytes(header + np.ascontiguousarray(pix, np.uint8).tobytes())


def _write_png(path: Path, rgba: np.ndarray) -> None:
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(rgba, "RGBA").save(tmp, format="PNG")


def read_nav2(yaml_path: str | os.PathLike) -> Nav2Map:
    """Load a Nav2 ``map_server`` map (YAML + image) with Nav2's documented semantics."""
    import yaml
    from PIL import Image

    p = Path(yaml_path)
    if not p.is_file():
        raise InputFileError(f"Nav2 map file {p} does not exist")
    try:
        doc = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise InputFileError(f"{p} is not valid YAML: {e}") from None
    if not isinstance(doc, dict):
        raise InputFileError(f"{p}: expected a YAML mapping with image, resolution, origin, ...")
    for key in ("image", "resolution", "origin", "free_thresh", "occupied_thresh", "negate"):
        if key not in doc:
            raise InputFileError(f"{p}: missing required key '{key}' of a Nav2 map")
    origin = doc["origin"]
    if not isinstance(origin, (list, tuple)) or len(origin) != 3:
        raise InputFileError(f"{p}: 'origin' should have 3 elements [x, y, yaw], got {origin!r}")
    mode = str(doc.get("mode", "trinary")).lower()
    if mode not in NAV2_MODES:
        raise InputFileError(f"{p}: mode '{mode}': expected one of {', '.join(NAV2_MODES)}")
    negate = int(bool(doc["negate"]))
    occ_th, free_th = float(doc["occupied_thresh"]), float(doc["free_thresh"])
    img_path = Path(str(doc["image"]))
    if not img_path.is_absolute():
        img_path = p.parent / img_path
    if not img_path.is_file():
        raise InputFileError(f"{p}: image {img_path} does not exist")
    try:
        with Image.open(img_path) as im:
            im.load()
            has_alpha = im.mode in ("RGBA", "LA", "PA") or (im.mode == "P" and "transparency" in im.info)
            rgba = np.asarray(im.convert("RGBA"), dtype=np.float64)
    except Exception as e:  # PIL raises many types for foreign or damaged files
        raise InputFileError(f"{img_path} is not a readable image: {e}") from None
    rgb, alpha = rgba[..., :3], rgba[..., 3]
    if mode == "trinary" and has_alpha:
        shade = (rgb.sum(axis=-1) + alpha) / 4.0 / 255.0
    else:
        shade = rgb.mean(axis=-1) / 255.0
    occ = shade if negate else 1.0 - shade
    if mode == "trinary":
        cell = np.where(occ > occ_th, 100, np.where(occ < free_th, 0, -1))
    elif mode == "scale":
        cell = np.where(
            occ > occ_th,
            100,
            np.where(occ < free_th, 0, np.rint((occ - free_th) / (occ_th - free_th) * 100.0)),
        )
        cell = np.where(alpha < 255, -1, cell)
    else:
        v = np.round(shade * 255.0)
        cell = np.where((v >= 0) & (v <= 100), v, -1)
    data = np.flipud(cell).astype(np.int8)
    return Nav2Map(
        data,
        float(doc["resolution"]),
        cast(tuple[float, float, float], tuple(float(o) for o in origin)),
        mode,
        negate,
        occ_th,
        free_th,
        img_path,
        doc.get("roughsense") or {},
    )


__all__ = [
    "NAV2_MODES",
    "Nav2Files",
    "Nav2Map",
    "nav2_paths",
    "write_nav2",
    "read_nav2",
    "trinary_unknown_pixel",
]
