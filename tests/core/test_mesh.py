"""The one quad-to-triangle builder: cell squares (flat or on a plane) and their triangles."""

from __future__ import annotations

import numpy as np

from roughsense.core.mesh import cell_quads, quad_triangles


def test_cell_quads_flat_and_on_a_plane():
    q = cell_quads(np.array([1.0, 3.0]), np.array([2.0, 2.0]), np.array([0.5, -1.0]), 0.25)
    assert q.shape == (2, 4, 3)
    np.testing.assert_array_equal(
        q[0], [[0.75, 1.75, 0.5], [1.25, 1.75, 0.5], [1.25, 2.25, 0.5], [0.75, 2.25, 0.5]]
    )
    np.testing.assert_array_equal(q[1, :, 2], -1.0)
    # dz/dx = 2, dz/dy = -1: corners at (-h, -h), (h, -h), (h, h), (-h, h) with h = 0.5
    p = cell_quads(np.array([0.0]), np.array([0.0]), np.array([1.0]), 0.5, np.array([2.0]), np.array([-1.0]))
    np.testing.assert_allclose(
        p[0, :, 2], [1.0 - 1.0 + 0.5, 1.0 + 1.0 + 0.5, 1.0 + 1.0 - 0.5, 1.0 - 1.0 - 0.5]
    )


def test_quad_triangles_two_per_quad():
    q = cell_quads(np.zeros(3), np.arange(3.0), np.zeros(3), 0.5)
    v, t = quad_triangles(q)
    assert v.shape == (12, 3) and v.dtype == np.float64 and t.dtype == np.int32
    np.testing.assert_array_equal(t, [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [8, 9, 10], [8, 10, 11]])
    # counter-clockwise seen from above: every triangle's normal points up
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    assert (np.cross(b - a, c - a)[:, 2] > 0).all()
