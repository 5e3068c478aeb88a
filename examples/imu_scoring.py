"""IMU scoring of a CSV log: notch -> norm -> / speed -> window std -> V_imu (the paper's chain).

python examples/imu_scoring.py                          # writes a seeded synthetic log first
python examples/imu_scoring.py --csv imu.csv --speed 0.3 --out out/
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from roughsense import (
    Config,
    atomic_write_text,
    demo_imu,
    load_imu_run,
    plot_imu_scores,
    propose_imu_max,
    score_imu,
)


def synthetic_csv(path: Path, seed: int = 0) -> Path:
    """20 s at 200 Hz: the 27.5 Hz motor line plus terrain vibration, columns time, ax, ay, az."""
    t, acc = demo_imu(duration=20.0, terrain_amp=0.4, seed=seed)
    df = pd.DataFrame({"time": t, "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2]})
    return atomic_write_text(path, df.to_csv(index=False))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv", help="IMU CSV (time, ax, ay, az; default: generate one)")
    ap.add_argument("--speed", type=float, default=0.3, help="constant rover speed [m/s] (default 0.3)")
    ap.add_argument("--out", default="roughsense-examples/imu_scoring", help="output folder")
    a = ap.parse_args(argv)
    out = Path(a.out)
    csv = Path(a.csv) if a.csv else synthetic_csv(out / "imu.csv")
    cfg = Config()
    run = load_imu_run(csv, cfg=cfg, constant_speed=a.speed)
    scores = score_imu(run.t, run.acc, run.speed, cfg.imu)
    ok = np.isfinite(scores.v_imu)
    print(
        f"{csv}: {len(scores)} samples; V_imu mean {np.mean(scores.v_imu[ok]):.3f}, "
        f"V_imu_hat 99th percentile {np.percentile(scores.v_imu_raw[ok], 99):.2f} 1/s"
    )
    print(f"proposed imu_max (99th percentile): {propose_imu_max(scores.v_imu_raw, 99.0):.2f} 1/s")
    table = pd.DataFrame(scores.as_dict())
    print("wrote", atomic_write_text(out / "scores.csv", table.to_csv(index=False)))
    plot_imu_scores(scores, cfg.imu, title=str(csv.name), path=out / "scores.png")
    print("wrote", out / "scores.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
