"""The self-check: each observation scores every earlier prediction made for that cell.

Predictions are grouped in distance bands (rover to cell centre when the prediction was made,
``correction.band_edges``). Per band and model the board keeps discounted sums of the absolute
error, the squared error and the squared standardised error ``(e / sigma)²``; each observation
first multiplies the sums by ``discount`` (memory ``1 / (1 - discount)`` observations), then adds
the predictions it scored. The published model of a band is the one with the lowest discounted
mean error — V_pc alone until the band has ``min_scored`` (discounted) scored predictions — or,
with ``blend``, the exponential-weights mix ``w_m ∝ exp(-rate · mean error_m)``.
``calibration(b, m)`` is the discounted mean of ``(e / sigma)²``: the factor that turns a model's
own predictive variance into one that matches its observed errors (the ``v_std`` layer).
"""

from __future__ import annotations

import numpy as np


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
    ):
        self.edges = np.asarray(edges, float)
        self.nb = self.edges.size + 1
        self.M = int(n_models)
        self.discount = float(discount)
        self.min_scored = float(min_scored)
        self.blend = bool(blend)
        self.rate = float(rate)
        self.margin = float(margin)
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
        self.z = 2.0
        self.n_scored = 0
        self._w: np.ndarray | None = None  # weights, cached until the next score()

    def band(self, dist: np.ndarray) -> np.ndarray:
        return np.searchsorted(self.edges, np.asarray(dist, float), side="right")

    def score(self, bands: np.ndarray, err: np.ndarray, z2: np.ndarray) -> None:
        """Add scored predictions: ``bands`` (n,), ``err`` and ``z2`` (n, M); NaN entries of a
        model count as that model's worst error in the batch (a model that cannot predict a cell
        is not rewarded for it)."""
        self._w = None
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
        np.add.at(self.S, bands, err)
        np.add.at(self.Q, bands, err * err)
        np.add.at(self.Z, bands, z2)
        np.add.at(self.W, bands, 1.0)
        d = err - err[:, :1]
        np.add.at(self.D, bands, d)
        np.add.at(self.D2, bands, d * d)
        self.N[np.unique(bands)] += 1.0
        self.n_scored += int(bands.size)

    def mean_error(self) -> np.ndarray:
        """(bands, models) discounted mean absolute error; NaN where nothing was scored."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.W[:, None] > 0, self.S / self.W[:, None], np.nan)

    def weights(self) -> np.ndarray:
        """(bands, models) weights of the published mix: one-hot on the best model, or the blend;
        all on model 0 (V_pc alone) until a band has ``min_scored`` scored predictions."""
        if self._w is not None:
            return self._w
        w = np.zeros((self.nb, self.M))
        me = self.mean_error()
        ok = self.significant()
        for b in range(self.nb):
            if self.W[b] < self.min_scored or self.W[b] <= 0:
                w[b, 0] = 1.0
                continue
            # candidates: V_pc alone, and the models significantly better than it in this band
            cand = ok[b] & (me[b] < (1.0 - self.margin) * me[b, 0])
            cand[0] = True
            if self.blend:
                x = -self.rate * (me[b] - np.nanmin(me[b][cand]))
                e = np.where(cand & np.isfinite(x), np.exp(np.minimum(x, 0.0)), 0.0)
                w[b] = e / e.sum()
            else:
                w[b, int(np.nanargmin(np.where(cand, me[b], np.inf)))] = 1.0
        self._w = w
        return w

    def significant(self) -> np.ndarray:
        """(bands, models): the model's discounted mean error is below V_pc's by more than
        ``z`` standard errors of the paired difference (n = observations that scored the band);
        ``z <= 0``: no test (every model is a candidate)."""
        if self.z <= 0:
            return np.ones((self.nb, self.M), bool)
        with np.errstate(invalid="ignore", divide="ignore"):
            W = self.W[:, None]
            md = self.D / W
            var = np.maximum(self.D2 / W - md * md, 0.0)
            se = np.sqrt(var / np.maximum(self.N[:, None], 1.0))
            out = (W > 0) & (md < -self.z * se) & (self.N[:, None] >= 3)
        out[:, 0] = True
        return out

    def calibration(self) -> np.ndarray:
        """(bands, models) factor for the predictive variance (1 where nothing was scored)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.W[:, None] >= max(self.min_scored, 1.0), self.Z / self.W[:, None], 1.0)

    def rmse(self) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.W[:, None] > 0, np.sqrt(self.Q / self.W[:, None]), np.nan)
