"""The online core (what the original ROS 2 node did), without ROS and without I/O.

Feed time-ordered records (:mod:`roughsense.core.records`) to :meth:`Estimator.feed`. Each time a pose
puts the rover in a new grid cell (past a small hysteresis, so that a rover standing on a border
does not flip between two cells), one update runs:

1. **observation** — V_imu of the cell just left, from the IMU samples taken while in it
   (:func:`roughsense.core.vibration.observe_cell`: only complete windows taken while moving, at least
   ``estimator.min_samples`` of them);
2. **correction** — the self-check scores the earlier predictions of that cell, every model of
   the :class:`~roughsense.core.models.suite.CorrectionSuite` (the paper's RLS ``alpha V_pc +
   beta`` among them) learns from it, and the published correction is applied to every known
   cell of the global map (refined near the rover);
3. **prediction** — V_pc of the window around the new pose (:class:`LocalPredictor`);
4. **map update** — the window is merged into the global map.

(The order is the paper's: the new parameters correct the new prediction.) Every update is logged
(:class:`UpdateRecord`): time, cell, V_pc, V_imu, alpha, beta, P, the predictions of the cells
around the rover (for the evaluation of error against distance) and the time of each block in
microseconds.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from roughsense.config import Config
from roughsense.core.blocks import BlockCostMap
from roughsense.core.costmap import CostMap
from roughsense.core.grid import GridGeometry, cell_keys, window_cells
from roughsense.core.mapstore import BlockStore, block_edge_for
from roughsense.core.models import Model
from roughsense.core.models.footprint import footprint_layers, footprint_offsets, heading_of
from roughsense.core.models.suite import SUITE_LAYERS, CorrectionSuite, cell_keys64
from roughsense.core.predictor import LocalPredictor
from roughsense.core.records import CloudMap, ImuBatch, ImuSample, Pose, Speed
from roughsense.core.runlog import Track, UpdateLog
from roughsense.core.vibration import ImuScorer, observe_cell

GLOBAL_LAYERS = (
    "v_pc",
    "v_pc_raw",
    "v_imu",
    "v_imu_raw",
    "v_corrected",
    "observed",
    "n_points",
    "z",
    "slope_deg",
    "inlier_ratio",
    "filled",
    "n_samples",
    "alpha",
    "beta",
    *SUITE_LAYERS,
)
BLOCKS = ("prediction", "observation", "correction", "map_update")
#: the global cost map stays one dense grid while its rectangle has at most this many cells
#: (~88 bytes a cell over its layers: 88 MB); beyond, it is block-sparse (:mod:`.mapstore`):
#: memory follows the cells the rover's windows covered, not the rectangle of the drive
MAX_DENSE_MAP_CELLS = 1_000_000


@dataclass
class UpdateRecord:
    """One update of the estimator (one row of the update log)."""

    index: int
    t: float
    x: float
    y: float
    z: float
    kx: int  # cell just entered
    ky: int
    left_kx: int | None  # cell just left (observed), None at the first update
    left_ky: int | None
    v_pc: float  # V_pc of the cell left, as predicted before it was observed
    v_corrected_prior: float  # its corrected prediction before the RLS update
    v_imu: float  # its observation (normalised), NaN if not observed
    v_imu_raw: float
    n_samples: int
    rls_reason: str
    alpha: float
    beta: float
    p00: float
    p01: float
    p11: float
    timing_us: dict = field(default_factory=dict)
    # predictions made at this update for the cells around the rover (after the correction)
    pred_kx: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    pred_ky: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    pred_v_pc: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    pred_v_corrected: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    pred_v_std: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    pred_v_hw95: np.ndarray = field(default_factory=lambda: np.zeros(0, np.float32))
    pred_model: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int8))
    #: every correction model's prediction of those cells, (models, n), in ``Estimator.models`` order
    pred_models: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.float32))

    def row(self) -> dict:
        d = {
            k: getattr(self, k)
            for k in (
                "index",
                "t",
                "x",
                "y",
                "z",
                "kx",
                "ky",
                "left_kx",
                "left_ky",
                "v_pc",
                "v_corrected_prior",
                "v_imu",
                "v_imu_raw",
                "n_samples",
                "rls_reason",
                "alpha",
                "beta",
                "p00",
                "p01",
                "p11",
            )
        }
        for b in BLOCKS:
            d[f"{b}_us"] = self.timing_us.get(b, float("nan"))
        return d


class Estimator:
    """Online vibration cost map: feed records in time order, read ``costmap`` and ``updates``."""

    def __init__(self, cfg: Config | None = None, engine: str | None = None, spool=None):
        """``spool``: where the update log goes every 256 updates instead of growing in memory
        (:class:`~roughsense.core.runlog.UpdateLog`; e.g. :class:`roughsense.io.logspool.LogSpool`);
        None keeps every record in :attr:`updates`."""
        self.cfg = cfg or Config()
        self.predictor = LocalPredictor(self.cfg, engine)
        self.scorer = ImuScorer(self.cfg.imu)
        self.suite = CorrectionSuite(self.cfg)
        self.rls = self.suite.paper  # the paper's RLS (alpha, beta), always run
        self.models: tuple[Model, ...] = self.suite.models
        g = self.cfg.grid
        self._costmap = CostMap.empty(GridGeometry(g.resolution, (0, 0), (0, 0), g.frame), GLOBAL_LAYERS)
        # the whole-map correction runs when the map is read (costmap), not at every update: its
        # result is superseded by the next update's until someone looks (the region near the
        # rover is corrected at every update, and re-applied over the whole-map pass)
        self._stale = False
        self._last_region: tuple | None = None
        #: block-sparse global map (None: dense): the blocks, ``_costmap`` its working tile
        self._store: BlockStore | None = None
        h = window_cells(g.window, g.resolution)
        c = self.cfg.correction
        fp = int(math.ceil(math.hypot(c.wheelbase / 2 + g.resolution, c.track / 2) / g.resolution)) + 1
        #: cells around the rover an update reads or writes (window + footprint, logged region)
        self._reach = max(h + 1 + fp, self.cfg.estimator.log_radius) + 1
        # seconds numba spent compiling inside each timed block (0 once the kernels are cached:
        # `roughsense warmup`), so that a timing table says when compile time is in it
        from roughsense.core.kernels.compile import compile_log

        self._compile_log = compile_log()
        self.compile_s = dict.fromkeys(BLOCKS, 0.0)
        self.updates = UpdateLog(self._frames, BLOCKS, spool)
        self.trajectory = Track()
        self.problems: list[str] = []
        self.speed = 0.0
        self.pose: Pose | None = None
        self._cell: tuple[int, int] | None = None
        self._buf_v: list[np.ndarray] = []
        self._buf_s: list[np.ndarray] = []
        self._last_imu_t = -math.inf
        self._pending_prediction = False
        #: the latest map not binned yet: ingested at the next update, so that a map replaced by a
        #: newer one before any update used it is never binned (the results are those of binning
        #: every map: a cell's fit depends only on its points, see core/predictor.py)
        self._next_map: CloudMap | None = None
        self.maps_skipped = 0  #: maps replaced before an update used them (never binned)
        self.heading = 0.0
        self.counts = {"imu": 0, "pose": 0, "speed": 0, "cloud": 0, "imu_dropped": 0}
        #: no LiDAR: update on cell changes without a map (V_imu observed along the path, no V_pc)
        self.observe_only = False

    # -- feeding ---------------------------------------------------------------------------
    def feed(self, rec) -> UpdateRecord | None:
        """Consume one record; returns the update it triggered, if any."""
        if isinstance(rec, ImuBatch):
            self._imu(rec.t, rec.acc)
        elif isinstance(rec, ImuSample):
            self._imu(np.array([rec.t]), np.array([[rec.ax, rec.ay, rec.az]]))
        elif isinstance(rec, Pose):
            return self._pose(rec)
        elif isinstance(rec, Speed):
            self.counts["speed"] += 1
            if math.isfinite(rec.v):
                self.speed = abs(float(rec.v))
        elif isinstance(rec, CloudMap):
            self.counts["cloud"] += 1
            if self._next_map is not None:
                self.maps_skipped += 1
            self._next_map = rec
            self._pending_prediction = True
            if self.pose is not None and not self.updates:
                return self._update(self.pose, first=True)
        return None

    def feed_all(self, records) -> list[UpdateRecord]:
        out = []
        for r in records:
            u = self.feed(r)
            if u is not None:
                out.append(u)
        return out

    def _imu(self, t: np.ndarray, acc: np.ndarray) -> None:
        keep = t > self._last_imu_t
        if not keep.all():
            self.counts["imu_dropped"] += int((~keep).sum())
            self._problem(
                f"{int((~keep).sum())} IMU sample(s) at or before t = {self._last_imu_t:.3f} s dropped "
                "(out of order or duplicated)"
            )
            t, acc = t[keep], acc[keep]
            if t.size == 0:
                return
        fin = np.isfinite(acc).all(axis=1)
        if not fin.all():
            self.counts["imu_dropped"] += int((~fin).sum())
            self._problem(f"{int((~fin).sum())} IMU sample(s) with NaN/inf acceleration dropped")
            t, acc = t[fin], acc[fin]
            if t.size == 0:
                return
        self.counts["imu"] += int(t.size)
        self._last_imu_t = float(t[-1])
        s = self.scorer.push(t, acc, self.speed)
        if self._cell is not None:
            self._buf_v.append(s.v_imu_raw)
            self._buf_s.append(s.speed)

    def _problem(self, msg: str) -> None:
        if len(self.problems) < 1000:
            self.problems.append(msg)

    def _pose(self, pose: Pose) -> UpdateRecord | None:
        self.counts["pose"] += 1
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.z)):
            self._problem(f"pose at t = {pose.t:.3f} s is not finite: ignored")
            return None
        self.pose = pose
        self.trajectory.append((pose.t, pose.x, pose.y, pose.z))
        res = self.cfg.grid.resolution
        kx, ky = (int(a[0]) for a in cell_keys(np.array([pose.x]), np.array([pose.y]), res))
        if self._cell is None:
            if self.predictor.cloud is None and self._next_map is None and not self.observe_only:
                return None
            return self._update(pose, first=True)
        if (kx, ky) == self._cell:
            return None
        h = self.cfg.estimator.hysteresis
        inside = min(pose.x - kx * res, (kx + 1) * res - pose.x, pose.y - ky * res, (ky + 1) * res - pose.y)
        if inside < h:
            return None
        return self._update(pose)

    # -- one update ------------------------------------------------------------------------
    def _update(self, pose: Pose, first: bool = False) -> UpdateRecord:
        cfg = self.cfg
        res = cfg.grid.resolution
        tm: dict[str, float] = {}
        kx, ky = (int(a[0]) for a in cell_keys(np.array([pose.x]), np.array([pose.y]), res))
        left = None if first else self._cell
        cm = self._costmap = self._working(kx, ky)
        self.ingest_map()
        clog, comp = self._compile_log, self.compile_s
        # 1. observation of the cell just left
        snap = clog.snapshot()
        t0 = time.perf_counter()
        obs = None
        if left is not None and self._buf_v:
            v = np.concatenate(self._buf_v)
            s = np.concatenate(self._buf_s)
            obs = observe_cell(v, s, cfg.imu, cfg.estimator.min_samples, cfg.estimator.min_speed)
        tm["observation"] = (time.perf_counter() - t0) * 1e6
        comp["observation"] += clog.since(snap)[0]
        v_pc_left = v_corr_prior = float("nan")
        if left is not None:
            lm = self._cell_map(left)
            v_pc_left = lm.value_at("v_pc", (left[0] + 0.5) * res, (left[1] + 0.5) * res)
            # the cell left was in the last corrected region (unknown cells have no correction)
            if math.isfinite(v_pc_left):
                v_corr_prior = lm.value_at("v_corrected", (left[0] + 0.5) * res, (left[1] + 0.5) * res)
        # 2. correction: the self-check scores the earlier predictions of the cell left, then
        #    every model learns from its observation (features as predicted before it)
        snap = clog.snapshot()
        t0 = time.perf_counter()
        reason = "none"
        if obs is not None:
            self.suite.score(left[0], left[1], obs.value)
            f = _cell_features(self._cell_map(left), left, self.speed)
            step = self.suite.observe(f, ((left[0] + 0.5) * res, (left[1] + 0.5) * res), obs.value)
            reason = step.reason
        tm["correction"] = (time.perf_counter() - t0) * 1e6
        comp["correction"] += clog.since(snap)[0]
        # 3. prediction around the new pose
        snap = clog.snapshot()
        t0 = time.perf_counter()
        local = self.predictor.predict(pose.x, pose.y, pose.z)
        tm["prediction"] = (time.perf_counter() - t0) * 1e6
        comp["prediction"] += clog.since(snap)[0]
        # 4. map update: merge the window (and its footprint values), record the observation
        snap = clog.snapshot()
        t0 = time.perf_counter()
        if local is not None:
            lay = local.layers()
            lm = CostMap(
                local.geometry,
                {
                    k: lay[k]
                    for k in ("v_pc", "v_pc_raw", "n_points", "z", "slope_deg", "inlier_ratio", "filled")
                },
            )
            cm = cm.merge(lm, margin_cells=4 * int(round(cfg.grid.window / res)))
            if self.suite.fp is not None or "fp_mean" in cfg.correction.regressors:
                self._footprint(cm, local.geometry)
        if obs is not None:  # alpha, beta: the parameters right after this cell's observation
            vals = {
                "v_imu": obs.value,
                "v_imu_raw": obs.value_raw,
                "observed": 1.0,
                "n_samples": float(obs.n_samples),
                "alpha": self.rls.alpha,
                "beta": self.rls.beta,
            }
            if self._store is not None and not _holds(cm.geometry, left):
                one = _set_cell(self._store.read(_one_cell(cm.geometry, left)), left, vals)
                self._store.write(one)  # a cell left outside the tile (a pose jump)
            else:
                cm = _set_cell(cm, left, vals)
        self._costmap = cm
        tm["map_update"] = (time.perf_counter() - t0) * 1e6
        comp["map_update"] += clog.since(snap)[0]
        # the correction of the region near the rover (timed with the correction block); the
        # whole map follows when it is read (costmap)
        snap = clog.snapshot()
        t0 = time.perf_counter()
        self._stale = True
        region = self._region(kx, ky)
        tm["correction"] += (time.perf_counter() - t0) * 1e6
        comp["correction"] += clog.since(snap)[0]
        rec = self._record(pose, kx, ky, left, v_pc_left, v_corr_prior, obs, reason, tm, region)
        self._cell = (kx, ky)
        self._buf_v, self._buf_s = [], []
        self.updates.append(rec)
        return rec

    @property
    def costmap(self) -> CostMap | BlockCostMap:
        """The global cost map (a :class:`~roughsense.core.blocks.BlockCostMap` when the drive's
        rectangle is too large for one grid: :attr:`sparse`), its correction up to date: the published model of the far band on
        every known cell, then the last update's region near the rover (what it was corrected
        with). The whole-map pass (one compiled loop, ~0.25 ms on 160,000 cells) runs here, once
        per change, instead of at every update."""
        if self._store is not None:
            return self._sparse_costmap()
        if self._stale:
            self._stale = False
            cm = self._costmap
            self.suite.correct_map(cm.layers)
            if self._last_region is not None:
                self.suite.reapply_region(cm.layers, *self._last_region)
        return self._costmap

    @property
    def sparse(self) -> bool:
        """Whether the global map is block-sparse (then :attr:`costmap` is a BlockCostMap)."""
        return self._store is not None

    def _sparse_costmap(self) -> BlockCostMap:
        """The block-sparse map: the tile stored, the whole-map correction applied block by block
        (the same elementwise pass as on a dense map), the last region re-applied on the tile."""
        store = self._store
        assert store is not None
        tile = self._costmap
        store.write(tile)
        if self._stale:
            self._stale = False
            for blk in store.blocks.values():
                self.suite.correct_map(blk)
            tile = store.read(tile.geometry)
            if self._last_region is not None:
                self.suite.reapply_region(tile.layers, *self._last_region)
            store.write(tile)
            self._costmap = tile
        return store.to_block_costmap()

    def _working(self, kx: int, ky: int) -> CostMap:
        """The map the update at cell ``(kx, ky)`` works on: the dense map while it stays within
        :data:`MAX_DENSE_MAP_CELLS`, else the block-sparse store's tile around the rover."""
        cm = self._costmap
        r = self._reach
        if self._store is None:
            g = cm.geometry
            need = GridGeometry.from_keys(kx - r, ky - r, kx + r, ky + r, g.resolution, g.frame)
            if not g.size or g.contains_grid(need):
                return cm
            m = 4 * int(round(self.cfg.grid.window / g.resolution))  # the growth margin of merge
            u = g.union(need)
            if (u.nx + 2 * m) * (u.ny + 2 * m) <= MAX_DENSE_MAP_CELLS:
                return cm
            self._store = BlockStore.from_costmap(cm, block_edge_for(r))
            cm = CostMap(GridGeometry(g.resolution, (0, 0), (0, 0), g.frame), {})
        tile = self._store.tile_around(kx, ky, r)
        if tile == cm.geometry:
            return cm
        self._store.write(cm)
        return self._store.read(tile)

    def _cell_map(self, key) -> CostMap:
        """A map holding cell ``key``: the working map, or (block-sparse, a cell outside the
        tile) a one-cell copy from the store."""
        cm = self._costmap
        if self._store is None or _holds(cm.geometry, key):
            return cm
        return self._store.read(_one_cell(cm.geometry, key))

    @costmap.setter
    def costmap(self, cm: CostMap) -> None:
        self._costmap = cm
        self._stale = False

    def ingest_map(self) -> None:
        """Bin the latest map fed, if not done yet (each update calls it first)."""
        rec, self._next_map = self._next_map, None
        if rec is not None:
            self.predictor.set_map(rec.points)

    def _footprint(self, cm: CostMap, window: GridGeometry) -> None:
        """Footprint V_pc (mean, max under the wheels at the current heading) of the window's cells."""
        c = self.cfg.correction
        g = cm.geometry
        head = heading_of(self.trajectory)
        self.heading = self.heading if head is None else head
        off = footprint_offsets(self.heading, c.wheelbase, c.track, g.resolution)
        r0 = max(window.index0[1] - g.index0[1] - 1, 0)
        c0 = max(window.index0[0] - g.index0[0] - 1, 0)
        rows = slice(r0, min(r0 + window.ny + 2, g.ny))
        cols = slice(c0, min(c0 + window.nx + 2, g.nx))
        mean, mx = footprint_layers(cm.layers["v_pc"], off, rows, cols)
        cm.layers["fp_mean"][rows, cols] = mean
        cm.layers["fp_max"][rows, cols] = mx

    def _region(self, kx: int, ky: int):
        """Every model, the self-checked choice, v_std and model code for the known cells within
        ``log_radius`` of the rover's cell; returns what the update record logs."""
        r = self.cfg.estimator.log_radius
        cm = self._costmap
        g = cm.geometry
        res = g.resolution
        rows = slice(max(ky - r - g.index0[1], 0), max(min(ky + r + 1 - g.index0[1], g.ny), 0))
        cols = slice(max(kx - r - g.index0[0], 0), max(min(kx + r + 1 - g.index0[0], g.nx), 0))
        known = np.isfinite(cm.layers["v_pc"][rows, cols])
        rr, cc = np.nonzero(known)
        rr = rr + rows.start
        cc = cc + cols.start
        pkx = (cc + g.index0[0]).astype(np.int64)
        pky = (rr + g.index0[1]).astype(np.int64)
        xy = np.c_[(pkx + 0.5) * res, (pky + 0.5) * res]
        p = self.pose
        dist = np.hypot(xy[:, 0] - p.x, xy[:, 1] - p.y)
        P, pub, std, hw95, code = self.suite.correct_region(
            cm.layers, rr, cc, xy, dist, cell_keys64(pkx, pky), self.speed
        )
        self._last_region = (rr, cc, pub, std, hw95, code)
        return pkx, pky, cm.layers["v_pc"][rr, cc].copy(), P, pub, std, hw95, code

    def _record(self, pose, kx, ky, left, v_pc_left, v_corr_prior, obs, reason, tm, region) -> UpdateRecord:
        P = self.rls.P
        pkx, pky, vp, models, pub, std, hw95, code = region
        return UpdateRecord(
            index=len(self.updates),
            t=pose.t,
            x=pose.x,
            y=pose.y,
            z=pose.z,
            kx=kx,
            ky=ky,
            left_kx=None if left is None else left[0],
            left_ky=None if left is None else left[1],
            v_pc=v_pc_left,
            v_corrected_prior=v_corr_prior,
            v_imu=float("nan") if obs is None else obs.value,
            v_imu_raw=float("nan") if obs is None else obs.value_raw,
            n_samples=0 if obs is None else obs.n_samples,
            rls_reason=reason,
            alpha=self.rls.alpha,
            beta=self.rls.beta,
            p00=float(P[0, 0]),
            p01=float(P[0, 1]),
            p11=float(P[1, 1]),
            timing_us=tm,
            pred_kx=pkx,
            pred_ky=pky,
            pred_v_pc=vp,
            pred_v_corrected=pub.astype(np.float32),
            pred_v_std=std.astype(np.float32),
            pred_v_hw95=hw95.astype(np.float32),
            pred_model=code.astype(np.int8),
            pred_models=models.astype(np.float32),
        )

    # -- tables ----------------------------------------------------------------------------
    def update_table(self):
        """One row per update (all of them: read back from the spool if the log has one)."""
        if self.updates.spool is not None and self.updates:
            self.updates.flush()
            return self.updates.spool.table("updates")
        return self._update_frame(list(self.updates))

    def prediction_table(self):
        """One row per (update, cell around the rover): the predictions made at that update."""
        if self.updates.spool is not None and self.updates:
            self.updates.flush()
            return self.updates.spool.table("predictions")
        return self._prediction_frame(list(self.updates))

    def _frames(self, records: list):
        """The (updates, predictions) tables of ``records`` (what the spool receives)."""
        u = self._update_frame(records)
        # the whole log's first update never has a cell left: its columns are float (NaN), and
        # so they are in every part of it
        u["left_kx"] = u["left_kx"].astype(np.float64)
        u["left_ky"] = u["left_ky"].astype(np.float64)
        return u, self._prediction_frame(records)

    @staticmethod
    def _update_frame(records: list):
        import pandas as pd

        return pd.DataFrame([u.row() for u in records])

    def _prediction_frame(self, records: list):
        import pandas as pd

        names = [f"v_{m.key}" for m in self.models if m is not Model.PC]
        if not records:
            return pd.DataFrame(
                columns=["update", "t", "kx", "ky", "v_pc", "v_corrected", "v_std", "v_hw95", "model", *names]
            )
        n = [u.pred_kx.size for u in records]
        allm = np.concatenate([u.pred_models.reshape(len(self.models), -1) for u in records], axis=1)
        extra = {f"v_{m.key}": allm[i] for i, m in enumerate(self.models) if m is not Model.PC}
        return pd.DataFrame(
            {
                "update": np.repeat([u.index for u in records], n),
                "t": np.repeat([u.t for u in records], n),
                "kx": np.concatenate([u.pred_kx for u in records]),
                "ky": np.concatenate([u.pred_ky for u in records]),
                "v_pc": np.concatenate([u.pred_v_pc for u in records]),
                "v_corrected": np.concatenate([u.pred_v_corrected for u in records]),
                "v_std": np.concatenate([u.pred_v_std for u in records]),
                "v_hw95": np.concatenate([u.pred_v_hw95 for u in records]),
                "model": np.concatenate([u.pred_model for u in records]),
                **extra,
            }
        )

    def trajectory_table(self):
        import pandas as pd

        return pd.DataFrame(self.trajectory.array(), columns=["t", "x", "y", "z"])

    def timing_table(self):
        """Per-block time per update [us]: mean, std, median, p95 (like the paper's Table I), and
        ``compile_s``: the seconds numba spent compiling inside that block over the run (0 when the
        kernels came from the cache; otherwise the block's times include it)."""
        import pandas as pd

        rows = []
        has_left, times = self.updates.timing()
        times = times[has_left]
        for i, b in enumerate(BLOCKS):
            v = times[:, i]
            v = v[np.isfinite(v)]
            rows.append(
                {
                    "block": b,
                    "n": int(v.size),
                    "mean_us": float(v.mean()) if v.size else np.nan,
                    "std_us": float(v.std()) if v.size else np.nan,
                    "median_us": float(np.median(v)) if v.size else np.nan,
                    "p95_us": float(np.percentile(v, 95)) if v.size else np.nan,
                    "compile_s": float(self.compile_s[b]),
                }
            )
        tot = sum(r["mean_us"] for r in rows if np.isfinite(r["mean_us"]))
        rows.append(
            {
                "block": "total",
                "n": int(has_left.sum()),
                "mean_us": tot,
                "std_us": np.nan,
                "median_us": np.nan,
                "p95_us": np.nan,
                "compile_s": float(sum(self.compile_s.values())),
            }
        )
        return pd.DataFrame(rows)


def _cell_features(cm: CostMap, key, speed: float) -> np.ndarray:
    """The correction models' features (v_pc, fp_mean, fp_max, slope, speed) of one cell as the
    map holds them now (before its observation changes anything); NaN v_pc if unknown."""
    g = cm.geometry
    r, c = key[1] - g.index0[1], key[0] - g.index0[0]
    if not (0 <= r < g.ny and 0 <= c < g.nx):
        return np.array([np.nan, np.nan, np.nan, 0.0, speed])
    return CorrectionSuite.features(cm.layers, np.array([r]), np.array([c]), speed)[0]


def _holds(g: GridGeometry, key) -> bool:
    return 0 <= key[0] - g.index0[0] < g.nx and 0 <= key[1] - g.index0[1] < g.ny


def _one_cell(g: GridGeometry, key) -> GridGeometry:
    return GridGeometry(g.resolution, (int(key[0]), int(key[1])), (1, 1), g.frame)


def _set_cell(cm: CostMap, key, values: dict) -> CostMap:
    g = cm.geometry
    r, c = key[1] - g.index0[1], key[0] - g.index0[0]
    if not (0 <= r < g.ny and 0 <= c < g.nx):
        cm = cm.expanded(g.union(GridGeometry(g.resolution, key, (1, 1), g.frame)))
        g = cm.geometry
        r, c = key[1] - g.index0[1], key[0] - g.index0[0]
    for k, v in values.items():
        cm.layers[k][r, c] = v
    return cm
