"""Regression tests of the reader bugs the property tests and the fuzzers found (issue 14 items 1
and 6), each case the smallest one Hypothesis / atheris shrank to."""

from __future__ import annotations

import numpy as np
import pytest

from roughsense.errors import InputFileError
from roughsense.io.clouds import read_cloud

PLY_ASCII = (
    b"ply\nformat ascii 1.0\nelement vertex 2\nproperty double x\nproperty double y\n"
    b"property double z\nend_header\n99 -99 -99\n-27.375 99 99\n"
)


@pytest.mark.parametrize(
    "suffix,data",
    [
        ("ply", PLY_ASCII),
        (
            "pcd",
            b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\n"
            b"POINTS 2\nDATA ascii\n99 -99 -99\n-27.375 99 99\n",
        ),
    ],
)
def test_ascii_cloud_cut_inside_its_last_number_is_refused(tmp_path, suffix, data):
    """Cut one byte short, '99' read as '9' with exit 0 (found by the structural-damage property)."""
    whole = tmp_path / f"whole.{suffix}"
    whole.write_bytes(data)
    np.testing.assert_array_equal(read_cloud(whole).points, [[99, -99, -99], [-27.375, 99, 99]])
    cut = tmp_path / f"cut.{suffix}"
    cut.write_bytes(data[:-2])
    with pytest.raises(InputFileError, match=r"cut\.\S+: truncated ASCII .*does not end with a newline"):
        read_cloud(cut)
    # a complete file whose last row ends with a space (no newline) is whole: read as it is
    spaced = tmp_path / f"spaced.{suffix}"
    spaced.write_bytes(data[:-1] + b" ")
    assert read_cloud(spaced).n_read == 2


def _imu_csv(path, cell_row: int, col: int, value: str, n: int = 50):
    # integer cells: pandas reads such a column as int64 until the long cell makes it text
    rows = [["time", "ax", "ay", "az"]] + [[f"{i / 100:.2f}", "1", "-2", "10"] for i in range(n)]
    rows[1 + cell_row][col] = value
    path.write_text("".join(",".join(r) + "\n" for r in rows))
    return path


@pytest.mark.parametrize("col", [0, 1, 3])
def test_imu_csv_400_digit_integer_cell_is_a_dropped_row_not_a_traceback(tmp_path, col):
    """A 400-digit integer (time or acceleration) was an OverflowError traceback: it is a cell that
    is not a usable number, dropped and counted with the NaN rows."""
    from roughsense.config import ImuConfig
    from roughsense.io.imu_csv import ImuDataWarning, read_imu_csv

    p = _imu_csv(tmp_path / "imu.csv", 7, col, "9" * 400)
    with pytest.warns(ImuDataWarning, match="dropped 1 rows with NaN or non-numeric values"):
        log = read_imu_csv(p, imu_cfg=ImuConfig(sample_rate=100.0))
    assert len(log) == 49 and 0.07 not in log.t and log.report.n_nan == 1
    np.testing.assert_array_equal(log.acc[0], [1, -2, 10])


def test_imu_csv_stamp_past_int64_is_not_wrapped_to_a_negative_time(tmp_path):
    """Integer stamps (ns) with one cell of 2**64 - 1: pandas reads the column as uint64, which the
    reader cast to int64 (-1 ns: "time goes back by 2 s"); now the stamp is read as the number it is."""
    from roughsense.config import ImuConfig, ImuCsvConfig
    from roughsense.errors import ImuDataError
    from roughsense.io.imu_csv import read_imu_csv

    rows = ["time,ax,ay,az"] + [f"{10**9 + i * 10_000_000},0,0,9.8" for i in range(50)]
    rows[5] = "18446744073709551615,0,0,9.8"
    p = tmp_path / "imu.csv"
    p.write_text("\n".join(rows) + "\n")
    cfg = ImuCsvConfig(time_unit="ns")
    with pytest.raises(
        ImuDataError, match=r"time goes back by 1\.84467e\+10 s at data row 5 \(t = 18446744073\.7"
    ):
        read_imu_csv(p, cfg, ImuConfig(sample_rate=100.0))


@pytest.mark.parametrize(
    "doc,match",
    [
        # OverflowError tracebacks before
        ({"grid": {"resolution": 1e-308}}, r"grid\.resolution = 1e-308 m: the 5\.0 m window alone"),
        ({"grid": {"window": 1e308}}, r"grid\.resolution = 0\.\d+ m: the 1e\+308 m window alone"),
        ({"bag": {"reorder_window": 10**400}}, r"bag\.reorder_window = 1000.*: expected a finite number"),
        # a name with a newline printed on two lines before
        ({"\n": {}}, r"unknown section '\\n' \(known: grid"),
        ({"grid": {"a\nb": 1}}, r"unknown key 'grid\.a\\nb' \(known: "),
    ],
)
def test_config_values_that_overflowed_or_broke_the_line(tmp_path, doc, match):
    import yaml

    from roughsense.config import load_config
    from roughsense.errors import ConfigError

    p = tmp_path / "c.yaml"
    p.write_text(yaml.safe_dump(doc))
    with pytest.raises(ConfigError, match=match) as e:
        load_config(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_pointcloud2_field_name_with_a_newline_keeps_the_error_on_one_line():
    """atheris (pointcloud2 target): a field table without x whose names hold a newline printed a
    two-line PointCloudError."""
    from types import SimpleNamespace

    from roughsense.errors import PointCloudError
    from roughsense.io.ros.pointcloud2 import decode_pointcloud2

    fields = [
        SimpleNamespace(name=nm, offset=4 * k, datatype=7, count=1)
        for k, nm in enumerate(["\x07\n", "y", "z"])
    ]
    msg = SimpleNamespace(
        header=SimpleNamespace(frame_id="f", stamp=SimpleNamespace(sec=0, nanosec=0)),
        height=1,
        width=1,
        fields=fields,
        is_bigendian=False,
        point_step=12,
        row_step=12,
        data=bytes(12),
        is_dense=True,
    )
    with pytest.raises(
        PointCloudError, match=r"^/cloud: no field x in the field table \(fields: \\x07\\n, y, z\)"
    ) as e:
        decode_pointcloud2(msg, source="/cloud")
    assert "\n" not in str(e.value)


def test_config_error_of_a_section_check_names_the_file(tmp_path):
    """atheris (config target): live.cmd_vel_type with a byte changed gave an error without the
    file (the section's own __post_init__ check was re-raised unprefixed)."""
    from roughsense.config import load_config
    from roughsense.errors import ConfigError

    p = tmp_path / "c.yaml"
    p.write_text("live:\n  cmd_vel_type: geometry_msgs?msg/Twist\n")
    with pytest.raises(
        ConfigError, match=rf"^{p}: live\.cmd_vel_type = 'geometry_msgs\?msg/Twist': expected one of"
    ):
        load_config(p)


# ----------------------------------------------------------------------------------- LAZ (lazrs)
def _laz(tmp_path, edit) -> tuple:
    """A small LAZ written by our writer, then ``edit(bytearray, start)`` applied (``start``: its
    offset to the point data, where the chunk-table offset is)."""
    import struct

    from roughsense.io.las import write_las

    rng = np.random.default_rng(0)
    src = write_las(tmp_path / "src.laz", np.round(rng.uniform(-50, 50, (200, 3)), 3))
    data = bytearray(src.read_bytes())
    start = struct.unpack_from("<I", data, 96)[0]
    edit(data, start)
    p = tmp_path / "damaged.laz"
    p.write_bytes(bytes(data))
    return p


def _read_las_in_a_subprocess(p) -> tuple[int, str]:
    """read_las in a child process: a regression here aborts (SIGABRT) instead of raising."""
    import subprocess
    import sys

    code = (
        "import sys\nfrom roughsense.io.las import read_las\nfrom roughsense.errors import InputFileError\n"
        f"try:\n    read_las({str(p)!r})\nexcept InputFileError as e:\n    print(e)\n    sys.exit(2)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return r.returncode, r.stdout.strip()


def test_laz_chunk_table_count_damaged_is_refused_not_a_process_abort(tmp_path):
    """The LAZ chunk table's entry count overwritten (a flipped bit of its offset does the same):
    lazrs allocated ~43 GB for it and aborted the process (SIGABRT, no message)."""
    import struct

    def edit(data, start):
        table = struct.unpack_from("<q", data, start)[0]
        struct.pack_into("<I", data, table + 4, 0xA0000000)

    code, out = _read_las_in_a_subprocess(_laz(tmp_path, edit))
    assert code == 2, (code, out)
    assert "damaged.laz: damaged LAZ file: its chunk table lists 2684354560 chunks, expected 1 to 2" in out


@pytest.mark.parametrize(
    "edit,match",
    [
        # the chunk-table offset pointing past the end
        (
            lambda d, s: d.__setitem__(slice(s, s + 8), (2**40).to_bytes(8, "little")),
            "its chunk table is at byte 1099511627776",
        ),
        # the point count (LAS 1.4, bytes 247-254) with bit 33 set: read_las allocated 192 GiB first
        (
            lambda d, s: d.__setitem__(251, d[251] | 2),
            r"8589934792 points declared, but its 1 chunks of 50000 points",
        ),
        # the LASzip item size 30 -> 26 and the item count 1 -> 0: lazrs panics (a BaseException)
        (
            lambda d, s: d.__setitem__(s - 4, 26),
            r"could not be read .*PanicException: mid > len|chunk 0 stores layers of 1681 bytes in",
        ),
        (
            lambda d, s: d.__setitem__(s - 8, 0),
            r"could not be read .*PanicException: There should be at least one LazItem",
        ),
    ],
)
def test_damaged_laz_is_a_one_line_input_file_error(tmp_path, edit, match):
    from roughsense.io.las import read_las

    p = _laz(tmp_path, edit)
    with pytest.raises(InputFileError, match=match) as e:
        read_las(p)
    assert str(p) in str(e.value) and "\n" not in str(e.value)


def test_map_of_a_laz_whose_decompressor_panics_prints_one_line(tmp_path, capfd):
    """lazrs printed its panic (under RUST_BACKTRACE a 40-frame backtrace) on stderr above the
    one-line error."""
    from roughsense.cli import main

    p = _laz(tmp_path, lambda d, s: d.__setitem__(s - 8, 0))  # no LASzip item: lazrs panics
    code = main(["map", str(p), "-o", str(tmp_path / "out")])
    _, err = capfd.readouterr()
    assert code == 2
    assert err.count("\n") == 1 and err.startswith(f"error: {p}: points from 0 on could not be read"), err


@pytest.mark.parametrize("suffix", ["las", "laz"])
def test_las_header_counting_millions_of_vlrs_is_refused_at_once(tmp_path, suffix):
    """A flipped bit of the VLR count (byte 103: 2**25 records or more in a 2 KB file) made laspy read
    records for minutes and GBs (found by a fork-per-input bit-flip hunt of read_las)."""
    from roughsense.io.las import read_las, write_las

    src = write_las(tmp_path / f"src.{suffix}", np.round(np.random.default_rng(0).uniform(-5, 5, (50, 3)), 3))
    data = bytearray(src.read_bytes())
    data[103] |= 2
    p = tmp_path / f"d.{suffix}"
    p.write_bytes(bytes(data))
    with pytest.raises(
        InputFileError, match=r"d\.la[sz]: damaged LAS header: it counts 3355443[23] variable-length records"
    ):
        read_las(p)


@pytest.mark.parametrize("count", [99999999991, 2**31, 65537])
def test_pcd_field_count_beyond_a_numpy_record_is_a_one_line_error(tmp_path, count):
    """atheris (cloud_pcd): COUNT 99999999991 was a ValueError traceback from NumPy ('dimension
    does not fit into a C int') while the record type was built."""
    p = tmp_path / "c.pcd"
    p.write_bytes(
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT %d 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\n"
        b"DATA binary\n" % count + bytes(12)
    )
    with pytest.raises(
        InputFileError, match=rf"c\.pcd: PCD field 'x' has COUNT {count}, expected at most 65536"
    ):
        read_cloud(p)


def test_ros2_metadata_with_a_text_message_count_is_a_bag_error(tmp_path):
    """atheris (bag_ros2_metadata): a message count made text in metadata.yaml was a TypeError
    traceback from rosbags' topic list ('int' + 'str')."""
    import re

    from roughsense.errors import BagError
    from roughsense.io.bags import open_bag, ros_messages, write_messages
    from tests.property.test_bags import small_run

    p = write_messages(tmp_path / "run", ros_messages(small_run(), fmt="ros2"), "ros2")
    meta = p / "metadata.yaml"
    text = meta.read_text()
    assert "message_count: 100" in text
    meta.write_text(re.sub(r"message_count: 100\b", "message_count: '1x0'", text))
    with pytest.raises(BagError, match=rf"^cannot read bag {p}( \(ros2-sqlite3\))?: .*TypeError") as e:
        open_bag(p)
    assert "\n" not in str(e.value)


def test_laz_layer_sizes_beyond_the_chunk_are_refused_before_lazrs_allocates_them(tmp_path):
    """atheris (cloud_laz, out of memory): two layer sizes of a point-format-6 chunk set to 2**32 - 1
    made lazrs allocate 8 GB (4.2 GB peak RSS for a 1.7 KB file; an abort where that fails)."""

    def edit(data, start):
        at = start + 8 + 30 + 4 + 4  # chunk 0: table offset, first point (30 bytes), count, layer 0
        data[at : at + 8] = b"\xff" * 8

    code, out = _read_las_in_a_subprocess(_laz(tmp_path, edit))
    assert code == 2, (code, out)
    assert "damaged.laz: damaged LAZ file: chunk 0 stores layers of" in out
