"""IMU / speed CSV readers: columns, units, and the detection (and safe repair) of bad stamps,
gaps, NaN rows and wrong sample rates; BorealTC's format with configs/borealtc.yaml."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from roughsense.config import Config, ImuConfig, ImuCsvConfig, load_config
from roughsense.errors import ImuDataError, InputFileError
from roughsense.io.imu_csv import ImuDataWarning, load_imu_run, read_imu_csv, read_speed_csv

REPO = Path(__file__).resolve().parents[2]
BOREALTC = Path(
    os.environ.get(
        "ROUGHSENSE_BOREALTC", Path(__file__).resolve().parents[3] / "shared" / "data" / "borealtc"
    )
)


def write_imu(path, n=400, fs=200.0, t0=0.0, seed=0, **cols):
    rng = np.random.default_rng(seed)
    df = pd.DataFrame(
        {
            "time": t0 + np.arange(n) / fs,
            "ax": rng.normal(0, 0.1, n),
            "ay": rng.normal(0, 0.1, n),
            "az": 9.81 + rng.normal(0, 0.1, n),
        }
    )
    for k, v in cols.items():
        df[k] = v
    df.to_csv(path, index=False)
    return df


def read_quiet(path, csv_cfg=None, imu_cfg=None):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        log = read_imu_csv(path, csv_cfg, imu_cfg)
    return log, [str(x.message) for x in w if issubclass(x.category, ImuDataWarning)]


def test_clean_file_reads_exactly_with_no_warning(tmp_path):
    df = write_imu(tmp_path / "imu.csv")
    log, warns = read_quiet(tmp_path / "imu.csv")
    assert warns == [] and log.report.warnings == []
    np.testing.assert_array_equal(log.t, df.time.to_numpy())
    np.testing.assert_array_equal(log.acc, df[["ax", "ay", "az"]].to_numpy())
    r = log.report
    assert (r.n_rows, r.n_used, r.n_nan, r.n_duplicates, r.n_out_of_order, r.gaps) == (400, 400, 0, 0, 0, [])
    assert r.rate_hz == pytest.approx(200.0)


def test_columns_and_units_g_and_ms(tmp_path):
    n = 300
    pd.DataFrame({"stamp_ms": np.arange(n) * 5.0, "X": 0.0, "Y": 0.0, "Z": 1.0}).to_csv(
        tmp_path / "g.csv", index=False
    )
    csv = ImuCsvConfig(time_column="stamp_ms", time_unit="ms", accel_columns=["X", "Y", "Z"], accel_unit="g")
    log, _ = read_quiet(tmp_path / "g.csv", csv)
    np.testing.assert_allclose(log.acc[:, 2], 9.80665)
    np.testing.assert_allclose(np.diff(log.t), 0.005, atol=1e-12)


def test_nanosecond_epoch_stamps(tmp_path):
    n = 1000
    t_ns = 1_700_000_000_123_456_789 + np.arange(n, dtype=np.int64) * 5_000_000
    pd.DataFrame({"time": t_ns, "ax": 0.0, "ay": 0.0, "az": 9.8}).to_csv(tmp_path / "ns.csv", index=False)
    csv = ImuCsvConfig(time_unit="ns")
    log, warns = read_quiet(tmp_path / "ns.csv", csv)
    assert warns == []
    assert log.t[0] == pytest.approx(1_700_000_000.123456789, abs=1e-6)
    np.testing.assert_allclose(np.diff(log.t), 0.005, atol=1e-6)
    # read with the wrong unit, the rate is off by 1e9 and the error says which unit fits
    with pytest.raises(ImuDataError, match=r"time_unit = 'ns'.*differs|measured sample rate"):
        read_imu_csv(tmp_path / "ns.csv", ImuCsvConfig(time_unit="s"))
    with pytest.raises(ImuDataError, match="with imu_csv.time_unit = 'ns' it would be 200 Hz"):
        read_imu_csv(tmp_path / "ns.csv", ImuCsvConfig(time_unit="us"))


def test_wrong_rate_is_rejected_naming_both_rates(tmp_path):
    write_imu(tmp_path / "imu100.csv", fs=100.0)
    with pytest.raises(
        ImuDataError, match=r"measured sample rate 100 Hz differs from imu.sample_rate = 200 Hz"
    ):
        read_imu_csv(tmp_path / "imu100.csv")
    log = read_imu_csv(tmp_path / "imu100.csv", imu_cfg=ImuConfig(sample_rate=100.0))
    assert log.report.rate_hz == pytest.approx(100.0)
    # within the tolerance (5 % off, tolerance 10 %) it is accepted
    write_imu(tmp_path / "imu210.csv", fs=210.0)
    assert read_imu_csv(tmp_path / "imu210.csv").report.rate_hz == pytest.approx(210.0)


def test_small_reordering_is_sorted_with_a_warning(tmp_path):
    df = write_imu(tmp_path / "imu.csv")
    df.iloc[[10, 11]] = df.iloc[[11, 10]].to_numpy()
    df.iloc[[200, 201]] = df.iloc[[201, 200]].to_numpy()
    df.to_csv(tmp_path / "swapped.csv", index=False)
    log, warns = read_quiet(tmp_path / "swapped.csv")
    assert log.report.n_out_of_order == 2
    assert any("out of order" in w for w in warns)
    ref = df.sort_values("time")
    np.testing.assert_array_equal(log.t, ref.time.to_numpy())
    np.testing.assert_array_equal(log.acc, ref[["ax", "ay", "az"]].to_numpy())


def test_large_jump_back_is_an_error(tmp_path):
    a = write_imu(tmp_path / "a.csv")
    pd.concat([a, a]).to_csv(tmp_path / "twice.csv", index=False)
    with pytest.raises(ImuDataError, match=r"twice.csv: time goes back by 1.995 s at data row 400"):
        read_imu_csv(tmp_path / "twice.csv")


def test_duplicated_stamps_keep_the_first(tmp_path):
    df = write_imu(tmp_path / "imu.csv")
    dup = pd.concat(
        [df.iloc[:50], df.iloc[49:50], df.iloc[50:120], df.iloc[119:120].assign(ax=5.0), df.iloc[120:]]
    )
    dup.to_csv(tmp_path / "dup.csv", index=False)
    log, warns = read_quiet(tmp_path / "dup.csv")
    assert (log.report.n_duplicates, log.report.n_duplicates_differing) == (2, 1)
    assert any("repeat an earlier time stamp (1 with other values)" in w for w in warns)
    np.testing.assert_array_equal(log.acc, df[["ax", "ay", "az"]].to_numpy())


def test_gaps_are_reported(tmp_path):
    df = write_imu(tmp_path / "imu.csv")
    df.loc[df.index >= 150, "time"] += 0.3
    df.to_csv(tmp_path / "gap.csv", index=False)
    log, warns = read_quiet(tmp_path / "gap.csv")
    assert len(log.report.gaps) == 1
    a, b = log.report.gaps[0]
    assert a == pytest.approx(149 / 200) and b - a == pytest.approx(0.305)
    assert any("1 gap(s)" in w and "0.305 s" in w for w in warns)
    assert log.report.rate_hz == pytest.approx(200.0)  # the median step ignores the gap


def test_nan_rows_are_dropped_and_counted(tmp_path):
    df = write_imu(tmp_path / "imu.csv")
    df = df.astype({"ay": object})
    df.loc[[5, 77], "ax"] = np.nan
    df.loc[300, "ay"] = "garbage"
    df.to_csv(tmp_path / "nan.csv", index=False)
    log, warns = read_quiet(tmp_path / "nan.csv")
    assert log.report.n_nan == 3 and len(log) == 397
    assert any("dropped 3 rows with NaN" in w and "first at data row 5" in w for w in warns)
    assert np.all(np.isfinite(log.acc))
    df.loc[:250, "az"] = np.nan  # rows 0-250 (251) + row 300 = 252 rows
    df.to_csv(tmp_path / "mostly_nan.csv", index=False)
    with pytest.raises(ImuDataError, match=r"252 of 400 rows have NaN"):
        read_imu_csv(tmp_path / "mostly_nan.csv")


def test_missing_file_column_and_empty_file(tmp_path):
    with pytest.raises(InputFileError, match="nope.csv does not exist"):
        read_imu_csv(tmp_path / "nope.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(InputFileError, match="empty"):
        read_imu_csv(tmp_path / "empty.csv")
    (tmp_path / "header.csv").write_text("time,ax,ay,az\n")
    with pytest.raises(InputFileError, match="no data rows"):
        read_imu_csv(tmp_path / "header.csv")
    write_imu(tmp_path / "imu.csv")
    with pytest.raises(
        ImuDataError,
        match=r"column 'acc_z' not found \(set imu_csv.accel_columns; the file has "
        r"columns 'time', 'ax', 'ay', 'az'\)",
    ):
        read_imu_csv(tmp_path / "imu.csv", ImuCsvConfig(accel_columns=["ax", "ay", "acc_z"]))
    with pytest.raises(ImuDataError, match="column 'stamp' not found"):
        read_imu_csv(tmp_path / "imu.csv", ImuCsvConfig(time_column="stamp"))


def test_speed_csv_mean_of_absolute_wheels_interpolated(tmp_path):
    write_imu(tmp_path / "imu.csv", n=200)  # 0 .. 0.995 s
    pd.DataFrame({"time": [0.0, 0.5, 1.0], "velL": [-0.2, 0.4, 0.4], "velR": [0.2, 0.2, -0.6]}).to_csv(
        tmp_path / "pro.csv", index=False
    )
    cfg = Config().replace(imu_csv={"speed_columns": ["velL", "velR"]})
    sl = read_speed_csv(tmp_path / "pro.csv", cfg.imu_csv)
    np.testing.assert_allclose(sl.v, [0.2, 0.3, 0.5])
    run = load_imu_run(tmp_path / "imu.csv", tmp_path / "pro.csv", cfg)
    assert run.speed[0] == pytest.approx(0.2)
    assert run.speed[50] == pytest.approx(0.25)  # t = 0.25 s: halfway between 0.2 and 0.3
    assert run.speed[150] == pytest.approx(0.4)  # t = 0.75 s
    with pytest.raises(ImuDataError, match="column 'v' not found"):
        read_speed_csv(tmp_path / "pro.csv")
    pd.DataFrame({"time": [50.0, 60.0], "v": [0.1, 0.1]}).to_csv(tmp_path / "far.csv", index=False)
    with pytest.raises(ImuDataError, match="no overlap"):
        load_imu_run(tmp_path / "imu.csv", tmp_path / "far.csv")
    pd.DataFrame({"time": [0.0, 0.2], "v": [0.1, 0.1]}).to_csv(tmp_path / "short.csv", index=False)
    write_imu(tmp_path / "long.csv", n=600)
    with pytest.warns(ImuDataWarning, match="held at its end values"):
        load_imu_run(tmp_path / "long.csv", tmp_path / "short.csv")


def test_borealtc_runs_read_cleanly_with_the_documented_options():
    if not BOREALTC.is_dir():
        pytest.skip(f"BorealTC data not found at {BOREALTC} (set ROUGHSENSE_BOREALTC)")
    cfg = load_config(REPO / "configs" / "borealtc.yaml")
    runs = sorted(BOREALTC.glob("*/imu_*.csv"))
    assert runs
    for f in runs:
        with warnings.catch_warnings():
            warnings.simplefilter("error", ImuDataWarning)  # BorealTC logs are clean: no repair needed
            run = load_imu_run(f, f.with_name(f.name.replace("imu_", "pro_")), cfg)
        assert run.imu.report.rate_hz == pytest.approx(100.0, rel=1e-6)
        assert np.median(run.acc[:, 2]) == pytest.approx(9.8, abs=0.3)  # gravity on +z
        assert np.all(np.isfinite(run.speed)) and np.all(run.speed >= 0) and run.speed.max() < 1.0
        raw = pd.read_csv(f.with_name(f.name.replace("imu_", "pro_")))
        i = len(run.t) // 2
        v_ref = np.interp(run.t[i], raw.time, (raw.velL.abs() + raw.velR.abs()) / 2)
        assert run.speed[i] == pytest.approx(v_ref)
    with pytest.raises(ImuDataError, match="measured sample rate 100 Hz"):
        read_imu_csv(runs[0], cfg.imu_csv, ImuConfig())  # the Leo Rover's 200 Hz default
