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
