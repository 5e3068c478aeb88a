"""Resonance finder: Welch spectra, peaks, shared lines -> notch bands in the config's YAML form."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.config import ImuConfig, load_config
from roughsense.core.spectrum import (
    Peak,
    band_for,
    bands_yaml,
    find_resonances,
    find_spectral_peaks,
    match_peaks,
    merge_bands,
    welch_spectrum,
)
from roughsense.core.vibration import demo_imu, design_notch
from roughsense.errors import ImuDataError


def recordings(seed, motor_hz=27.5, extra_hz=12.0, dur=30.0):
    # stationary: motor line + sensor noise; moving: the same line, terrain broadband, and a line
    # only present while driving (e.g. a periodic terrain feature)
    _, stat = demo_imu(dur, motor_hz=motor_hz, motor_amp=0.5, seed=seed)
    _, mov = demo_imu(
        dur,
        motor_hz=motor_hz,
        motor_amp=0.5,
        terrain_amp=1.0,
        extra_hz=extra_hz,
        extra_amp=1.5,
        seed=1000 + seed,
    )
    return stat, mov


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_finds_exactly_the_shared_motor_line(seed):
    cfg = ImuConfig()
    stat, mov = recordings(seed)
    r = find_resonances(stat, mov, cfg)
    assert len(r.bands) == 1 and len(r.shared) == 1
    c, w = r.bands[0]
    assert abs(c - 27.5) <= 0.5
    assert w == pytest.approx(5.0)  # a clean line gets the minimum (paper's) width
    # the moving-only line was seen, and left alone because the stationary run lacks it
    assert any(abs(p.freq - 12.0) <= 0.5 for p in r.peaks_moving)
    assert not any(abs(p.freq - 12.0) <= 2.0 for p in r.peaks_stationary)
    # the bands design a valid notch at the configured rate
    assert design_notch(r.bands, cfg.sample_rate).shape == (2, 6)


def test_off_grid_line_frequency_is_refined_below_the_bin_width():
    cfg = ImuConfig()
    stat, mov = recordings(3, motor_hz=31.3)  # bins are 0.5 Hz: 31.3 lies between two
    r = find_resonances(stat, mov, cfg)
    assert len(r.shared) == 1
    assert abs(r.shared[0].stationary.freq - 31.3) < 0.15


def test_harmonic_in_both_gives_two_bands_and_nothing_shared_gives_none():
    cfg = ImuConfig()
    _, stat = demo_imu(30, motor_amp=0.5, extra_hz=55.0, extra_amp=0.5, seed=4)
    _, mov = demo_imu(30, motor_amp=0.5, terrain_amp=1.0, extra_hz=55.0, extra_amp=1.5, seed=5)
    r = find_resonances(stat, mov, cfg)
    assert len(r.bands) == 2
    assert abs(r.bands[0][0] - 27.5) <= 0.5 and abs(r.bands[1][0] - 55.0) <= 0.5
    _, quiet = demo_imu(30, motor_hz=None, seed=6)
    assert find_resonances(quiet, mov, cfg).bands == []


def test_welch_spectrum_level_of_a_known_sine():
    fs = 200.0
    t = np.arange(int(60 * fs)) / fs
    x = np.column_stack([2.0 * np.sin(2 * np.pi * 20.0 * t), np.zeros_like(t), np.full_like(t, 9.81)])
    s = welch_spectrum(x, fs, segment=2.0)
    df = s.f[1] - s.f[0]
    assert df == pytest.approx(0.5)
    # Parseval: the PSD integrates to the signal's variance (A^2 / 2 = 2), gravity (DC) removed
    assert s.psd.sum() * df == pytest.approx(2.0, rel=0.01)
    assert s.f[np.argmax(s.psd)] == pytest.approx(20.0)
    with pytest.raises(ImuDataError, match="shorter than one Welch segment"):
        welch_spectrum(x[:100], fs, segment=2.0, name="stationary recording")
    with pytest.raises(ImuDataError, match="NaN"):
        welch_spectrum(np.full((1000, 3), np.nan), fs)


def test_peak_matching_bands_and_merging():
    a = [Peak(27.4, 30, 0.8, 0), Peak(40.0, 20, 0.5, 0)]
    b = [Peak(27.9, 8, 1.0, 0), Peak(12.0, 15, 1.0, 0), Peak(41.5, 9, 0.5, 0)]
    pairs = match_peaks(a, b, tolerance=1.0)
    assert [(p.freq, q.freq) for p, q in pairs] == [(27.4, 27.9)]  # 40 vs 41.5 is 1.5 Hz apart
    c, w = band_for(Peak(27.0, 20, 3.0, 0), Peak(28.0, 9, 1.0, 0), min_width=5.0, sample_rate=200.0)
    assert (c, w) == pytest.approx((27.5, 7.0))  # covers 27 - 3 .. 28 + 3
    c, w = band_for(Peak(98.0, 20, 1.0, 0), Peak(98.0, 20, 1.0, 0), min_width=5.0, sample_rate=200.0)
    assert c + w / 2 < 100.0  # kept below Nyquist
    assert merge_bands([[27.5, 5.0], [29.0, 4.0], [55.0, 5.0]], 200.0) == [[28.0, 6.0], [55.0, 5.0]]


def test_bands_yaml_loads_as_config(tmp_path):
    p = tmp_path / "bands.yaml"
    p.write_text(bands_yaml([[27.48, 5.0], [55.1, 6.25]], header="found\nby test"))
    cfg = load_config(p)
    assert cfg.imu.notch_bands == [[27.48, 5.0], [55.1, 6.25]]
    p.write_text(bands_yaml([]))
    assert load_config(p).imu.notch_bands == []


def test_prominence_is_local():
    # a line on a sloped floor: its prominence is measured against its own surroundings
    fs = 200.0
    f = np.arange(0, 100.5, 0.5)
    psd = 10 ** (-(f / 10.0))  # 1 dB per Hz falling floor
    psd[f == 40.0] *= 10**1.5  # +15 dB line
    from roughsense.core.spectrum import Spectrum

    peaks = find_spectral_peaks(Spectrum(f, psd, fs, 10, 10.0), prominence_db=10.0)
    assert [p.freq for p in peaks] == pytest.approx([40.0], abs=0.3)
    assert peaks[0].prominence_db == pytest.approx(15.0, abs=1.0)
