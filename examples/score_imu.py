"""Observed vibration V_imu of an IMU log (CSV), with a speed log.

    python examples/score_imu.py [--out DIR]
"""

import numpy as np
import pandas as pd
from _common import out_dir

from roughsense.config import Config
from roughsense.io.imu_csv import load_imu_run
from roughsense.plots_imu import plot_imu_scores
from roughsense.vibration import demo_imu, score_imu

out = out_dir(__doc__, "out/example_imu")
cfg = Config()
# a synthetic log standing in for yours: 27.5 Hz motor line + terrain vibration
t, acc = demo_imu(duration=30.0, sample_rate=cfg.imu.sample_rate, terrain_amp=0.5, seed=1)
pd.DataFrame({"time": t, "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2]}).to_csv(out / "imu.csv", index=False)
pd.DataFrame({"time": np.arange(0, 30, 0.1), "v": 0.3}).to_csv(out / "speed.csv", index=False)

run = load_imu_run(out / "imu.csv", out / "speed.csv", cfg)   # checks stamps, rate, NaN; interpolates speed
scores = score_imu(run.t, run.acc, run.speed, cfg.imu)
pd.DataFrame(scores.as_dict()).to_csv(out / "v_imu.csv", index=False)
plot_imu_scores(scores, cfg.imu, title="synthetic log", path=out / "v_imu.png")
ok = np.isfinite(scores.v_imu)
print(f"{len(scores)} samples, V_imu median {np.median(scores.v_imu[ok]):.3f}, "
      f"V_imu_hat median {np.median(scores.v_imu_raw[ok]):.3f} 1/s")
