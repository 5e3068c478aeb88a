import numpy as np
import pytest

from roughsense.core.grid import GridGeometry, cell_keys, window_cells


def test_keys_floor_including_negative():
    kx, ky = cell_keys(np.array([0.0, 0.2499, 0.25, -0.01, -0.25, -0.2501]), np.zeros(6), 0.25)
    assert kx.tolist() == [0, 0, 1, -1, -1, -2]


def test_window_is_symmetric_around_rover_cell():
    assert window_cells(5.0, 0.25) == 10
    g = GridGeometry.window_around(1.1, -0.3, 0.25, 5.0)
    assert g.shape == (21, 21)
    # rover cell (4, -2) is the centre
    assert g.index0 == (4 - 10, -2 - 10)
    r, c = g.index_of(1.1, -0.3)
    assert (int(r), int(c)) == (10, 10)


def test_centres_and_extent():
    g = GridGeometry(0.5, (2, -1), (3, 4))
    xc, yc = g.centers()
    assert xc[0, 0] == pytest.approx(1.25) and yc[0, 0] == pytest.approx(-0.25)
    assert g.extent == (1.0, 3.0, -0.5, 1.0)


def test_union_and_slices():
    a = GridGeometry(0.25, (0, 0), (4, 4))
    b = GridGeometry(0.25, (2, 3), (5, 5))
    u = a.union(b)
    assert u.index0 == (0, 0) and u.shape == (8, 7)
    rs, cs = u.slices_of(b)
    assert (rs.start, rs.stop, cs.start, cs.stop) == (3, 8, 2, 7)
    with pytest.raises(ValueError):
        a.slices_of(b)


def test_utm_keys_exact():
    x = np.array([500000.125, 500000.375])
    y = np.array([5000000.01, 5000000.26])
    kx, ky = cell_keys(x, y, 0.25)
    assert kx.tolist() == [2000000, 2000001]
    assert ky.tolist() == [20000000, 20000001]
