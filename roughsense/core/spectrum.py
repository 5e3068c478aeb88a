"""Finding the rover's own vibration frequencies (paper: "Identification of rover-induced
vibration frequencies"), without reading spectra by eye.

Two recordings at the same speed command: *stationary* (rover on foam, wheels turning in the air)
and *moving* (driving over rough ground). Lines present in both spectra come from the rover (motors,
gears, wheels: 27.5 Hz on the Leo Rover) and are turned into notch bands; lines only in the moving
recording come from the terrain and are kept.

* Spectrum: Welch's method (Hann window, segments of ``imu.spectrum_segment`` seconds, 50 %
  overlap, mean removed so gravity does not leak), the PSDs of x, y, z summed (the trace of the
  spectral matrix: a line on any axis shows).
* Peaks: ``scipy.signal.find_peaks`` on the PSD in dB, above ``imu.spectrum_fmin`` Hz, with a
  prominence (against the spectrum within 5 Hz either side) of at least ``imu.spectrum_prominence``
  dB in the stationary spectrum and half that in the moving one (the terrain's broadband raises the
  floor under the rover's lines there; the clean stationary spectrum is the one that decides);
  each peak's frequency is refined by a parabola through the three dB values around it; its width
  is measured at half its prominence (in dB).
* Shared: a stationary peak and a moving peak closer than ``imu.spectrum_tolerance`` Hz.
* Band: centred between the two peak frequencies; wide enough to cover both peaks' widths and
  their distance, at least ``imu.spectrum_min_width`` Hz (the paper's 5 Hz); kept inside
  (0, Nyquist); overlapping bands are merged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from roughsense.errors import ImuDataError

PROMINENCE_WINDOW = 5.0  # Hz: a peak's prominence is measured against the spectrum within this distance
MOVING_PROMINENCE_FACTOR = (
    0.5  # the moving spectrum's terrain broadband raises the floor under the rover's lines
)


@dataclass(frozen=True)
class Spectrum:
    """Welch PSD: ``f`` [Hz], ``psd`` [(m/s^2)^2/Hz] summed over the axes, ``n_segments`` averaged."""

    f: np.ndarray
    psd: np.ndarray
    sample_rate: float
    n_segments: int
    duration: float

    @property
    def db(self) -> np.ndarray:
        """PSD in dB re 1 (m/s^2)^2/Hz."""
        return 10.0 * np.log10(np.maximum(self.psd, 1e-30))


@dataclass(frozen=True)
class Peak:
    """A spectral line: refined frequency [Hz], prominence [dB], width at half prominence [Hz], level [dB]."""

    freq: float
    prominence_db: float
    width_hz: float
    level_db: float


@dataclass(frozen=True)
class SharedPeak:
    """A line found in both recordings (rover-induced) and the notch band ``[centre, width]`` [Hz] for it."""

    stationary: Peak
    moving: Peak
    band: tuple[float, float]


@dataclass(frozen=True)
class ResonanceResult:
    """Everything the resonance finder saw: both spectra, their peaks, the shared ones, the bands."""

    stationary: Spectrum
    moving: Spectrum
    peaks_stationary: list[Peak]
    peaks_moving: list[Peak]
    shared: list[SharedPeak]
    bands: list[list[float]] = field(default_factory=list)


def welch_spectrum(acc, sample_rate: float, segment: float = 2.0, name: str = "recording") -> Spectrum:
    """Welch PSD of an IMU recording ``acc`` (n, 3) or (n,) [m/s^2] sampled at ``sample_rate`` Hz."""
    from scipy import signal

    x = np.asarray(acc, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] == 0:
        raise ImuDataError(f"{name}: expected acceleration of shape (n, 3), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ImuDataError(f"{name}: acceleration contains NaN or infinite values (drop those rows first)")
    nper = int(round(segment * sample_rate))
    if nper < 8:
        raise ImuDataError(
            f"{name}: Welch segment of {segment:g} s at {sample_rate:g} Hz is only {nper} samples"
        )
    n = x.shape[0]
    if n < nper:
        raise ImuDataError(
            f"{name}: {n / sample_rate:.3g} s of data is shorter than one Welch segment "
            f"(imu.spectrum_segment = {segment:g} s)"
        )
    f, p = signal.welch(
        x, fs=sample_rate, window="hann", nperseg=nper, noverlap=nper // 2, detrend="constant", axis=0
    )
    nseg = 1 + (n - nper) // (nper - nper // 2)
    return Spectrum(
        f=f,
        psd=p.sum(axis=1),
        sample_rate=float(sample_rate),
        n_segments=int(nseg),
        duration=n / float(sample_rate),
    )


def find_spectral_peaks(
    spec: Spectrum, prominence_db: float = 10.0, fmin: float = 2.0, surroundings: float = PROMINENCE_WINDOW
) -> list[Peak]:
    """Lines of a spectrum standing at least ``prominence_db`` above their surroundings (within
    ``surroundings`` Hz on either side), above ``fmin`` Hz."""
    from scipy import signal

    db = spec.db
    df = float(spec.f[1] - spec.f[0]) if spec.f.size > 1 else 1.0
    wlen = 2 * max(int(round(surroundings / df)), 2) + 1
    idx, props = signal.find_peaks(db, prominence=prominence_db, width=0, rel_height=0.5, wlen=wlen)
    peaks = []
    for i, prom, w in zip(idx, props["prominences"], props["widths"]):
        if spec.f[i] < fmin:
            continue
        off = 0.0
        if 0 < i < db.size - 1:
            a, b, c = db[i - 1], db[i], db[i + 1]
            den = a - 2 * b + c
            if den < 0:
                off = float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))
        peaks.append(
            Peak(
                freq=float(spec.f[i] + off * df),
                prominence_db=float(prom),
                width_hz=float(w * df),
                level_db=float(db[i]),
            )
        )
    return peaks


def match_peaks(stationary: list[Peak], moving: list[Peak], tolerance: float) -> list[tuple[Peak, Peak]]:
    """Pairs (stationary, moving) closer than ``tolerance`` Hz; each peak in at most one pair (nearest first)."""
    cands = sorted(
        (
            (abs(s.freq - m.freq), i, j)
            for i, s in enumerate(stationary)
            for j, m in enumerate(moving)
            if abs(s.freq - m.freq) <= tolerance
        )
    )
    used_s, used_m, pairs = set(), set(), []
    for _, i, j in cands:
        if i in used_s or j in used_m:
            continue
        used_s.add(i)
        used_m.add(j)
        pairs.append((stationary[i], moving[j]))
    return sorted(pairs, key=lambda p: p[0].freq)


def band_for(s: Peak, m: Peak, min_width: float, sample_rate: float) -> tuple[float, float]:
    """Notch band ``(centre, width)`` [Hz] covering a shared line, inside (0, Nyquist)."""
    lo_f, hi_f = min(s.freq, m.freq), max(s.freq, m.freq)
    half = max(s.width_hz, m.width_hz)
    lo, hi = lo_f - half, hi_f + half
    c = 0.5 * (lo + hi)
    w = max(min_width, hi - lo)
    return _clamp_band(c, w, sample_rate)


def _clamp_band(c: float, w: float, sample_rate: float) -> tuple[float, float]:
    nyq = sample_rate / 2.0
    margin = min(0.5, 0.01 * nyq)
    lo, hi = max(c - w / 2, margin), min(c + w / 2, nyq - margin)
    return 0.5 * (lo + hi), hi - lo


def merge_bands(bands, sample_rate: float) -> list[list[float]]:
    """Sorted bands with overlapping ones merged into one, rounded to 0.01 Hz."""
    iv = sorted((c - w / 2, c + w / 2) for c, w in bands)
    merged: list[list[float]] = []
    for lo, hi in iv:
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    out = []
    for lo, hi in merged:
        c, w = _clamp_band(0.5 * (lo + hi), hi - lo, sample_rate)
        out.append([round(c, 2), round(w, 2)])  # the edges keep >= 0.5 Hz (or 1 % of Nyquist) of margin
    return out


def find_resonances(stationary_acc, moving_acc, imu_cfg) -> ResonanceResult:
    """Rover-induced lines: peaks present in both the stationary and the moving recording."""
    fs = imu_cfg.sample_rate
    s = welch_spectrum(stationary_acc, fs, imu_cfg.spectrum_segment, "stationary recording")
    m = welch_spectrum(moving_acc, fs, imu_cfg.spectrum_segment, "moving recording")
    ps = find_spectral_peaks(s, imu_cfg.spectrum_prominence, imu_cfg.spectrum_fmin)
    pm = find_spectral_peaks(m, MOVING_PROMINENCE_FACTOR * imu_cfg.spectrum_prominence, imu_cfg.spectrum_fmin)
    shared = [
        SharedPeak(a, b, band_for(a, b, imu_cfg.spectrum_min_width, fs))
        for a, b in match_peaks(ps, pm, imu_cfg.spectrum_tolerance)
    ]
    bands = merge_bands([sp.band for sp in shared], fs)
    return ResonanceResult(
        stationary=s, moving=m, peaks_stationary=ps, peaks_moving=pm, shared=shared, bands=bands
    )


def bands_yaml(bands: list[list[float]], header: str = "") -> str:
    """The bands as a config file fragment (``imu: notch_bands: [...]``) for ``load_config``."""
    import yaml

    lines = [f"# {h}" for h in header.splitlines()] if header else []
    body = yaml.safe_dump(
        {"imu": {"notch_bands": [[float(c), float(w)] for c, w in bands]}},
        default_flow_style=None,
        sort_keys=False,
    )
    return "\n".join(lines + [body])


__all__ = [
    "Spectrum",
    "Peak",
    "SharedPeak",
    "ResonanceResult",
    "welch_spectrum",
    "find_spectral_peaks",
    "match_peaks",
    "band_for",
    "merge_bands",
    "find_resonances",
    "bands_yaml",
]
