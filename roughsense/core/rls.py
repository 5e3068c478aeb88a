"""Online correction of the point-cloud score by recursive least squares (paper Sec. III-D).

The model is ``V_imu ≈ α V_pc + β`` with features ``x = [V_pc, 1]`` and parameters
``θ = [α, β]``. Each observation ``(V_pc, V_imu)`` of a cell the rover has just left runs the
paper's three equations with forgetting factor λ (default 0.995, memory ``1 / (1 − λ) = 200``
updates)::

    k = P x / max(λ + xᵀ P x, denom_floor)          # gain
    θ ← θ + k (V_imu − xᵀ θ)                        # parameters
    P ← (P − k xᵀ P) / λ                            # covariance

starting from the identity mapping ``θ = [1, 0]`` (cfg ``rls.theta0``) with ``P = p0 I``.

Safeguards (the paper names them; the rules are ours and documented here):

- **Denominator floor** — the gain denominator is ``max(λ + xᵀPx, denom_floor)``. With P
  symmetric positive definite it is ≥ λ anyway; the floor only matters if P went bad.
- **Residual gating** — an update whose prior residual ``|V_imu − xᵀθ|`` exceeds the gate is
  skipped (θ and P untouched). The gate is an innovation test: ``max(gate, gate_sigmas · σ_r)``
  with ``σ_r² = s² (1 + xᵀPx)`` the residual variance the model expects — ``s²`` the running mean
  of accepted squared residuals (starting from ``gate_sigma0²``, then forgetting like the
  parameters), ``xᵀPx`` the parameter uncertainty along ``x``. While θ is still uncertain (start
  of a run, after a reset) or the observations are noisy, large residuals are information, not
  outliers, and are used; once θ is well determined only residuals far outside the observed
  noise are skipped. ``gate_sigmas = 0`` gives a fixed gate of ``gate``. A *persistent* change must still be followed, so gated residuals
  are counted: the ``gate_patience``-th consecutive gated residual is taken as evidence of a real
  change of the terrain–rover response; P is then reset to ``p0 I`` (the old regime is forgotten)
  and that update is accepted, which brings θ close to the new regime in a few updates. Any
  accepted update resets the count. Bursts shorter than ``gate_patience`` are skipped entirely.
  ``gate_patience = 0`` disables gating.
- **Clipping** — after the update α and β are clipped to ``alpha_bounds`` and ``beta_bounds``.
- **Symmetrisation** — ``P ← (P + Pᵀ) / 2`` after every update (round-off makes the update
  formula drift from symmetry).
- **Inflation / reset** — P is checked for positive definiteness (2×2: ``P00 > 0`` and
  ``det P > 0``, all finite). If it fails, ``inflation · I`` is added; if that does not restore
  it, P is reset to ``p0 I``. If ``trace P > p_max`` P is reset to ``p0 I``: with forgetting,
  the direction of feature space that the data do not excite (e.g. V_pc constant for a long
  stretch, a singular information matrix) grows like ``λ⁻ⁿ`` without bound — covariance wind-up.

Non-finite inputs (a cell without V_pc, a NaN observation) are not used (``reason="nonfinite"``).

The corrected score is ``α V_pc + β``; the paper's scores live in ``[0, 1]``, so
:meth:`Rls.predict` clips to ``[0, 1]`` by default (``rls.clip_output``). Residuals and the RLS
update use the *unclipped* linear model, as least squares requires. Unknown cells (NaN V_pc)
stay NaN.

The update works on Python floats (no numpy in the inner step) so that one correction costs
a few microseconds; see ``benchmarks/bench_rls.py``.

    >>> rls = Rls(Config().rls)
    >>> step = rls.update(v_pc=0.4, v_imu=0.3)
    >>> corrected = rls.predict(v_pc_layer)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roughsense.config import RlsConfig
from roughsense.errors import ConfigError

#: ``RlsStep.reason`` values.
REASONS = ("updated", "gated", "gate_released", "nonfinite")
#: Safeguard events reported in ``RlsStep.events``.
EVENTS = (
    "alpha_clipped",
    "beta_clipped",
    "denominator_floored",
    "P_inflated",
    "P_reset_not_spd",
    "P_reset_trace",
    "P_reset_gate",
)


@dataclass(frozen=True)
class RlsStep:
    """What one :meth:`Rls.update` did.

    ``accepted``: θ and P were updated. ``gated``: the residual exceeded the gate (a gated step
    is accepted only when it released the gate, ``reason == "gate_released"``).
    ``residual``: prior residual ``V_imu − (α V_pc + β)`` with the parameters *before* the step
    [score]. ``alpha``, ``beta``, ``P`` (2×2 copy): the state *after* the step. ``reason``: one
    of :data:`REASONS`. ``events``: safeguards that fired, from :data:`EVENTS`.
    """

    accepted: bool
    gated: bool
    residual: float
    alpha: float
    beta: float
    P: np.ndarray
    reason: str
    events: tuple[str, ...] = ()
    v_pc: float = math.nan
    v_imu: float = math.nan


class Rls:
    """Two-parameter recursive least squares ``V_imu ≈ α V_pc + β`` with the paper's safeguards.

    ``Rls(cfg.rls)`` starts at ``θ = cfg.theta0`` and ``P = cfg.p0 · I``. Feed observations with
    :meth:`update`, correct a map with :meth:`predict`, save and restore with :meth:`state` /
    :meth:`from_state`.
    """

    def __init__(self, cfg: RlsConfig | None = None):
        self.cfg = cfg if cfg is not None else RlsConfig()
        c = self.cfg
        self._lam = float(c.forgetting)
        self._a_lo, self._a_hi = (float(v) for v in c.alpha_bounds)
        self._b_lo, self._b_hi = (float(v) for v in c.beta_bounds)
        self.reset()

    # ---------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to ``θ = theta0``, ``P = p0 I`` and zero counters."""
        c = self.cfg
        self._a = min(max(float(c.theta0[0]), self._a_lo), self._a_hi)
        self._b = min(max(float(c.theta0[1]), self._b_lo), self._b_hi)
        p0 = float(c.p0)
        self._p00, self._p01, self._p10, self._p11 = p0, 0.0, 0.0, p0
        self._run_gated = 0
        self._s2 = float(c.gate_sigma0) ** 2  # running residual variance for the innovation gate
        self.n_updates = 0  #: accepted updates
        self.n_gated = 0  #: skipped (gated) observations
        self.n_nonfinite = 0  #: observations with a non-finite V_pc or V_imu
        self.n_resets = 0  #: covariance resets (not SPD, trace, gate release)

    @property
    def alpha(self) -> float:
        """Slope α of the correction."""
        return self._a

    @property
    def beta(self) -> float:
        """Offset β of the correction [score]."""
        return self._b

    @property
    def residual_var(self) -> float:
        """Running variance of the accepted prior residuals [score²] (the innovation gate's s²)."""
        return self._s2

    @property
    def theta(self) -> np.ndarray:
        """``[α, β]`` (a copy)."""
        return np.array([self._a, self._b])

    @property
    def P(self) -> np.ndarray:
        """Covariance matrix P, 2×2 (a copy)."""
        return np.array([[self._p00, self._p01], [self._p10, self._p11]])

    def state(self) -> dict:
        """JSON-serialisable state: θ, P, counters (not the config)."""
        return {
            "theta": [self._a, self._b],
            "P": self.P.tolist(),
            "n_updates": self.n_updates,
            "n_gated": self.n_gated,
            "n_nonfinite": self.n_nonfinite,
            "n_resets": self.n_resets,
            "run_gated": self._run_gated,
            "s2": self._s2,
        }

    @classmethod
    def from_state(cls, cfg: RlsConfig, state: dict) -> Rls:
        """An :class:`Rls` with config ``cfg`` continuing from a :meth:`state` dict."""
        try:
            a, b = (float(v) for v in state["theta"])
            p = np.asarray(state["P"], dtype=float)
        except (KeyError, TypeError, ValueError) as e:
            raise ConfigError(
                f"RLS state: expected keys 'theta' = [alpha, beta] and 'P' = 2x2 ({e})"
            ) from None
        if p.shape != (2, 2) or not np.all(np.isfinite(p)) or not math.isfinite(a) or not math.isfinite(b):
            raise ConfigError(
                f"RLS state: 'P' must be a finite 2x2 matrix and theta finite, got P={p.tolist()}"
            )
        r = cls(cfg)
        r._a, r._b = a, b
        r._p00, r._p01, r._p10, r._p11 = float(p[0, 0]), float(p[0, 1]), float(p[1, 0]), float(p[1, 1])
        for k in ("n_updates", "n_gated", "n_nonfinite", "n_resets"):
            setattr(r, k, int(state.get(k, 0)))
        r._run_gated = int(state.get("run_gated", 0))
        r._s2 = float(state.get("s2", r._s2))
        return r

    def gate_for(self, v_pc: float) -> float:
        """The residual gate [score] for an observation with prediction ``v_pc`` (see the module doc)."""
        c = self.cfg
        if c.gate_sigmas <= 0:
            return float(c.gate)
        v = float(v_pc)
        xpx = v * (self._p00 * v + self._p01) + (self._p10 * v + self._p11)
        return max(float(c.gate), c.gate_sigmas * math.sqrt(max(self._s2, 0.0) * (1.0 + max(xpx, 0.0))))

    # ---------------------------------------------------------------- update
    def update(self, v_pc: float, v_imu: float) -> RlsStep:
        """One RLS step with the observation of one cell: its prediction ``v_pc`` and its IMU
        score ``v_imu`` (both normalised scores)."""
        v = float(v_pc)
        y = float(v_imu)
        a, b = self._a, self._b
        if not (math.isfinite(v) and math.isfinite(y)):
            self.n_nonfinite += 1
            return RlsStep(False, False, math.nan, a, b, self.P, "nonfinite", (), v, y)

        c = self.cfg
        r = y - (a * v + b)
        events: list[str] = []
        reason = "updated"
        gated = False
        if c.gate_patience > 0 and abs(r) > self.gate_for(v):
            gated = True
            self._run_gated += 1
            if self._run_gated < c.gate_patience:
                self.n_gated += 1
                return RlsStep(False, True, r, a, b, self.P, "gated", (), v, y)
            # a persistent change: forget the old regime and follow it
            p0 = float(c.p0)
            self._p00, self._p01, self._p10, self._p11 = p0, 0.0, 0.0, p0
            self.n_resets += 1
            events.append("P_reset_gate")
            reason = "gate_released"
        self._run_gated = 0

        lam = self._lam
        p00, p01, p10, p11 = self._p00, self._p01, self._p10, self._p11
        # P x and x^T P for x = [v, 1]
        px0 = p00 * v + p01
        px1 = p10 * v + p11
        xp0 = v * p00 + p10
        xp1 = v * p01 + p11
        den = lam + v * px0 + px1
        if not den >= c.denom_floor:  # also catches NaN
            den = c.denom_floor
            events.append("denominator_floored")
        k0 = px0 / den
        k1 = px1 / den
        a += k0 * r
        b += k1 * r
        p00 = (p00 - k0 * xp0) / lam
        p01 = (p01 - k0 * xp1) / lam
        p10 = (p10 - k1 * xp0) / lam
        p11 = (p11 - k1 * xp1) / lam

        if a < self._a_lo or a > self._a_hi:
            a = min(max(a, self._a_lo), self._a_hi)
            events.append("alpha_clipped")
        if b < self._b_lo or b > self._b_hi:
            b = min(max(b, self._b_lo), self._b_hi)
            events.append("beta_clipped")

        # symmetrise, then keep P symmetric positive definite and bounded
        off = 0.5 * (p01 + p10)
        p01 = p10 = off
        if not _spd(p00, off, p11):
            p00 += c.inflation
            p11 += c.inflation
            if _spd(p00, off, p11):
                events.append("P_inflated")
            else:
                p00, p01, p10, p11 = c.p0, 0.0, 0.0, c.p0
                events.append("P_reset_not_spd")
                self.n_resets += 1
        if p00 + p11 > c.p_max:
            p00, p01, p10, p11 = c.p0, 0.0, 0.0, c.p0
            events.append("P_reset_trace")
            self.n_resets += 1

        self._a, self._b = a, b
        self._p00, self._p01, self._p10, self._p11 = p00, p01, p10, p11
        self.n_updates += 1
        w = max(1.0 / (self.n_updates + 1), 1.0 - lam)
        self._s2 += w * (r * r - self._s2)
        return RlsStep(True, gated, r, a, b, np.array([[p00, p01], [p10, p11]]), reason, tuple(events), v, y)

    # ---------------------------------------------------------------- correction
    def predict(self, v_pc, clip: bool | None = None) -> np.ndarray:
        """Corrected score ``α V_pc + β`` of an array (any shape) of V_pc; NaN stays NaN.

        Clipped to ``[0, 1]`` unless ``clip`` (default ``cfg.clip_output``) is false. The dtype of a
        floating-point input is kept (float32 cost-map layers stay float32).
        """
        arr = np.asarray(v_pc)
        dtype = arr.dtype if np.issubdtype(arr.dtype, np.floating) else np.dtype(np.float64)
        out = arr.astype(dtype, copy=True)
        out *= dtype.type(self._a)
        out += dtype.type(self._b)
        if self.cfg.clip_output if clip is None else clip:
            np.clip(out, 0.0, 1.0, out=out)
        return out

    def __repr__(self) -> str:
        return (
            f"Rls(alpha={self._a:.4g}, beta={self._b:.4g}, trace_P={self._p00 + self._p11:.3g}, "
            f"updates={self.n_updates}, gated={self.n_gated})"
        )


def _spd(p00: float, p01: float, p11: float) -> bool:
    """A symmetric 2×2 [[p00, p01], [p01, p11]] is positive definite (and finite)."""
    det = p00 * p11 - p01 * p01
    return p00 > 0.0 and p11 > 0.0 and det > 0.0 and math.isfinite(det) and math.isfinite(p00 + p11)


__all__ = ["Rls", "RlsStep", "REASONS", "EVENTS"]
