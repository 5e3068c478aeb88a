"""``roughsense imu`` and ``roughsense spectrum`` run in-process: outputs, return codes, errors."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from roughsense.cli import main
from roughsense.config import ImuConfig, load_config
from roughsense.core.vibration import demo_imu, score_imu, speed_at
from roughsense.io.imu_csv import read_imu_csv


def write_log(path, t, acc):
    pd.DataFrame({"time": t, "ax": acc[:, 0], "ay": acc[:, 1], "az": acc[:, 2]}).to_csv(path, index=False)


@pytest.fixture
def logs(tmp_path):
    t, acc = demo_imu(12.0, terrain_amp=0.6, seed=11)
    write_log(tmp_path / "run.csv", t, acc)
    ts = np.arange(0, 12.2, 0.1)
    pd.DataFrame({"time": ts, "v": 0.25 + 0.05 * np.sin(ts)}).to_csv(tmp_path / "speed.csv", index=False)
    _, stat = demo_imu(30.0, motor_amp=0.5, seed=1)
    _, mov = demo_imu(30.0, motor_amp=0.5, terrain_amp=1.0, extra_hz=12.0, extra_amp=1.5, seed=2)
    tt = np.arange(stat.shape[0]) / 200.0
    write_log(tmp_path / "stationary.csv", tt, stat)
    write_log(tmp_path / "moving.csv", tt, mov)
    return tmp_path


def test_imu_command_writes_scores_figure_config_and_imu_max(logs, capsys):
    out = logs / "out"
    rc = main(["imu", str(logs / "run.csv"), "--speed", str(logs / "speed.csv"), "-o", str(out)])
    assert rc == 0
    df = pd.read_csv(out / "run_v_imu.csv")
    assert list(df.columns) == ["t", "speed", "norm_raw", "norm_filtered", "norm_speed", "v_imu_raw", "v_imu"]
    log = read_imu_csv(logs / "run.csv")
    sp = pd.read_csv(logs / "speed.csv")
    ref = score_imu(log.t, log.acc, speed_at(log.t, sp.time, sp.v), ImuConfig())
    np.testing.assert_allclose(df.v_imu.to_numpy(), ref.v_imu, rtol=1e-8, atol=1e-12, equal_nan=True)
    np.testing.assert_allclose(df.speed.to_numpy(), speed_at(log.t, sp.time, sp.v), rtol=1e-8)
    png = (out / "run_v_imu.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    assert load_config(out / "config.yaml").imu.notch_bands == [[27.5, 5.0]]
    prop = load_config(out / "imu_max.yaml").imu.imu_max
    assert prop == pytest.approx(np.nanpercentile(ref.v_imu_raw, 99), rel=1e-5)
    assert "proposed imu.imu_max" in capsys.readouterr().out


def test_imu_command_without_speed_warns_and_uses_1_m_s(logs, capsys):
    with pytest.warns(UserWarning, match="not speed-normalised"):
        rc = main(["imu", str(logs / "run.csv"), "-o", str(logs / "o2")])
    assert rc == 0
    df = pd.read_csv(logs / "o2" / "run_v_imu.csv")
    np.testing.assert_allclose(df.norm_speed, df.norm_filtered, rtol=1e-8)


def _one_line_error(capsys, *words):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    for w in words:
        assert w in err[0]


@pytest.mark.filterwarnings("ignore:no --speed given")
def test_imu_command_errors_return_2_with_one_line(logs, capsys):
    assert main(["imu", str(logs / "missing.csv"), "-o", str(logs / "e")]) == 2
    _one_line_error(capsys, "missing.csv", "does not exist")
    assert main(["imu", str(logs / "run.csv"), "--speed", str(logs / "nope.csv"), "-o", str(logs / "e")]) == 2
    _one_line_error(capsys, "nope.csv")
    cfg = logs / "cols.yaml"
    cfg.write_text("imu_csv:\n  accel_columns: [ax, ay, acc_z]\n")
    assert main(["imu", str(logs / "run.csv"), "--config", str(cfg), "-o", str(logs / "e")]) == 2
    _one_line_error(capsys, "'acc_z' not found", "imu_csv.accel_columns")
    assert main(["imu", str(logs / "run.csv"), "--speed", str(logs / "run.csv"), "-o", str(logs / "e")]) == 2
    _one_line_error(capsys, "column 'v' not found")
    assert not (logs / "e" / "run_v_imu.csv").exists()


def test_spectrum_command_writes_loadable_bands_and_figure(logs, capsys):
    out = logs / "spec"
    rc = main(
        [
            "spectrum",
            "--stationary",
            str(logs / "stationary.csv"),
            "--moving",
            str(logs / "moving.csv"),
            "-o",
            str(out),
        ]
    )
    assert rc == 0
    bands = load_config(out / "notch_bands.yaml").imu.notch_bands
    assert len(bands) == 1 and abs(bands[0][0] - 27.5) <= 0.5
    peaks = pd.read_csv(out / "spectrum_peaks.csv")
    assert set(peaks.recording) == {"stationary", "moving"}
    assert peaks.shared.sum() == 2  # the 27.5 Hz line in both recordings; the 12 Hz line is not shared
    assert ((peaks.recording == "moving") & (abs(peaks.freq_hz - 12) < 0.5) & ~peaks.shared).any()
    png = (out / "spectrum.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert "notch bands [centre, width] Hz: [27." in capsys.readouterr().out


def test_spectrum_command_errors(logs, capsys):
    assert (
        main(
            [
                "spectrum",
                "--stationary",
                str(logs / "gone.csv"),
                "--moving",
                str(logs / "moving.csv"),
                "-o",
                str(logs / "s2"),
            ]
        )
        == 2
    )
    _one_line_error(capsys, "gone.csv", "does not exist")
    cfg = logs / "rate.yaml"
    cfg.write_text("imu:\n  sample_rate: 100.0\n")
    assert (
        main(
            [
                "spectrum",
                "--stationary",
                str(logs / "stationary.csv"),
                "--moving",
                str(logs / "moving.csv"),
                "--config",
                str(cfg),
                "-o",
                str(logs / "s2"),
            ]
        )
        == 2
    )
    _one_line_error(capsys, "measured sample rate 200 Hz")
