"""The rover's own vibration lines from a stationary and a moving recording, as notch bands.

    python examples/find_resonances.py [--out DIR]
"""

from _common import out_dir

from roughsense.config import Config, load_config
from roughsense.io.atomic import atomic_write_text
from roughsense.plots_imu import plot_spectra
from roughsense.simulate.rover import simulate_stationary
from roughsense.simulate.run import simulate_run
from roughsense.spectrum import bands_yaml, find_resonances

out = out_dir(__doc__, "out/example_spectrum")
cfg = Config()
stationary = simulate_stationary(20.0, speed=0.3, seed=0)             # wheels turning in the air
moving = simulate_run("lunalab", 0.3, seed=0, lidar_enabled=False, progress=False).imu  # driving over rocks
res = find_resonances(stationary.acc, moving.acc, cfg.imu)
plot_spectra(res, title="stationary vs moving", path=out / "spectrum.png")
atomic_write_text(out / "notch_bands.yaml", bands_yaml(res.bands))
print("rover lines:", ", ".join(f"{c:.2f} Hz (width {w:.1f} Hz)" for c, w in res.bands) or "none")
print("as config:", load_config(out / "notch_bands.yaml").imu.notch_bands)
