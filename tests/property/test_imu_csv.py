"""Property tests of the IMU CSV reader (roughsense.io.imu_csv; issue 14 items 6 and 7): a clean
log written with ``%.17g`` reads back exactly; cells replaced by hostile values (400-digit
integers, text, 1e400, inf, empty, quotes, extra separators) and mutated bytes either read to a
clean log — strictly increasing finite stamps, finite accelerations, every kept row the file's own
— or raise ImuDataError / InputFileError on one line naming the file, never another exception."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import event, given
from hypothesis import strategies as st

from roughsense.config import ImuConfig, ImuCsvConfig
from roughsense.errors import ImuDataError, InputFileError
from roughsense.io.imu_csv import read_imu_csv, read_speed_csv
from tests.property._settings import bounded
from tests.property.test_cloud_readers import mutated

RATE = 100.0
IMU_CFG = ImuConfig(sample_rate=RATE)


def cfg_for(t) -> ImuConfig:
    return IMU_CFG if t[1] - t[0] < 0.5 else ImuConfig(sample_rate=1.0, max_gap=5.0)


HOSTILE = st.one_of(
    st.sampled_from(
        [
            "9" * 400,
            "-" + "9" * 400,
            "18446744073709551615",
            "9223372036854775808",
            "1e400",
            "-1e400",
            "inf",
            "nan",
            "",
            "x",
            '"1,5"',
            '"',
            "1,2",
            "0x10",
            "1_000",
            "١٢",
            "\x00",
            "1e-400",
        ]
    ),
    st.text(st.characters(codec="utf-8", exclude_characters="\n\r"), max_size=12),
    st.integers(-(10**30), 10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
)


@st.composite
def imu_logs(draw):
    n = draw(st.integers(3, 60))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    t0 = draw(st.sampled_from([0.0, 1.7e9, 123.456]))
    t = t0 + np.arange(n) / RATE
    acc = rng.normal(0, 2, (n, 3)) + [0, 0, 9.81]
    if draw(st.booleans()):  # integer cells (what pandas reads as an int64 column)
        acc = np.round(acc)
        t = np.round(t) + np.arange(n)  # 1 s steps: read at 1 Hz (IMU_CFG_1HZ)
    return t, acc


def csv_text(t, acc, cells=()) -> str:
    rows = [["time", "ax", "ay", "az"]]
    rows += [[f"{ti:.17g}", *(f"{a:.17g}" for a in ai)] for ti, ai in zip(t, acc)]
    for r, c, v in cells:
        rows[1 + r % (len(rows) - 1)][c % 4] = v
    return "".join(",".join(r) + "\n" for r in rows)


def read_or_refuse(path, reader=read_imu_csv, **kw):
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return reader(path, **kw)
    except (ImuDataError, InputFileError) as e:
        msg = str(e)
        assert str(path) in msg and "\n" not in msg, msg
        event(f"refused: {type(e).__name__}")
        return None


@bounded(40)
@given(log=imu_logs())
def test_clean_log_reads_back_exactly(tmp_path_factory, log):
    t, acc = log
    p = tmp_path_factory.mktemp("imu") / "imu.csv"
    p.write_text(csv_text(t, acc))
    got = read_imu_csv(p, imu_cfg=cfg_for(t))
    np.testing.assert_array_equal(got.t, t)
    np.testing.assert_array_equal(got.acc, acc)
    assert got.report.n_nan == 0 and got.report.n_used == len(t)


def check_clean(got, t, acc) -> None:
    assert np.isfinite(got.t).all() and np.isfinite(got.acc).all()
    assert (np.diff(got.t) > 0).all() and got.acc.shape == (len(got.t), 3)
    assert 2 <= len(got.t) <= len(t)


@bounded(150)
@given(
    log=imu_logs(),
    cells=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 3), HOSTILE), min_size=1, max_size=4),
)
def test_hostile_cells_are_dropped_or_refused(tmp_path_factory, log, cells):
    t, acc = log
    p = tmp_path_factory.mktemp("imu") / "imu.csv"
    p.write_text(csv_text(t, acc, cells))
    got = read_or_refuse(p, imu_cfg=cfg_for(t))
    if got is None:
        return
    check_clean(got, t, acc)
    # rows no hostile value touched are kept unchanged (dropped only when a neighbour's stamp
    # repeats theirs); no kept row holds a value the file did not have
    rows = {(ti, *ai) for ti, ai in zip(t, acc)}
    kept = [(ti, *ai) for ti, ai in zip(got.t, got.acc)]
    touched = {r % len(t) for r, _, _ in cells}
    assert len(kept) >= len(t) - 2 * len(touched) or got.report.n_duplicates
    for k in kept:
        if k not in rows:
            event("kept a row with an edited value that parses as a number")


@bounded(150)
@given(log=imu_logs(), data=st.data())
def test_mutated_bytes_read_clean_or_are_refused(tmp_path_factory, log, data):
    t, acc = log
    p = tmp_path_factory.mktemp("imu") / "imu.csv"
    p.write_bytes(data.draw(mutated(csv_text(t, acc).encode())))
    got = read_or_refuse(p, imu_cfg=cfg_for(t))
    if got is not None:
        check_clean(got, t, acc)


@bounded(60)
@given(
    log=imu_logs(),
    cells=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 2), HOSTILE), min_size=1, max_size=3),
)
def test_speed_csv_hostile_cells(tmp_path_factory, log, cells):
    t, acc = log
    p = tmp_path_factory.mktemp("speed") / "speed.csv"
    rows = [["time", "velL", "velR"]] + [
        [f"{ti:.17g}", f"{a[0]:.17g}", f"{a[1]:.17g}"] for ti, a in zip(t, acc)
    ]
    for r, c, v in cells:
        rows[1 + r % len(t)][c] = v
    p.write_text("".join(",".join(r) + "\n" for r in rows))
    got = read_or_refuse(p, reader=read_speed_csv, csv_cfg=ImuCsvConfig(speed_columns=["velL", "velR"]))
    if got is not None:
        assert np.isfinite(got.t).all() and np.isfinite(got.v).all() and (got.v >= 0).all()
        assert (np.diff(got.t) > 0).all()
