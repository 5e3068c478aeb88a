"""Cost maps in the formats planners read: Nav2 map files, OccupancyGrid / GridMap bags, tables.

=================  ==========================================================================
format             what is written
=================  ==========================================================================
``nav2``           ``NAME.yaml`` + ``NAME.pgm`` for Nav2's ``map_server`` (one layer). Default
                   ``mode: raw``: pixel = cost 0..100, 255 = unknown, read back by Nav2 to the
                   same OccupancyGrid values. ``scale`` (PNG with alpha) and ``trinary`` (PGM,
                   thresholds) are there for stacks that want them.
``occupancy-bag``  a ROS 2 bag with one ``nav_msgs/msg/OccupancyGrid`` topic per layer
                   (``/roughsense/<layer>``): cost 0..100, -1 = unknown.
``gridmap-bag``    a ROS 2 bag with one ``grid_map_msgs/msg/GridMap`` holding every layer as
                   float32 (NaN = unknown), values unscaled (``/roughsense/grid_map``).
``csv``/``parquet``  one row per cell (:meth:`CostMap.to_dataframe`): row, col, kx, ky, x, y, layers.
``npz``            the lossless cost map (:meth:`CostMap.save`).
=================  ==========================================================================

Costs. A layer value ``v`` becomes the integer cost ``round(100 * clip((v - lo) / (hi - lo), 0,
1))`` with ``[lo, hi] = [0, 1]`` for the normalised scores (``v_pc``, ``v_imu``, ``v_corrected``)
— so cost 37 is V = 0.37 — and the layer's finite min/max otherwise (both written to the YAML's
``roughsense`` block and the bag's metadata so the values can be recovered). Unknown (NaN) stays
unknown in every format: ``-1`` in an OccupancyGrid, NaN in a GridMap, empty in CSV, a reserved
pixel in Nav2 files.

The Nav2 reader :func:`read_nav2` implements the loading rules Nav2 documents for
``map_server`` (``nav2_map_server::loadMapFromFile``): pixel lightness is the mean of R, G, B (and
of the alpha in trinary mode), ``occ = 1 - lightness`` (``lightness`` if ``negate``), then trinary
(``occ > occupied_thresh`` → 100, ``occ < free_thresh`` → 0, else -1), scale (transparent → -1,
else the same thresholds and ``rint(100 (occ - free) / (occupied - free))`` between them) or raw
(the 8-bit value itself if it is 0..100, else -1); image row 0 is the top (largest y) row.

    >>> files = write_nav2(costmap, "maps/site", layer="v_corrected")   # site.yaml + site.pgm
    >>> grid = read_nav2(files.yaml)            # Nav2Map: int8 data, resolution, origin, ...
    >>> write_occupancy_bag(costmap, "maps/site_bag")
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry
from roughsense.errors import BagError, CostMapError, InputFileError
from roughsense.io.atomic import atomic_path, atomic_write_text

#: Layers holding normalised scores in [0, 1]: exported as cost = 100 * value.
SCORE_LAYERS = ("v_pc", "v_imu", "v_corrected")
UNIT_RANGE_LAYERS = SCORE_LAYERS + ("inlier_ratio", "observed", "filled")
FORMATS = ("nav2", "occupancy-bag", "gridmap-bag", "csv", "parquet", "npz")
NAV2_MODES = ("raw", "scale", "trinary")
UNKNOWN_COST = -1
RAW_UNKNOWN_PIXEL = 255  # raw mode: any value > 100 reads as unknown
TRINARY_UNKNOWN_PIXEL = 205  # map_saver's unknown shade: occ = 0.196, between the thresholds
GRIDMAP_TOPIC = "/roughsense/grid_map"
OCCUPANCY_PREFIX = "/roughsense"


# --------------------------------------------------------------------------------------------
# costs
def value_range(
    costmap: CostMap, layer: str, vmin: float | None = None, vmax: float | None = None
) -> tuple[float, float]:
    """The [lo, hi] mapped to costs 0..100: [0, 1] for score layers, else the finite min/max."""
    a = costmap[layer]
    if vmin is None or vmax is None:
        if layer in UNIT_RANGE_LAYERS:
            lo, hi = 0.0, 1.0
        else:
            k = a[np.isfinite(a)]
            lo, hi = (float(k.min()), float(k.max())) if k.size else (0.0, 1.0)
        vmin = lo if vmin is None else vmin
        vmax = hi if vmax is None else vmax
    if not (math.isfinite(vmin) and math.isfinite(vmax)):
        raise CostMapError(f"layer '{layer}': cost range [{vmin}, {vmax}] must be finite")
    if vmax <= vmin:
        if vmax < vmin:
            raise CostMapError(f"layer '{layer}': cost range [{vmin}, {vmax}] has max < min")
        vmax = vmin + 1.0  # a constant layer: every known cell gets cost 0
    return float(vmin), float(vmax)


def layer_costs(
    costmap: CostMap, layer: str, vmin: float | None = None, vmax: float | None = None
) -> tuple[np.ndarray, float, float]:
    """Integer costs 0..100 (int16, ``[row = y, col = x]``), -1 where unknown, and the range used."""
    lo, hi = value_range(costmap, layer, vmin, vmax)
    a = costmap[layer].astype(np.float64)
    known = np.isfinite(a)
    cost = np.full(a.shape, UNKNOWN_COST, np.int16)
    cost[known] = np.rint(np.clip((a[known] - lo) / (hi - lo), 0.0, 1.0) * 100.0).astype(np.int16)
    return cost, lo, hi


def costs_to_values(cost: np.ndarray, vmin: float = 0.0, vmax: float = 1.0) -> np.ndarray:
    """float32 values of integer costs (inverse of :func:`layer_costs` up to the 1 % step); -1 -> NaN."""
    c = np.asarray(cost)
    out = np.full(c.shape, np.nan, np.float32)
    ok = (c >= 0) & (c <= 100)
    out[ok] = (vmin + c[ok] / 100.0 * (vmax - vmin)).astype(np.float32)
    return out


def _check_layer(costmap: CostMap, layer: str | None) -> str:
    layer = layer or costmap.default_layer()
    if layer not in costmap:
        raise CostMapError(f"cost map has no layer '{layer}' (layers: {', '.join(costmap.names) or 'none'})")
    return layer


# --------------------------------------------------------------------------------------------
# Nav2 map_server files
@dataclass(frozen=True)
class Nav2Files:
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
        return _grid_costmap(
            self.data,
            self.resolution,
            self.origin[:2],
            rs.get("frame", "map"),
            {layer: costs_to_values(self.data, lo, hi)},
            {"source": str(self.image)},
        )


def _grid_costmap(data, resolution, origin_xy, frame, layers, meta) -> CostMap:
    res = float(resolution)
    kx0, ky0 = origin_xy[0] / res, origin_xy[1] / res
    if abs(kx0 - round(kx0)) > 1e-6 or abs(ky0 - round(ky0)) > 1e-6:
        raise CostMapError(
            f"map origin {tuple(origin_xy)} is not a multiple of the resolution {res} m: "
            "it does not sit on the RoughSense cell lattice"
        )
    g = GridGeometry(res, (int(round(kx0)), int(round(ky0))), np.asarray(data).shape, frame)
    return CostMap(g, layers, meta)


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
        raise CostMapError(f"Nav2 mode '{mode}': expected one of {', '.join(NAV2_MODES)}")
    if not (0.0 <= free_thresh < occupied_thresh <= 1.0):
        raise CostMapError(
            f"Nav2 thresholds: expected 0 <= free_thresh ({free_thresh}) < occupied_thresh "
            f"({occupied_thresh}) <= 1"
        )
    layer = _check_layer(costmap, layer)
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
        tuple(float(o) for o in origin),
        mode,
        negate,
        occ_th,
        free_th,
        img_path,
        doc.get("roughsense") or {},
    )


# --------------------------------------------------------------------------------------------
# ROS 2 bags: OccupancyGrid and GridMap
GRID_MAP_INFO_MSG = """\
# Resolution of the grid [m/cell].
float64 resolution
# Length in x-direction [m].
float64 length_x
# Length in y-direction [m].
float64 length_y
# Pose of the grid map center in the frame defined in `header` [m].
geometry_msgs/Pose pose
"""

GRID_MAP_MSG = """\
# Header (time and frame)
std_msgs/Header header
# Grid map header
grid_map_msgs/GridMapInfo info
# Grid map layer names.
string[] layers
# Grid map basic layer names (optional).
string[] basic_layers
# Grid map data, one column-major matrix per layer.
std_msgs/Float32MultiArray[] data
# Row start index (default 0).
uint16 outer_start_index
# Column start index (default 0).
uint16 inner_start_index
"""

_TYPESTORE = None


def ros2_typestore():
    """ROS 2 (Humble) typestore with ``grid_map_msgs/msg/GridMap`` and ``GridMapInfo`` registered
    (rosbags has no grid_map_msgs built in; definitions as documented for ROS 2 grid_map)."""
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        ts = get_typestore(Stores.ROS2_HUMBLE)
        types = {}
        types.update(get_types_from_msg(GRID_MAP_INFO_MSG, "grid_map_msgs/msg/GridMapInfo"))
        types.update(get_types_from_msg(GRID_MAP_MSG, "grid_map_msgs/msg/GridMap"))
        ts.register(types)
        _TYPESTORE = ts
    return _TYPESTORE


def _header(ts, stamp_ns: int, frame: str):
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](
        sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000)
    )
    return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame), stamp


def _pose(ts, x: float, y: float, z: float = 0.0):
    T = ts.types
    return T["geometry_msgs/msg/Pose"](
        position=T["geometry_msgs/msg/Point"](x=float(x), y=float(y), z=float(z)),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )


def occupancy_grid_msg(costmap: CostMap, layer: str, stamp_ns: int = 0, vmin=None, vmax=None, ts=None):
    """A ``nav_msgs/msg/OccupancyGrid`` of one layer (row-major from the origin cell, -1 unknown)."""
    ts = ts or ros2_typestore()
    T = ts.types
    cost, lo, hi = layer_costs(costmap, layer, vmin, vmax)
    g = costmap.geometry
    header, stamp = _header(ts, stamp_ns, g.frame)
    info = T["nav_msgs/msg/MapMetaData"](
        map_load_time=stamp,
        resolution=float(g.resolution),
        width=g.nx,
        height=g.ny,
        origin=_pose(ts, *g.origin),
    )
    return T["nav_msgs/msg/OccupancyGrid"](header=header, info=info, data=cost.astype(np.int8).ravel()), (
        lo,
        hi,
    )


def gridmap_msg(costmap: CostMap, layers=None, stamp_ns: int = 0, ts=None):
    """A ``grid_map_msgs/msg/GridMap`` of the layers (all by default), values as they are.

    grid_map's conventions: the matrix of a layer has ``size_x = nx`` rows (along x) and
    ``size_y = ny`` columns; index (0, 0) is the cell of largest x and y; the data are stored
    column-major (``layout.dim[0]`` is ``column_index``). ``info.pose`` is the map centre.
    """
    ts = ts or ros2_typestore()
    T = ts.types
    g = costmap.geometry
    names = list(layers or costmap.names)
    for n in names:
        _check_layer(costmap, n)
    header, _ = _header(ts, stamp_ns, g.frame)
    lx, ly = g.nx * g.resolution, g.ny * g.resolution
    info = T["grid_map_msgs/msg/GridMapInfo"](
        resolution=float(g.resolution),
        length_x=lx,
        length_y=ly,
        pose=_pose(ts, g.origin[0] + lx / 2.0, g.origin[1] + ly / 2.0),
    )
    Dim, Layout, F32 = (
        T["std_msgs/msg/MultiArrayDimension"],
        T["std_msgs/msg/MultiArrayLayout"],
        T["std_msgs/msg/Float32MultiArray"],
    )
    data = []
    for n in names:
        m = costmap[n][::-1, ::-1].T  # (size_x, size_y): M[i, j] = A[ny-1-j, nx-1-i]
        layout = Layout(
            dim=[
                Dim(label="column_index", size=g.ny, stride=g.nx * g.ny),
                Dim(label="row_index", size=g.nx, stride=g.nx),
            ],
            data_offset=0,
        )
        data.append(F32(layout=layout, data=np.ascontiguousarray(m.ravel(order="F"), dtype=np.float32)))
    return T["grid_map_msgs/msg/GridMap"](
        header=header,
        info=info,
        layers=names,
        basic_layers=[],
        data=data,
        outer_start_index=0,
        inner_start_index=0,
    )


def costmap_from_gridmap(msg) -> CostMap:
    """Inverse of :func:`gridmap_msg` (axis-aligned maps whose corner sits on the cell lattice)."""
    info = msg.info
    res = float(info.resolution)
    nx, ny = int(round(info.length_x / res)), int(round(info.length_y / res))
    x0 = info.pose.position.x - info.length_x / 2.0
    y0 = info.pose.position.y - info.length_y / 2.0
    layers = {}
    for name, arr in zip(msg.layers, msg.data):
        dims = arr.layout.dim
        if len(dims) != 2 or dims[0].label != "column_index":
            raise CostMapError(
                f"GridMap layer '{name}': expected a column-major 2-D array (dim[0] 'column_index')"
            )
        size_y, size_x = int(dims[0].size), int(dims[1].size)
        if (size_x, size_y) != (nx, ny):
            raise CostMapError(f"GridMap layer '{name}': {size_x} x {size_y} cells, info says {nx} x {ny}")
        m = np.asarray(arr.data, np.float32).reshape((size_x, size_y), order="F")
        m = np.roll(m, (-int(msg.outer_start_index), -int(msg.inner_start_index)), axis=(0, 1))
        layers[name] = m.T[::-1, ::-1]
    return _grid_costmap(
        np.empty((ny, nx)), res, (x0, y0), msg.header.frame_id, layers, {"source": "grid_map_msgs/GridMap"}
    )


def costmap_from_occupancy(msg, layer: str = "cost", vmin: float = 0.0, vmax: float = 1.0) -> CostMap:
    """A one-layer CostMap of an OccupancyGrid (value = vmin + cost / 100 * (vmax - vmin))."""
    info = msg.info
    data = np.asarray(msg.data, np.int8).reshape(int(info.height), int(info.width))
    return _grid_costmap(
        data,
        float(info.resolution),
        (info.origin.position.x, info.origin.position.y),
        msg.header.frame_id,
        {layer: costs_to_values(data, vmin, vmax)},
        {"source": "nav_msgs/OccupancyGrid"},
    )


def _write_bag(
    path: str | os.PathLike,
    messages: list[tuple[str, str, int, object]],
    overwrite: bool,
    storage: str = "sqlite3",
) -> Path:
    """Write (topic, msgtype, t_ns, msg) to a new ROS 2 bag folder, moved into place when complete."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    ts = ros2_typestore()
    dst = Path(path)
    if dst.exists() and not overwrite:
        raise BagError(f"bag {dst} exists already (remove it or pass overwrite=True)")
    dst.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(dir=dst.parent, prefix=f".{dst.name}.writing-"))
    tmp = work / dst.name
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    try:
        try:
            with Writer(tmp, version=9, storage_plugin=plugin) as writer:
                conns = {}
                for topic, msgtype, t_ns, msg in messages:
                    if topic not in conns:
                        conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
                    writer.write(conns[topic], int(t_ns), bytes(ts.serialize_cdr(msg, msgtype)))
        except Exception as e:  # rosbags WriterError / serialisation errors
            raise BagError(f"cannot write bag {dst}: {type(e).__name__}: {e}") from None
        if dst.exists():
            shutil.rmtree(dst) if dst.is_dir() else dst.unlink()
        os.replace(tmp, dst)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return dst


def _stamp(stamp_ns: int | None) -> int:
    return time.time_ns() if stamp_ns is None else int(stamp_ns)


def occupancy_layers(costmap: CostMap, layers=None) -> list[str]:
    """Layers exported as OccupancyGrids by default: the normalised scores present (else all)."""
    if layers:
        return [_check_layer(costmap, n) for n in layers]
    present = [n for n in SCORE_LAYERS if n in costmap]
    return present or costmap.names


def write_occupancy_bag(
    costmap: CostMap,
    path: str | os.PathLike,
    layers=None,
    stamp_ns: int | None = None,
    prefix: str = OCCUPANCY_PREFIX,
    overwrite: bool = False,
    storage: str = "sqlite3",
) -> Path:
    """A ROS 2 bag with one ``nav_msgs/msg/OccupancyGrid`` per layer on ``PREFIX/<layer>``."""
    t = _stamp(stamp_ns)
    msgs = []
    for n in occupancy_layers(costmap, layers):
        msg, _ = occupancy_grid_msg(costmap, n, t)
        msgs.append((f"{prefix.rstrip('/')}/{n}", "nav_msgs/msg/OccupancyGrid", t, msg))
    return _write_bag(path, msgs, overwrite, storage)


def write_gridmap_bag(
    costmap: CostMap,
    path: str | os.PathLike,
    layers=None,
    stamp_ns: int | None = None,
    topic: str = GRIDMAP_TOPIC,
    overwrite: bool = False,
    storage: str = "sqlite3",
) -> Path:
    """A ROS 2 bag with one ``grid_map_msgs/msg/GridMap`` (all layers by default) on ``topic``."""
    t = _stamp(stamp_ns)
    return _write_bag(
        path, [(topic, "grid_map_msgs/msg/GridMap", t, gridmap_msg(costmap, layers, t))], overwrite, storage
    )


def read_bag_costmaps(path: str | os.PathLike) -> dict[str, CostMap]:
    """Every OccupancyGrid / GridMap message of a bag as CostMaps, keyed by topic (last message
    of each topic). OccupancyGrid layers are named after the topic's last part, values cost/100."""
    from rosbags.highlevel import AnyReader

    p = Path(path)
    if not p.exists():
        raise InputFileError(f"bag {p} does not exist")
    out: dict[str, CostMap] = {}
    try:
        with AnyReader([p], default_typestore=ros2_typestore()) as reader:
            want = [
                c
                for c in reader.connections
                if c.msgtype in ("nav_msgs/msg/OccupancyGrid", "grid_map_msgs/msg/GridMap")
            ]
            for conn, _t, raw in reader.messages(connections=want):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.msgtype == "grid_map_msgs/msg/GridMap":
                    out[conn.topic] = costmap_from_gridmap(msg)
                else:
                    out[conn.topic] = costmap_from_occupancy(msg, conn.topic.rstrip("/").split("/")[-1])
    except (CostMapError, InputFileError):
        raise
    except Exception as e:  # rosbags reader errors on a foreign or damaged bag
        raise BagError(f"cannot read bag {p}: {type(e).__name__}: {e}") from None
    return out


# --------------------------------------------------------------------------------------------
# tables and one entry point
def write_table(
    costmap: CostMap, path: str | os.PathLike, fmt: str | None = None, known_only: str | None = None
) -> Path:
    """One row per cell (row, col, kx, ky, x, y [m], every layer) as CSV or Parquet (atomic)."""
    p = Path(path)
    fmt = fmt or ("parquet" if p.suffix.lower() in (".parquet", ".pq") else "csv")
    df = costmap.to_dataframe(known_only=known_only)
    with atomic_path(p) as tmp:
        if fmt == "parquet":
            try:
                df.to_parquet(tmp, index=False)
            except ImportError as e:
                raise CostMapError(f"Parquet output needs pyarrow (pip install pyarrow): {e}") from None
        elif fmt == "csv":
            df.to_csv(tmp, index=False, float_format="%.9g")
        else:
            raise CostMapError(f"table format '{fmt}': expected csv or parquet")
    return p


def read_table(path: str | os.PathLike, resolution: float, frame: str = "map") -> CostMap:
    """A CostMap back from a cell table written by :func:`write_table` (needs the resolution)."""
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"cell table {p} does not exist")
    df = pd.read_parquet(p) if p.suffix.lower() in (".parquet", ".pq") else pd.read_csv(p)
    for c in ("kx", "ky"):
        if c not in df.columns:
            raise InputFileError(f"{p}: missing column '{c}' of a RoughSense cell table")
    kx, ky = df["kx"].to_numpy(np.int64), df["ky"].to_numpy(np.int64)
    g = GridGeometry.from_keys(int(kx.min()), int(ky.min()), int(kx.max()), int(ky.max()), resolution, frame)
    names = [c for c in df.columns if c not in ("row", "col", "kx", "ky", "x", "y")]
    cm = CostMap.empty(g, names)
    r, c = ky - g.index0[1], kx - g.index0[0]
    for n in names:
        cm.layers[n][r, c] = df[n].to_numpy(np.float32)
    return cm


def _default_suffix(fmt: str) -> str:
    return {"csv": ".csv", "parquet": ".parquet", "npz": ".npz"}.get(fmt, "")


def export(
    costmap: CostMap,
    fmt: str,
    path: str | os.PathLike,
    layer: str | None = None,
    overwrite: bool = True,
    **kw,
) -> list[Path]:
    """Write ``costmap`` in one of :data:`FORMATS`; returns the files/folders written.

    ``layer`` picks the layer for ``nav2`` (default: the map's default layer), limits
    ``occupancy-bag`` / ``gridmap-bag`` to that one layer (default: the scores / all layers),
    and is ignored by the tables and ``npz`` (every layer).
    """
    if fmt not in FORMATS:
        raise CostMapError(f"export format '{fmt}': expected one of {', '.join(FORMATS)}")
    if layer is not None:
        _check_layer(costmap, layer)
    p = Path(path)
    if fmt == "nav2":
        f = write_nav2(costmap, p, layer, **kw)
        return [f.yaml, f.image]
    if fmt == "occupancy-bag":
        return [write_occupancy_bag(costmap, p, [layer] if layer else None, overwrite=overwrite, **kw)]
    if fmt == "gridmap-bag":
        return [write_gridmap_bag(costmap, p, [layer] if layer else None, overwrite=overwrite, **kw)]
    if not p.suffix:
        p = p.with_suffix(_default_suffix(fmt))
    if fmt == "npz":
        return [costmap.save(p)]
    return [write_table(costmap, p, fmt, **kw)]


__all__ = [
    "FORMATS",
    "NAV2_MODES",
    "SCORE_LAYERS",
    "Nav2Files",
    "Nav2Map",
    "value_range",
    "layer_costs",
    "costs_to_values",
    "write_nav2",
    "read_nav2",
    "ros2_typestore",
    "occupancy_grid_msg",
    "gridmap_msg",
    "costmap_from_gridmap",
    "costmap_from_occupancy",
    "write_occupancy_bag",
    "write_gridmap_bag",
    "read_bag_costmaps",
    "write_table",
    "read_table",
    "export",
]
