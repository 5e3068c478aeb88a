"""Matplotlib figures of the IMU half: score time series and resonance spectra.

Figures follow :mod:`roughsense.viz.figures`: returned without ``path``, else saved (atomically)
and closed, and the path returned.
"""

from __future__ import annotations

import os

import numpy as np

from roughsense.viz.figures import pyplot, save_figure

MAX_POINTS = 20000  # longer series are drawn as a per-bucket min/max envelope


def _figure(w: float, h: float):
    return pyplot().figure(figsize=(w, h), dpi=110, layout="constrained")


def _envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """(t, y) reduced to a min/max envelope of about max_points points (NaN kept as breaks)."""
    n = t.shape[0]
    if n <= max_points:
        return t, y
    b = int(np.ceil(n / (max_points // 2)))
    m = (n // b) * b
    tb = t[:m].reshape(-1, b)
    yb = y[:m].reshape(-1, b)
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lo, hi = np.nanmin(yb, axis=1), np.nanmax(yb, axis=1)
    tt = np.repeat(tb[:, 0], 2)
    yy = np.column_stack([lo, hi]).ravel()
    return tt, yy


def plot_imu_scores(scores, imu_cfg=None, title: str = "", path: str | os.PathLike | None = None):
    """Three panels over time: raw and filtered acceleration norm, speed, V_imu (and V_imu_hat)."""
    fig = _figure(10, 7.5)
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True, height_ratios=[2, 1, 2])
    t = scores.t - (scores.t[0] if len(scores) else 0.0)
    ax1.plot(*_envelope(t, scores.norm_raw), lw=0.6, color="0.6", label="|acc| raw")
    ax1.plot(
        *_envelope(t, scores.norm_filtered),
        lw=0.6,
        color="C0",
        label="|filtered acc| (notch per axis): N_hat",
    )
    ax1.set_ylabel("acceleration norm [m/s²]")
    ax1.legend(loc="upper right", fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.plot(*_envelope(t, np.abs(scores.speed)), lw=0.8, color="C2")
    if imu_cfg is not None:
        ax2.axhline(imu_cfg.speed_eps, color="C3", lw=0.8, ls="--", label=f"eps = {imu_cfg.speed_eps:g} m/s")
        ax2.legend(loc="upper right", fontsize=8)
    ax2.set_ylabel("speed |v| [m/s]")
    ax2.set_ylim(bottom=0)
    ax2.grid(alpha=0.3)
    ax3.plot(*_envelope(t, scores.v_imu), lw=0.8, color="C1", label="V_imu (normalised, clipped)")
    ax3.set_ylim(-0.02, 1.05)
    ax3.set_ylabel("V_imu [-]")
    ax3.set_xlabel(f"time [s] from {scores.t[0]:.3f} s" if len(scores) else "time [s]")
    ax3.grid(alpha=0.3)
    r = ax3.twinx()
    r.plot(*_envelope(t, scores.v_imu_raw), lw=0.5, color="C4", alpha=0.6, label="V_imu_hat (raw window std)")
    r.set_ylabel("V_imu_hat [1/s]", color="C4")
    r.set_ylim(bottom=0)
    h1, l1 = ax3.get_legend_handles_labels()
    h2, l2 = r.get_legend_handles_labels()
    ax3.legend(h1 + h2, l1 + l2, loc="upper right", fontsize=8)
    if imu_cfg is not None:
        bands = ", ".join(f"{c:g}±{w / 2:g} Hz" for c, w in imu_cfg.notch_bands) or "none"
        sub = (
            f"notch: {bands}; window k = {imu_cfg.window}; imu_max = {imu_cfg.imu_max:g} 1/s; "
            f"gravity: {imu_cfg.gravity}"
        )
        title = f"{title}\n{sub}" if title else sub
    fig.suptitle(title, fontsize=10)
    return fig if path is None else save_figure(fig, path)


def plot_spectra(result, title: str = "", path: str | os.PathLike | None = None):
    """Stationary and moving spectra (dB), their peaks, and the found notch bands shaded."""
    fig = _figure(10, 5)
    ax = fig.subplots()
    s, m = result.stationary, result.moving
    ax.plot(s.f, s.db, color="C0", lw=1.0, label=f"stationary ({s.duration:.0f} s, {s.n_segments} segments)")
    ax.plot(m.f, m.db, color="C3", lw=1.0, label=f"moving ({m.duration:.0f} s, {m.n_segments} segments)")
    for pk, col, mk in [(result.peaks_stationary, "C0", "v"), (result.peaks_moving, "C3", "^")]:
        if pk:
            ax.plot([p.freq for p in pk], [p.level_db + 2 for p in pk], mk, color=col, ms=6, ls="none")
    for i, (c, w) in enumerate(result.bands):
        ax.axvspan(
            c - w / 2,
            c + w / 2,
            color="C2",
            alpha=0.2,
            lw=0,
            label="notch bands (shared lines)" if i == 0 else None,
        )
        ax.annotate(
            f"{c:g} Hz",
            (c, 0.98),
            xycoords=("data", "axes fraction"),
            ha="center",
            va="top",
            fontsize=8,
            color="C2",
        )
    ax.set_xlim(0, s.sample_rate / 2)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD, x+y+z [dB re (m/s²)²/Hz]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    n_only = len(result.peaks_moving) - len(result.shared)
    sub = (
        f"▼ stationary peaks: {len(result.peaks_stationary)}, ▲ moving peaks: {len(result.peaks_moving)} "
        f"({n_only} only while moving: terrain), shared: {len(result.shared)}"
    )
    fig.suptitle(f"{title}\n{sub}" if title else sub, fontsize=10)
    return fig if path is None else save_figure(fig, path)


__all__ = ["plot_imu_scores", "plot_spectra"]
