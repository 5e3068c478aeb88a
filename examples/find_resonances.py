"""Rover-induced vibration lines: peaks shared by a stationary (wheels in the air) and a moving
recording, and the notch bands to remove them, written as a config fragment.

    python examples/find_resonances.py --out out/
"""

from __future__ import annotations

import argparse
from pathlib import Path

from roughsense import Config, atomic_write_text, bands_yaml, demo_imu, find_resonances, plot_spectra


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--motor-hz", type=float, default=27.5, help="motor line of the synthetic rover [Hz]")
    ap.add_argument("--out", default="roughsense-examples/find_resonances", help="output folder")
    a = ap.parse_args(argv)
    out = Path(a.out)
    cfg = Config()
    _, stationary = demo_imu(30.0, motor_hz=a.motor_hz, terrain_amp=0.0, seed=1)
    _, moving = demo_imu(30.0, motor_hz=a.motor_hz, terrain_amp=1.5, extra_hz=11.0, seed=2)
    res = find_resonances(stationary, moving, cfg.imu)
    for sp in res.shared:
        print(
            f"rover line {sp.moving.freq:.2f} Hz (prominence {sp.stationary.prominence_db:.0f} dB stationary, "
            f"{sp.moving.prominence_db:.0f} dB moving) -> notch {sp.band[0]:.2f} Hz, {sp.band[1]:.1f} Hz wide"
        )
    only_moving = [
        p.freq for p in res.peaks_moving if all(abs(p.freq - s.moving.freq) > 1 for s in res.shared)
    ]
    print("lines only while moving (terrain, kept):", ", ".join(f"{f:.1f} Hz" for f in only_moving) or "none")
    print(
        "wrote",
        atomic_write_text(out / "notch.yaml", bands_yaml(res.bands, "rover lines found by find_resonances")),
    )
    plot_spectra(res, title="stationary vs moving", path=out / "spectra.png")
    print("wrote", out / "spectra.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
