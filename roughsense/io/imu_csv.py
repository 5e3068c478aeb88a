"""IMU and speed logs from CSV files (column names and units from ``cfg.imu_csv``).

IMU CSV: a time column (``imu_csv.time_column``, in s / ms / us / ns) and three acceleration columns
(``imu_csv.accel_columns``, in m/s^2 or g, gravity included as measured). Speed CSV: a time column
and one or more speed columns (m/s) whose absolute values are averaged (left/right wheels).

BorealTC (``configs/borealtc.yaml``): ``imu_XX.csv`` = ``time,wx,wy,wz,ax,ay,az`` (s, m/s^2, 100 Hz,
gravity on +z) and ``pro_XX.csv`` = ``time,curL,curR,velL,velR`` (s, A, m/s, about 6.5 Hz); speed =
mean of |velL| and |velR| interpolated to the IMU stamps.

What is checked, and what happens (a :class:`CsvReport` lists it all; every repair is also a
:class:`ImuDataWarning`):

=========================== ======================================================================
missing file / empty file   :class:`~roughsense.errors.InputFileError`
missing column              :class:`~roughsense.errors.ImuDataError` naming the column and the ones present
NaN / non-numeric cells     rows dropped and counted; more than half of the rows: ImuDataError
stamps out of order         small reorderings (backwards by at most ``imu.max_gap``) are sorted;
                            a larger jump back (two logs concatenated, a clock reset): ImuDataError
duplicated stamps           the first row of each stamp is kept, the others are counted and dropped
gaps > ``imu.max_gap``      reported; the scorer restarts its filter and window after each
sample rate off by more     ImuDataError: the notch bands would be designed at the wrong rate
than ``imu.rate_tolerance`` (hint given when ``imu_csv.time_unit`` is the likely cause)
speed log not covering      the speed is held at its end values (warned when more than 1 s is not
the IMU log                 covered); no overlap at all: ImuDataError
=========================== ======================================================================
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from roughsense.errors import ImuDataError, InputFileError

TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
ACCEL_SCALE = {"m/s^2": 1.0, "g": 9.80665}
MAX_NAN_FRACTION = 0.5  # more rows unusable than this: the columns or units are wrong, not a few bad samples
SPEED_HOLD_WARN = 1.0  # s of IMU log beyond the speed log's ends before a warning


class ImuDataWarning(UserWarning):
    """IMU or speed data were repaired (rows dropped, sorted, de-duplicated) or have gaps."""


@dataclass
class CsvReport:
    """What a reader found in one CSV file and what it did about it."""

    path: str
    kind: str  # "imu" or "speed"
    n_rows: int = 0  # data rows in the file
    n_used: int = 0  # rows returned
    n_nan: int = 0  # rows dropped for NaN / non-numeric values
    n_duplicates: int = 0  # rows dropped for a repeated stamp
    n_duplicates_differing: int = 0  # ... of which had other values than the kept row
    n_out_of_order: int = 0  # backward steps repaired by sorting
    gaps: list = field(default_factory=list)  # [(t_before, t_after)] [s] steps longer than max_gap
    rate_hz: float = float("nan")  # measured: 1 / median step
    nominal_rate_hz: float | None = None
    t_start: float = float("nan")
    t_end: float = float("nan")
    warnings: list = field(default_factory=list)

    def summary(self) -> str:
        s = (
            f"{self.path}: {self.n_used} of {self.n_rows} rows, {self.t_start:.3f}-{self.t_end:.3f} s, "
            f"{self.rate_hz:.4g} Hz"
        )
        if self.nominal_rate_hz:
            s += f" (configured {self.nominal_rate_hz:g} Hz)"
        extras = [
            f"{n} {what}"
            for n, what in [
                (self.n_nan, "NaN rows dropped"),
                (self.n_duplicates, "duplicates dropped"),
                (self.n_out_of_order, "out-of-order stamps sorted"),
                (len(self.gaps), "gaps"),
            ]
            if n
        ]
        return s + (": " + ", ".join(extras) if extras else "")

    def _warn(self, msg: str) -> None:
        self.warnings.append(msg)
        warnings.warn(msg, ImuDataWarning, stacklevel=4)


@dataclass(frozen=True)
class ImuLog:
    """A cleaned IMU log: ``t`` (n,) [s] strictly increasing, ``acc`` (n, 3) [m/s^2]."""

    t: np.ndarray
    acc: np.ndarray
    report: CsvReport

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class SpeedLog:
    """A cleaned speed log: ``t`` (m,) [s] strictly increasing, ``v`` (m,) [m/s] >= 0."""

    t: np.ndarray
    v: np.ndarray
    report: CsvReport


@dataclass(frozen=True)
class ImuRun:
    """An IMU log with the speed at each IMU stamp [m/s] (``speed_log`` None if the speed is constant)."""

    imu: ImuLog
    speed: np.ndarray
    speed_log: SpeedLog | None = None

    @property
    def t(self) -> np.ndarray:
        return self.imu.t

    @property
    def acc(self) -> np.ndarray:
        return self.imu.acc


def _read_table(path, kind: str):
    import pandas as pd

    p = Path(path)
    if not p.is_file():
        raise InputFileError(f"{kind} CSV file {p} does not exist")
    try:
        # floats exactly as written: pandas 3 parses them round-trip by default (and deprecates the
        # option), pandas 2 needs it asked for
        exact = {} if int(pd.__version__.split(".")[0]) >= 3 else {"float_precision": "round_trip"}
        df = pd.read_csv(p, skipinitialspace=True, **exact)
    except pd.errors.EmptyDataError:
        raise InputFileError(f"{kind} CSV file {p} is empty") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as e:
        raise InputFileError(
            f"{kind} CSV file {p} cannot be parsed as CSV: {str(e).splitlines()[0]}"
        ) from None
    df.columns = [str(c).strip() for c in df.columns]
    if len(df) == 0:
        raise InputFileError(f"{kind} CSV file {p} has a header but no data rows")
    return df


def _require(df, cols, path, key: str):
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise ImuDataError(
            f"{path}: column {', '.join(map(repr, missing))} not found (set {key}; the file has "
            f"columns {', '.join(map(repr, df.columns))})"
        )


def _to_seconds(col, unit: str) -> np.ndarray:
    import pandas as pd

    scale = TIME_SCALE[unit]
    if pd.api.types.is_signed_integer_dtype(col.dtype):
        x = col.to_numpy(dtype=np.int64)
        per = round(1.0 / scale)
        return (x // per).astype(np.float64) + (x % per).astype(np.float64) * scale  # exact for int ns epochs
    # unsigned 64-bit (a cell past 2**63, which int64 would wrap to a negative stamp) and text
    # columns go through floats
    return _numeric(col) * scale


def _numeric(col) -> np.ndarray:
    """A column as float64: cells that are not numbers are NaN (dropped and counted by
    :func:`_clean`), and so are numbers too large for a float (a 400-digit integer is inf)."""
    import pandas as pd

    try:
        return pd.to_numeric(col, errors="coerce").to_numpy(dtype=np.float64)
    except (OverflowError, ValueError, TypeError):  # an integer cell beyond float range
        return np.array([_cell(v) for v in col], dtype=np.float64)


def _cell(v) -> float:
    try:
        return float(v)
    except (ValueError, TypeError, OverflowError):
        return math.nan


def _clean(t: np.ndarray, values: np.ndarray, rep: CsvReport, max_gap: float, what: str):
    """Drop NaN rows, sort small reorderings, drop duplicated stamps, list gaps. Returns (t, values)."""
    n = t.shape[0]
    ok = np.isfinite(t) & np.all(np.isfinite(values), axis=1)
    rep.n_nan = int(n - ok.sum())
    if rep.n_nan:
        if rep.n_nan > MAX_NAN_FRACTION * n or ok.sum() < 2:
            raise ImuDataError(
                f"{rep.path}: {rep.n_nan} of {n} rows have NaN or non-numeric {what} values "
                "(wrong columns or a corrupt file?)"
            )
        first = int(np.flatnonzero(~ok)[0])
        rep._warn(
            f"{rep.path}: dropped {rep.n_nan} rows with NaN or non-numeric values (first at data row {first})"
        )
        t, values = t[ok], values[ok]
    if t.shape[0] < 2:
        raise ImuDataError(f"{rep.path}: only {t.shape[0]} usable row(s); at least 2 are needed")
    d = np.diff(t)
    back = np.flatnonzero(d < 0)
    if back.size:
        worst = int(back[np.argmin(d[back])])
        if -d[worst] > max_gap:
            raise ImuDataError(
                f"{rep.path}: time goes back by {-d[worst]:.6g} s at data row {worst + 1} "
                f"(t = {t[worst]:.6f} -> {t[worst + 1]:.6f} s): two logs concatenated or a clock "
                "reset? Split the file; only reorderings within imu.max_gap are sorted"
            )
        rep.n_out_of_order = int(back.size)
        order = np.argsort(t, kind="stable")
        t, values = t[order], values[order]
        rep._warn(
            f"{rep.path}: {back.size} time stamps out of order (at most {-d[worst]:.3g} s back); sorted"
        )
    dup = np.concatenate([[False], np.diff(t) == 0])
    if dup.any():
        prev_idx = np.maximum.accumulate(np.where(~dup, np.arange(t.shape[0]), 0))
        differing = int(np.any(values[dup] != values[prev_idx[dup]], axis=1).sum())
        rep.n_duplicates = int(dup.sum())
        rep.n_duplicates_differing = differing
        rep._warn(
            f"{rep.path}: {rep.n_duplicates} rows repeat an earlier time stamp ({differing} with other "
            "values); kept the first row of each stamp"
        )
        t, values = t[~dup], values[~dup]
    if t.shape[0] < 2:
        raise ImuDataError(f"{rep.path}: only {t.shape[0]} distinct time stamp(s); at least 2 are needed")
    d = np.diff(t)
    gi = np.flatnonzero(d > max_gap)
    rep.gaps = [(float(t[i]), float(t[i + 1])) for i in gi]
    rep.rate_hz = float(1.0 / np.median(d))
    rep.t_start, rep.t_end = float(t[0]), float(t[-1])
    rep.n_used = int(t.shape[0])
    return t, values


def read_imu_csv(path: str | os.PathLike, csv_cfg=None, imu_cfg=None) -> ImuLog:
    """Read, check and clean an IMU CSV file (columns and units from ``csv_cfg``; rate and gap
    limits from ``imu_cfg``). Raises ImuDataError / InputFileError; warns ImuDataWarning on repairs."""
    from roughsense.config import ImuConfig, ImuCsvConfig

    csv_cfg = csv_cfg or ImuCsvConfig()
    imu_cfg = imu_cfg or ImuConfig()
    df = _read_table(path, "IMU")
    cols = list(csv_cfg.accel_columns)
    if len(cols) != 3:
        raise ImuDataError(f"imu_csv.accel_columns = {cols!r}: expected three column names (x, y, z)")
    _require(df, [csv_cfg.time_column], path, "imu_csv.time_column")
    _require(df, cols, path, "imu_csv.accel_columns")

    rep = CsvReport(path=str(path), kind="imu", n_rows=len(df), nominal_rate_hz=float(imu_cfg.sample_rate))
    t = _to_seconds(df[csv_cfg.time_column], csv_cfg.time_unit)
    acc = np.column_stack([_numeric(df[c]) for c in cols])
    acc *= ACCEL_SCALE[csv_cfg.accel_unit]
    t, acc = _clean(t, acc, rep, imu_cfg.max_gap, "time or acceleration")
    nominal = float(imu_cfg.sample_rate)
    dev = rep.rate_hz / nominal - 1.0
    if abs(dev) > imu_cfg.rate_tolerance:
        hint = ""
        for unit, sc in TIME_SCALE.items():
            alt = rep.rate_hz * TIME_SCALE[csv_cfg.time_unit] / sc
            if unit != csv_cfg.time_unit and abs(alt / nominal - 1.0) <= imu_cfg.rate_tolerance:
                hint = f"; with imu_csv.time_unit = '{unit}' it would be {alt:.4g} Hz"
        raise ImuDataError(
            f"{path}: measured sample rate {rep.rate_hz:.4g} Hz differs from imu.sample_rate = "
            f"{nominal:g} Hz by {100 * dev:+.0f} % (limit imu.rate_tolerance = "
            f"{100 * imu_cfg.rate_tolerance:g} %): set imu.sample_rate (BorealTC: configs/borealtc.yaml)"
            f" or check imu_csv.time_unit = '{csv_cfg.time_unit}'{hint}"
        )
    if rep.gaps:
        longest = max(rep.gaps, key=lambda g: g[1] - g[0])
        rep._warn(
            f"{path}: {len(rep.gaps)} gap(s) longer than imu.max_gap = {imu_cfg.max_gap:g} s (longest "
            f"{longest[1] - longest[0]:.3g} s at t = {longest[0]:.3f} s); the filter restarts after each"
        )
    return ImuLog(t=t, acc=np.ascontiguousarray(acc), report=rep)


def read_speed_csv(path: str | os.PathLike, csv_cfg=None, max_gap: float = math.inf) -> SpeedLog:
    """Read a speed CSV: the mean of the absolute values of ``imu_csv.speed_columns`` [m/s]."""
    from roughsense.config import ImuCsvConfig

    csv_cfg = csv_cfg or ImuCsvConfig()
    df = _read_table(path, "speed")
    cols = list(csv_cfg.speed_columns)
    if not cols:
        raise ImuDataError("imu_csv.speed_columns is empty: name at least one speed column")
    _require(df, [csv_cfg.speed_time_column], path, "imu_csv.speed_time_column")
    _require(df, cols, path, "imu_csv.speed_columns")

    rep = CsvReport(path=str(path), kind="speed", n_rows=len(df))
    t = _to_seconds(df[csv_cfg.speed_time_column], csv_cfg.speed_time_unit)
    vals = np.column_stack([_numeric(df[c]) for c in cols])
    t, vals = _clean(t, vals, rep, max_gap, "time or speed")
    return SpeedLog(t=t, v=np.abs(vals).mean(axis=1), report=rep)


def speed_for(imu: ImuLog, speed: SpeedLog) -> np.ndarray:
    """The speed log interpolated to the IMU stamps (held at its ends), with coverage checks."""
    from roughsense.core.vibration import speed_at

    if speed.t[-1] < imu.t[0] or speed.t[0] > imu.t[-1]:
        raise ImuDataError(
            f"{speed.report.path} covers {speed.t[0]:.3f}-{speed.t[-1]:.3f} s but "
            f"{imu.report.path} covers {imu.t[0]:.3f}-{imu.t[-1]:.3f} s: no overlap (different "
            "clocks or time units? see imu_csv.time_unit / imu_csv.speed_time_unit)"
        )
    before, after = speed.t[0] - imu.t[0], imu.t[-1] - speed.t[-1]
    if max(before, after) > SPEED_HOLD_WARN:
        msg = (
            f"{speed.report.path} covers {speed.t[0]:.3f}-{speed.t[-1]:.3f} s, the IMU log "
            f"{imu.t[0]:.3f}-{imu.t[-1]:.3f} s: the speed is held at its end values outside"
        )
        speed.report._warn(msg)
    return speed_at(imu.t, speed.t, speed.v)


def load_imu_run(imu_path, speed_path=None, cfg=None, constant_speed: float | None = None) -> ImuRun:
    """IMU log plus speed at its stamps: from ``speed_path`` (a speed CSV) or a constant [m/s]."""
    from roughsense.config import Config

    cfg = cfg or Config()
    imu = read_imu_csv(imu_path, cfg.imu_csv, cfg.imu)
    if speed_path is not None:
        sl = read_speed_csv(speed_path, cfg.imu_csv)
        return ImuRun(imu=imu, speed=speed_for(imu, sl), speed_log=sl)
    v = 1.0 if constant_speed is None else float(constant_speed)
    if not (math.isfinite(v) and v >= 0):
        raise ImuDataError(f"constant speed {constant_speed!r}: expected a number >= 0 m/s")
    return ImuRun(imu=imu, speed=np.full(len(imu), v))


__all__ = [
    "ImuDataWarning",
    "CsvReport",
    "ImuLog",
    "SpeedLog",
    "ImuRun",
    "read_imu_csv",
    "read_speed_csv",
    "speed_for",
    "load_imu_run",
    "TIME_SCALE",
    "ACCEL_SCALE",
]
