"""The self-check: each observation scores every earlier prediction made for that cell.

Predictions are grouped in distance bands (rover to cell centre when the prediction was made,
``correction.band_edges``). Per band and model the board keeps discounted sums of the absolute
error, the squared error and the squared standardised error ``(e / sigma)²``, and the discounted
number ``N`` of observations that scored the band; each observation first multiplies the sums by
``discount`` (memory ``1 / (1 - discount)`` observations), then adds the predictions it scored.

The published mix of a band is exponential weights (Hedge) with fixed share (Herbster and
Warmuth's "tracking the best expert"). Each band keeps log-weights ``L_m``, starting at the prior
(``prior_pc`` on V_pc alone, the rest shared by the other models); each observation that scores
the band moves them by its own mean errors (the predictions one observation scores are strongly
correlated, so they count as one piece of evidence):

    L_m <- log prior_m + discount * (L_m - log prior_m) - rate * (mean error_m - mean error_pc)
    w = softmax(L);  w <- (1 - share) * w + share * prior;  L = log w

A model thus takes over only as its advantage accumulates, and the mix's loss stays within
``log(1 / prior_pc) / rate`` (+ the usual Hedge term) of V_pc's — the guarantee "never much worse
than geometry alone". The share keeps every model's weight above ``share * prior``, so that when
the terrain changes and the model that led becomes worse than V_pc, V_pc is back within
``log(1 / (share * prior_pc)) / (rate * loss)`` observations instead of as many observations as
the advantage took to build (the guarantee then holds against the best *sequence* of models).
V_pc alone until a band was scored by ``min_scored`` (discounted) observations; ``blend: false``
publishes the mix's heaviest model only.
``calibration(b, m)`` turns a model's own predictive variance into one that matches its observed
errors (the ``v_std`` layer): the square of the 68.27th percentile of ``|e| / sigma`` over the last
``_Z_KEEP`` scored predictions of the band (the errors are far from Gaussian — bimodal where V_imu
saturates — so a quantile, not the mean of ``(e / sigma)²``, makes ``± v_std`` a 68 % interval).
"""

from __future__ import annotations

import numpy as np

_Z_KEEP = 500  # standardised errors kept per band for the interval calibration (15-40 observations)
_CAL_MIN_OBS = 3.0  # scoring observations before a band's intervals are calibrated
_Q68 = 68.27  # percentile of |e| / sigma that makes +- v_std a 68 % interval
_Q95 = 95.0  # percentile of |e| / sigma that makes +- v_hw95 a 95 % interval


class SelfCheck:
    def __init__(
        self,
        n_models: int,
        edges,
        discount: float,
        min_scored: float,
        blend: bool,
        rate: float,
        margin: float = 0.0,
        significance: float = 0.0,
        prior_pc: float = 0.5,
        share: float = 0.0,
        interval_rate: float = 0.0,
        early_z: float = 0.0,
        early_min: float = 5.0,
    ):
        self.edges = np.asarray(edges, float)
        self.nb = self.edges.size + 1
        self.M = int(n_models)
        self.discount = float(discount)
        self.min_scored = float(min_scored)
        self.blend = bool(blend)
        self.rate = float(rate)
        self.margin = float(margin)
        self.prior_pc = float(prior_pc)
        self.share = float(share)
        # the quantile levels of the two intervals per band (68.27 %, 95 % at the start), moved by
        # adaptive conformal inference (see adapt_intervals)
        self.interval_rate = float(interval_rate)
        self.nominal = np.array([_Q68, _Q95]) / 100.0
        self.level = np.tile(self.nominal, (self.nb, 1))
        prior = np.full(self.M, (1.0 - self.prior_pc) / max(self.M - 1, 1))
        prior[0] = self.prior_pc if self.M > 1 else 1.0
        self.prior = prior
        with np.errstate(divide="ignore"):
            self._logp = np.log(prior)
        self.L = np.tile(self._logp, (self.nb, 1))  # log-weights of the mix per band
        self.S = np.zeros((self.nb, self.M))  # |e|
        self.Q = np.zeros((self.nb, self.M))  # e²
        self.Z = np.zeros((self.nb, self.M))  # (e / sigma)²
        self.W = np.zeros(self.nb)
        # paired differences e_m - e_pc per band: discounted sums of d, d², and the number of
        # observations that scored the band (the effective sample size: the predictions one
        # observation scores are strongly correlated)
        self.D = np.zeros((self.nb, self.M))
        self.D2 = np.zeros((self.nb, self.M))
        self.N = np.zeros(self.nb)
        self.z = float(significance)
        self.early_z = float(early_z)
        self.early_min = float(early_min)
        self.n_scored = 0
        self._w: np.ndarray | None = None  # weights, cached until the next score()
        # the last _Z_KEEP standardised absolute errors |e| / sigma per band (a ring per band)
        self._zr = np.zeros((self.nb, self.M, _Z_KEEP))  # contiguous per model: fast partial sorts
        self._zn = np.zeros(self.nb, np.int64)  # how many were written per band (ever)
        self._cal: tuple[np.ndarray, np.ndarray] | None = None

    def band(self, dist: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.edges, np.asarray(dist, float), side="right")

    def score(self, bands: np.ndarray, err: np.ndarray, z2: np.ndarray) -> None:
        """Add scored predictions: ``bands`` (n,), ``err`` and ``z2`` (n, M); NaN entries of a
        model count as that model's worst error in the batch (a model that cannot predict a cell
        is not rewarded for it)."""
        self._w = None
        self._cal = None
        g = self.discount
        self.S *= g
        self.Q *= g
        self.Z *= g
        self.W *= g
        self.D *= g
        self.D2 *= g
        self.N *= g
        if bands.size == 0:
            return
        err = np.where(np.isfinite(err), err, np.nanmax(np.where(np.isfinite(err), err, 0.0)))
        z2 = np.where(np.isfinite(z2), z2, 1.0)
        B = (np.asarray(bands)[:, None] == np.arange(self.nb)[None, :]).astype(float)  # (n, bands) one-hot
        d = err - err[:, :1]
        Se = B.T @ err
        self.S += Se
        self.Q += B.T @ (err * err)
        self.Z += B.T @ z2
        self.W += B.sum(axis=0)
        self.D += B.T @ d
        self.D2 += B.T @ (d * d)
        cnt = B.sum(axis=0)
        seen = cnt > 0
        self.N += seen
        self._hedge(Se, cnt, seen)
        z = np.sqrt(z2)
        for b in np.unique(bands):
            zb = z[bands == b][-_Z_KEEP:]
            i = (self._zn[b] + np.arange(zb.shape[0])) % _Z_KEEP
            self._zr[b][:, i] = zb.T
            self._zn[b] += zb.shape[0]
        self.n_scored += int(bands.size)

    def _hedge(self, Se: np.ndarray, cnt: np.ndarray, seen: np.ndarray) -> None:
        """One observation's evidence (its mean error per band and model: ``Se`` the sums over
        its ``cnt`` predictions per band) into the log-weights of the bands it scored."""
        e = Se[seen] / cnt[seen, None]  # (scored bands, M) this observation's mean errors
        L = self._logp + self.discount * (self.L[seen] - self._logp) - self.rate * (e - e[:, :1])
        if self.share > 0:
            w = np.exp(L - L.max(axis=1, keepdims=True))
            w = (1.0 - self.share) * w / w.sum(axis=1, keepdims=True) + self.share * self.prior
            with np.errstate(divide="ignore"):
                L = np.log(w)
        self.L[seen] = L

    def adapt_intervals(self, bands: np.ndarray, miss68: np.ndarray, miss95: np.ndarray) -> None:
        """Adaptive conformal inference (Gibbs and Candès, 2021), one step per observation and
        band: the fraction of this observation's predictions whose published interval missed it
        moves that band's quantile level, ``level += interval_rate * (miss - (1 - nominal))``
        (up after misses, down after covers), so that the long-run coverage is the nominal one
        even while the errors drift (terrain changes make the past errors too small a guide)."""
        if self.interval_rate <= 0 or bands.size == 0:
            return
        self._cal = None
        cnt = np.bincount(bands, minlength=self.nb)
        seen = cnt > 0
        miss = (
            np.c_[
                np.bincount(bands, weights=miss68, minlength=self.nb),
                np.bincount(bands, weights=miss95, minlength=self.nb),
            ][seen]
            / cnt[seen, None]
        )
        lv = self.level[seen] + self.interval_rate * (miss - (1.0 - self.nominal))
        self.level[seen] = np.clip(lv, 0.01, 0.999)

    def mean_error(self) -> np.ndarray:
        """(bands, models) discounted mean absolute error; NaN where nothing was scored."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.W[:, None] > 0, self.S / self.W[:, None], np.nan)

    def weights(self) -> np.ndarray:
        """(bands, models) weights of the published mix (see the module docstring); all on model 0
        (V_pc alone) until a band was scored by ``min_scored`` observations."""
        if self._w is not None:
            return self._w
        w = np.zeros((self.nb, self.M))
        me = self.mean_error()
        ok = self.significant()
        early = self.significant(self.early_z) if self.early_z > 0 else None
        for b in range(self.nb):
            soon = self.N[b] < max(self.min_scored, 1e-12)
            if self.W[b] <= 0 or (soon and (early is None or self.N[b] < self.early_min)):
                w[b, 0] = 1.0
                continue
            # candidates: V_pc alone, and the models better than it by the margin (and the test;
            # before min_scored, only the models that pass the early test)
            gate = ok[b] & early[b] if soon and early is not None else ok[b]
            cand = gate & np.isfinite(me[b]) & (me[b] <= (1.0 - self.margin) * me[b, 0])
            cand[0] = True
            x = np.where(cand, self.L[b], -np.inf)
            if self.blend:
                e = np.exp(x - x.max())
                w[b] = e / e.sum()
            else:
                w[b, int(np.argmax(x))] = 1.0
        self._w = w
        return w

    def significant(self, z: float | None = None) -> np.ndarray:
        """(bands, models): the model's discounted mean error is below V_pc's by more than
        ``z`` (default ``significance``) standard errors of the paired difference (n =
        observations that scored the band); ``z <= 0``: no test (every model is a candidate)."""
        z = self.z if z is None else float(z)
        if z <= 0:
            return np.ones((self.nb, self.M), bool)
        with np.errstate(invalid="ignore", divide="ignore"):
            W = self.W[:, None]
            md = self.D / W
            var = np.maximum(self.D2 / W - md * md, 0.0)
            se = np.sqrt(var / np.maximum(self.N[:, None], 1.0))
            out = (W > 0) & (md < -z * se) & (self.N[:, None] >= 3)
        out[:, 0] = True
        return out

    def calibration(self) -> np.ndarray:
        """(bands, models) factor for the predictive variance that makes ``± std`` a 68 % interval
        (1 until a band was scored by ``_CAL_MIN_OBS`` observations: an interval needs far less
        evidence than a model switch)."""
        return self._calibrations()[0]

    def calibration95(self) -> np.ndarray:
        """(bands, models) the same factor for the 95 % half-width: the square of the 95th
        percentile of ``|e| / sigma`` (the errors are heavy-tailed, so this is not 1.96² times the
        68 % factor; ``1.96²`` until a band is calibrated)."""
        return self._calibrations()[1]

    def _calibrations(self) -> tuple[np.ndarray, np.ndarray]:
        if self._cal is not None:
            return self._cal
        cal = np.ones((self.nb, self.M))
        cal95 = np.full((self.nb, self.M), 1.96**2)
        for b in range(self.nb):
            n = int(min(self._zn[b], _Z_KEEP))
            if n and self.N[b] >= _CAL_MIN_OBS:
                # split conformal's finite-sample level (n+1)/n, with n the observations (the
                # exchangeable units) that scored the band, not its correlated predictions
                lv = np.minimum(self.level[b] * (1.0 + 1.0 / self.N[b]), 1.0)
                q68, q95 = _percentiles(self._zr[b, :, :n], tuple(100.0 * lv))
                cal[b] = np.maximum(q68, 1e-3) ** 2
                cal95[b] = np.maximum(q95, 1e-3) ** 2
        self._cal = (cal, cal95)
        return self._cal

    def rmse(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.W[:, None] > 0, np.sqrt(self.Q / self.W[:, None]), np.nan)


def _percentile(a: np.ndarray, q: float) -> np.ndarray:
    """``np.percentile(a, q, axis=-1)`` (linear interpolation) by a partial sort: O(n), not O(n log n)."""
    return _percentiles(a, (q,))[0]


def _percentiles(a: np.ndarray, qs) -> list[np.ndarray]:
    """``np.percentile(a, q, axis=-1)`` for each ``q`` of ``qs``, from one partial sort."""
    n = a.shape[-1]
    xs = [q / 100.0 * (n - 1) for q in qs]
    los = [int(np.floor(x)) for x in xs]
    his = [min(lo + 1, n - 1) for lo in los]
    part = np.partition(a, sorted(set(los + his)), axis=-1)
    return [part[..., lo] + (part[..., hi] - part[..., lo]) * (x - lo) for x, lo, hi in zip(xs, los, his)]
