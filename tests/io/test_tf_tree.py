"""TF tree lookups (roughsense.io.ros.tf_tree) against 4x4 homogeneous matrices computed independently."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from roughsense.io.ros.tf_tree import IDENTITY, TfTree, apply, compose, inverse


def _random_transform(rng):
    q = Rotation.random(random_state=rng).as_quat()  # (x, y, z, w)
    return tuple(rng.normal(0, 3, 3)) + tuple(q)


def _matrix(tr):
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(tr[3:]).as_matrix()
    m[:3, 3] = tr[:3]
    return m


def test_lookup_through_a_common_ancestor_matches_matrices():
    rng = np.random.default_rng(0)
    # world -> map ; world -> odom -> base_link -> base_footprint
    edges = {
        ("world", "map"): _random_transform(rng),
        ("world", "odom"): _random_transform(rng),
        ("odom", "base_link"): _random_transform(rng),
        ("base_link", "base_footprint"): _random_transform(rng),
    }
    tree = TfTree()
    for (parent, child), tr in edges.items():
        assert tree.set(parent, child, tr, t_ns=0)
    M = {k: _matrix(v) for k, v in edges.items()}
    expect = (
        np.linalg.inv(M["world", "map"])
        @ M["world", "odom"]
        @ M["odom", "base_link"]
        @ M["base_link", "base_footprint"]
    )
    got = tree.lookup("map", "base_footprint")
    np.testing.assert_allclose(_matrix(got), expect, atol=1e-12)
    np.testing.assert_allclose(
        _matrix(tree.lookup("base_footprint", "map")), np.linalg.inv(expect), atol=1e-12
    )
    assert tree.path("map", "base_footprint") == (["base_footprint", "base_link", "odom"], ["map"])
    pts = rng.normal(size=(5, 3))
    np.testing.assert_allclose(apply(got, pts), (expect[:3, :3] @ pts.T).T + expect[:3, 3], atol=1e-12)
    assert tree.lookup("map", "map") == IDENTITY
    assert tree.lookup("map", "elsewhere") is None


def test_compose_inverse_and_rejections():
    rng = np.random.default_rng(1)
    a, b = _random_transform(rng), _random_transform(rng)
    np.testing.assert_allclose(_matrix(compose(a, b)), _matrix(a) @ _matrix(b), atol=1e-12)
    np.testing.assert_allclose(_matrix(inverse(a)), np.linalg.inv(_matrix(a)), atol=1e-12)
    tree = TfTree()
    assert tree.set("map", "odom", IDENTITY, 0)
    assert tree.set("odom", "base", IDENTITY, 0)
    assert not tree.set("base", "map", IDENTITY, 0)  # would close a cycle
    assert not tree.set("map", "x", (0, 0, 0, 0, 0, 0, 0), 0)  # zero quaternion
    assert not tree.set("map", "y", (float("nan"), 0, 0, 0, 0, 0, 1), 0)
    # a non-unit quaternion is normalised
    assert tree.set("map", "z", (0, 0, 0, 0, 0, 0, 2.0), 0) and tree.edges["z"].transform[6] == 1.0
    assert tree.set("odom", "z", IDENTITY, 0) and tree.reparented == [("z", "map", "odom")]
