"""Every correction model side by side, the self-check that chooses among them, and the map they write.

One :class:`CorrectionSuite` lives in the estimator. Per update (the paper's order):

1. :meth:`score` — the observation of the cell just left scores every earlier prediction made
   for that cell, by every model, in the distance band it was made in (the self-check);
2. :meth:`observe` — the observation updates every model (the paper's RLS, the footprint line,
   the regression; kriging keeps the observation for its residuals);
3. :meth:`correct_map` — the whole map gets the model the self-check publishes for the farthest
   band (a few array operations: cheap on a 160,000-cell map); the paper's line goes to
   ``v_paper``;
4. :meth:`correct_region` — the cells within ``estimator.log_radius`` of the rover get every
   model's prediction (kriging included: it is applied only where observed ground is near), the
   per-band choice, its predictive standard deviation ``v_std`` and the code of the model used
   (``model`` layer); these predictions are kept for step 1 of later updates and logged.

Features of a cell: ``v_pc``, ``fp_mean`` / ``fp_max`` (the footprint, :mod:`.footprint`; V_pc
where the footprint is unknown), ``slope`` (slope_deg / 45) and ``speed`` [m/s].
"""

from __future__ import annotations

import math

import numpy as np

from roughsense.config import Config
from roughsense.core.models import Model
from roughsense.core.models import mapkernel as mk
from roughsense.core.models.kriging import (
    LatticeCovariance,
    Variogram,
    default_variogram,
    fit_variogram,
    krige,
)
from roughsense.core.models.rlsn import RlsN
from roughsense.core.models.selfcheck import SelfCheck
from roughsense.core.rls import Rls

FEATURES = ("v_pc", "fp_mean", "fp_max", "slope", "speed")
#: extra layers the suite keeps in the global cost map
SUITE_LAYERS = ("v_paper", "v_std", "v_hw95", "model", "fp_mean", "fp_max", "kr_paper", "kr_full")
_HISTORY = 96  # updates whose predictions are kept for the self-check
_MAX_OBS = 200  # observations (the most recent) used to fit a variogram
#: the std of a score uniform on [0, 1]: V_pc's own predictive std at a prediction p is the RMS
#: error of p for such a score, sqrt(SIGMA_PRIOR² + (p - 1/2)²) (nothing is known yet of where
#: V_imu falls; the calibration's quantiles rescale it once observations scored a band)
SIGMA_PRIOR = 1.0 / math.sqrt(12.0)
_NO_WINDOW = np.iinfo(np.int64).min // 4  # window origin of an empty history row: no cell inside


class CorrectionSuite:
    def __init__(self, cfg: Config):
        self.cfg = cfg
        cc = self.cc = cfg.correction
        self.res = float(cfg.grid.resolution)
        self.paper = Rls(cfg.rls)
        models = [Model.PC, Model.PAPER]
        kw = {"forgetting": cc.forgetting, "robust": cc.robust, "huber": cc.huber}
        self.fp = RlsN(1, cfg.rls, cc.coef_bounds, **kw) if cc.footprint else None
        if self.fp is not None:
            models.append(Model.FOOTPRINT)
        regs = [r for r in cc.regressors if cc.footprint or not r.startswith("fp_")] or ["v_pc"]
        self.reg_cols = [FEATURES.index(r) for r in regs]
        self.reg = RlsN(len(regs), cfg.rls, cc.coef_bounds, **kw) if cc.regression else None
        if self.reg is not None:
            models.append(Model.REGRESSION)
        if cc.kriging:
            models.append(Model.KRIGING)
            if self.reg is not None or self.fp is not None:
                models.append(Model.FULL)
        self.models = tuple(models)
        self.index = {m: i for i, m in enumerate(self.models)}
        self._codes = np.asarray(self.models, np.float32)
        self.board = SelfCheck(
            len(models),
            cc.band_edges,
            cc.discount,
            cc.min_scored,
            cc.blend,
            cc.blend_rate,
            margin=cc.margin,
            significance=cc.significance,
            early_z=cc.early_z,
            early_min=cc.early_min,
            prior_pc=cc.prior_pc,
            share=cc.share,
            interval_rate=cc.interval_rate,
        )
        # the observations (cell centre, features at prediction time, V_imu) in buffers that grow
        # by doubling; _oxy / _of / _oy are views of the filled part
        self._obuf = np.zeros((64, 3 + len(FEATURES)))
        self._n_obs = 0
        self._set_views()
        self.variogram: Variogram | None = None
        self._lattice: LatticeCovariance | None = None
        # predictions kept for the self-check: a ring of the last _HISTORY updates, one row per
        # update (keys -1 = empty), so that scoring a cell is one vectorised comparison
        self._W = 2 * int(cfg.estimator.log_radius) + 1
        cap = self._W**2
        # per update: the window's lowest cell (x0, y0) and, per window position, the column of
        # that cell's predictions (-1: none), so that a cell's kept predictions are found by
        # arithmetic, not by a search
        self._h0 = np.full((_HISTORY, 2), _NO_WINDOW, np.int64)
        self._hcol = np.full((_HISTORY, cap), -1, np.int32)
        self._hd = np.zeros((_HISTORY, cap), np.float32)
        # the published value and its two half-widths (68 %, 95 %), for the intervals' adaptation
        self._hpub = np.zeros((_HISTORY, 3, cap), np.float32)
        self._hP = np.zeros((_HISTORY, len(models), cap), np.float32)
        self._hS = np.ones((_HISTORY, len(models), cap), np.float32)
        self._hslot = 0
        self._last_kr: dict[Model, np.ndarray] = {}

    # ------------------------------------------------------------------ features
    @staticmethod
    def features(layers: dict, rows, cols, speed: float) -> np.ndarray:
        """(n, 5) features of the cells ``layers[...][rows, cols]`` (index arrays)."""
        v = layers["v_pc"][rows, cols].astype(float)
        fm = layers["fp_mean"][rows, cols].astype(float)
        fx = layers["fp_max"][rows, cols].astype(float)
        fm = np.where(np.isfinite(fm), fm, v)
        fx = np.where(np.isfinite(fx), fx, v)
        sl = layers["slope_deg"][rows, cols].astype(float) / 45.0
        sl = np.where(np.isfinite(sl), sl, 0.0)
        out = np.empty((v.size, len(FEATURES)))
        out[:, 0], out[:, 1], out[:, 2], out[:, 3], out[:, 4] = v, fm, fx, sl, float(speed)
        return out

    # ------------------------------------------------------------------ models
    def _base_full(self):
        return (self.reg, self.reg_cols) if self.reg is not None else (self.fp, [1])

    def predict(self, F: np.ndarray, xy: np.ndarray, want_var: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """Every model's prediction (M, n), clipped to [0, 1], and its own predictive std (M, n)."""
        n = F.shape[0]
        M = len(self.models)
        P = np.empty((M, n))
        S = np.ones((M, n))
        v = F[:, 0]
        a, b = self.paper.alpha, self.paper.beta
        Pp = self.paper.P
        paper_pvar = self.paper.residual_var * ((Pp[0, 0] * v + 2.0 * Pp[0, 1]) * v + Pp[1, 1])
        paper = np.clip(a * v + b, 0.0, 1.0)
        s2p = self.paper.residual_var
        cache: dict = {}

        def lin(rls, cols):  # clipped prediction and quadratic form of an RLS model, once per update
            if id(rls) not in cache:
                X = F[:, cols]
                cache[id(rls)] = (np.clip(rls.predict(X), 0.0, 1.0), rls.quad(X))
            return cache[id(rls)]

        for i, m in enumerate(self.models):
            if m is Model.PC:
                P[i] = v
                S[i] = np.sqrt(SIGMA_PRIOR**2 + (v - 0.5) ** 2)
            elif m is Model.PAPER:
                P[i] = paper
                S[i] = np.sqrt(s2p + paper_pvar)
            elif m is Model.FOOTPRINT:
                P[i], q = lin(self.fp, [1])
                S[i] = np.sqrt(self.fp.variance(None, q))
            elif m is Model.REGRESSION:
                P[i], q = lin(self.reg, self.reg_cols)
                S[i] = np.sqrt(self.reg.variance(None, q))
        kr = [m for m in (Model.KRIGING, Model.FULL) if m in self.index]
        if kr:
            bases = {}
            for m in kr:
                if m is Model.KRIGING:
                    bases[m] = (paper, paper_pvar)
                else:
                    rls, cols = self._base_full()
                    pred, q = lin(rls, cols)
                    bases[m] = (pred, rls.param_variance(None, q))
            means, var, vg = self._krige(kr, xy, want_var)
            for j, m in enumerate(kr):
                i = self.index[m]
                base, base_var = bases[m]
                P[i] = np.clip(base + means[:, j], 0.0, 1.0)
                S[i] = np.sqrt(base_var + var + vg.nugget)
                self._last_kr[m] = means[:, j]
        return P, np.maximum(S, 1e-6)

    def _residuals(self, m: Model, idx) -> np.ndarray:
        F = self._of[idx]
        if m is Model.KRIGING:
            base = np.clip(self.paper.alpha * F[:, 0] + self.paper.beta, 0.0, 1.0)
        else:
            rls, cols = self._base_full()
            base = np.clip(rls.predict(F[:, cols]), 0.0, 1.0)
        return self._oy[idx] - base

    def _krige(self, models: list, xy: np.ndarray, want_var: bool):
        """Kriged residuals of ``models`` (one shared variogram and factorisation) at ``xy``."""
        n_obs = self._oy.size
        T = xy.shape[0]
        vg = self.variogram or default_variogram(self._oy[-50:], self.cc.length_scale0)
        zero = np.zeros((T, len(models)))
        if n_obs == 0 or T == 0:
            return zero, np.full(T, vg.sill), vg
        c = xy.mean(axis=0)
        d = np.hypot(self._oxy[:, 0] - c[0], self._oxy[:, 1] - c[1])
        reach = float(np.max(np.hypot(xy[:, 0] - c[0], xy[:, 1] - c[1]))) + 3.0 * vg.length
        near = np.nonzero(d <= reach)[0]
        if near.size == 0:
            return zero, np.full(T, vg.sill), vg
        if near.size > self.cc.kriging_points:
            near = near[np.argsort(d[near], kind="stable")[: self.cc.kriging_points]]
        R = np.stack([self._residuals(m, near) for m in models], axis=1)
        if self._lattice is None or self._lattice.vg is not vg:
            self._lattice = LatticeCovariance(vg, self.res)
        ij = np.rint(xy / self.res - 0.5).astype(np.int64)  # targets and observations are cell centres
        oij = np.rint(self._oxy[near] / self.res - 0.5).astype(np.int64)
        mean, var = krige(ij, oij, R, vg, want_var, cov=self._lattice)
        return mean, var, vg

    # ------------------------------------------------------------------ per update
    def score(self, kx: int, ky: int, v_imu: float) -> int:
        """The self-check: score every kept prediction of cell (kx, ky) against its observation."""
        if not math.isfinite(v_imu):
            return 0
        W = self._W
        dx = kx - self._h0[:, 0]
        dy = ky - self._h0[:, 1]
        inside = (dx >= 0) & (dx < W) & (dy >= 0) & (dy < W)
        r = np.nonzero(inside)[0]
        c = self._hcol[r, dy[r] * W + dx[r]]
        r, c = r[c >= 0], c[c >= 0]
        if r.size == 0:
            return 0
        P = self._hP[r, :, c].astype(float)  # (k, M)
        e = np.abs(P - v_imu)
        z2 = (e / self._hS[r, :, c]) ** 2
        bands = self.board.band(self._hd[r, c])
        self.board.score(bands, e, z2)
        pub = self._hpub[r, :, c].astype(float)  # (k, 3): published, v_std, v_hw95
        e_pub = np.abs(pub[:, 0] - v_imu)
        self.board.adapt_intervals(bands, e_pub > pub[:, 1], e_pub > pub[:, 2])
        return int(r.size)

    def observe(self, f: np.ndarray, xy: tuple[float, float], v_imu: float):
        """Update every model with one observed cell (features ``f`` (5,) at prediction time)."""
        step = self.paper.update(float(f[0]), float(v_imu))
        if not (math.isfinite(v_imu) and np.all(np.isfinite(f))):
            return step
        if self.fp is not None:
            self.fp.update(f[[1]], v_imu)
        if self.reg is not None:
            self.reg.update(f[self.reg_cols], v_imu)
        n = self._n_obs
        if n == self._obuf.shape[0]:
            self._obuf = np.concatenate([self._obuf, np.zeros_like(self._obuf)])
        self._obuf[n, :2] = xy
        self._obuf[n, 2 : 2 + len(FEATURES)] = f
        self._obuf[n, -1] = v_imu
        n = self._n_obs = n + 1
        self._set_views()
        if self.cc.kriging and (n % self.cc.kriging_refit == 0 or n in (10, 20)):
            idx = np.arange(max(0, n - _MAX_OBS), n)
            m = Model.FULL if Model.FULL in self.index else Model.KRIGING
            self.variogram = fit_variogram(
                self._oxy[idx],
                self._residuals(m, idx),
                self.cc.kriging_max_lag,
                self.res,
                self.cc.length_scale0,
            )
        return step

    def _set_views(self) -> None:
        n, k = self._n_obs, len(FEATURES)
        self._oxy = self._obuf[:n, :2]
        self._of = self._obuf[:n, 2 : 2 + k]
        self._oy = self._obuf[:n, -1]

    def published_model(self, band: int) -> int:
        """Index (into ``models``) of the model the self-check publishes for a band."""
        if self.cc.model != "roughsense":
            return self.index.get(Model[self.cc.model.upper()], 0)
        if not self.cc.selfcheck:  # the richest model, published without the self-check
            return len(self.models) - 1
        return int(np.argmax(self.board.weights()[band]))

    def correct_map(self, layers: dict) -> None:
        """Whole map: the paper's line to ``v_paper``; the far band's model to ``v_corrected``,
        its empirical RMSE to ``v_std``, its code to ``model`` (the region is refined after), in
        one compiled pass (:mod:`.mapkernel`)."""
        far = self.board.nb - 1
        i = self.published_model(far)
        m = self.models[i]
        kind, coef, use, kr = mk.PAPER, (0.0, 0.0, 0.0, 0.0), 0, None
        if m is Model.PC:
            kind = mk.PC
        elif m is Model.KRIGING:
            kr = "kr_paper"
        elif m is not Model.PAPER:
            if m is Model.FOOTPRINT or (m is Model.FULL and self.reg is None):
                th, cols = self.fp.theta, ["fp_mean"]
            else:
                th, cols = self.reg.theta, [FEATURES[c] for c in self.reg_cols]
            w = dict(zip(cols, th[:-1], strict=True))  # slope / speed: refined in the region only
            bits = {"v_pc": mk.USE_V, "fp_mean": mk.USE_M, "fp_max": mk.USE_X}
            use = sum(bits[c] for c in w if c in bits)
            coef = (
                float(th[-1]),
                float(w.get("v_pc", 0.0)),
                float(w.get("fp_mean", 0.0)),
                float(w.get("fp_max", 0.0)),
            )
            kind = mk.LINEAR
            if m is Model.FULL:
                kr = "kr_full"
        # the whole map's interval: the far band's empirical RMSE, and for the 95 % half-width the
        # same times the ratio of that band's calibrated 95 % and 68 % factors (the tail's shape)
        rmse = float(self.board.rmse()[far, i])
        ratio = math.sqrt(float(self.board.calibration95()[far, i] / self.board.calibration()[far, i]))
        mk.correct_map_layers(
            layers,
            self.paper.alpha,
            self.paper.beta,
            kind,
            coef,
            use,
            kr,
            std=rmse,
            code=float(int(m)),
            hw95=rmse * ratio,
        )

    def correct_region(
        self,
        layers: dict,
        rr: np.ndarray,
        cc: np.ndarray,
        xy: np.ndarray,
        dist: np.ndarray,
        keys: np.ndarray,
        speed: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The known cells ``(rr, cc)`` near the rover (centres ``xy``, distance ``dist`` [m]):
        every model, the published mix, ``v_std``, ``v_hw95`` and ``model``; returns (P (M, n),
        published, v_std, v_hw95, model code) and keeps the predictions for the self-check."""
        self._last_kr = {}
        F = self.features(layers, rr, cc, speed)
        P, S = self.predict(F, xy)
        bands = self.board.band(dist)
        if self.cc.model == "roughsense" and self.cc.selfcheck:
            Wb = self.board.weights()  # (bands, M)
        else:
            Wb = np.zeros((self.board.nb, len(self.models)))
            Wb[:, self.published_model(0)] = 1.0
        # ± v_std is calibrated as a 68 % interval and is not capped at 0.5 (the largest std of a
        # quantity in [0, 1]): where the errors are bimodal that half-width can exceed 0.5
        pub, std, hw95, code = mk.blend_region(
            P,
            S,
            bands,
            Wb,
            self.board.calibration(),
            self.board.calibration95(),
            self._codes,
            rr,
            cc,
            layers["v_corrected"],
            layers["v_std"],
            layers["v_hw95"],
            layers["model"],
        )
        for m, name in ((Model.KRIGING, "kr_paper"), (Model.FULL, "kr_full")):
            if m in self._last_kr:
                layers[name][rr, cc] = self._last_kr[m]
        slot = self._hslot % _HISTORY
        self._hslot += 1
        n = keys.size
        kx, ky = keys >> 32, (keys & 0xFFFFFFFF).astype(np.uint32).astype(np.int32).astype(np.int64)
        self._hcol[slot].fill(-1)
        if n:
            x0, y0 = int(kx.min()), int(ky.min())
            self._h0[slot] = (x0, y0)
            self._hcol[slot, (ky - y0) * self._W + (kx - x0)] = np.arange(n, dtype=np.int32)
        else:
            self._h0[slot] = _NO_WINDOW
        self._hd[slot, :n] = dist
        self._hpub[slot, 0, :n] = pub
        self._hpub[slot, 1, :n] = std
        self._hpub[slot, 2, :n] = hw95
        self._hP[slot, :, :n] = P
        self._hS[slot, :, :n] = S
        return P, pub, std, hw95, code

    @staticmethod
    def reapply_region(layers: dict, rr, cc, pub, std, hw95, code) -> None:
        """Write a region's published values back over a whole-map pass (what
        :meth:`correct_region` wrote, float32 like the layers)."""
        layers["v_corrected"][rr, cc] = pub
        layers["v_std"][rr, cc] = std
        layers["v_hw95"][rr, cc] = hw95
        layers["model"][rr, cc] = code


def _key(kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    return (np.asarray(kx, np.int64) << 32) + (np.asarray(ky, np.int64) & 0xFFFFFFFF)


def cell_keys64(kx: np.ndarray, ky: np.ndarray) -> np.ndarray:
    """One int64 per cell (kx, ky), for sorted lookups."""
    return _key(kx, ky)
