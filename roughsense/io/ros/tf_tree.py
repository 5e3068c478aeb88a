"""A small TF tree: rigid transforms between named frames, chains resolved through common ancestors.

A transform is a 7-tuple ``(tx, ty, tz, qx, qy, qz, qw)`` that maps points of the *child* frame
into the *parent* frame (the ROS convention of ``TransformStamped`` with ``header.frame_id =
parent``, ``child_frame_id = child``): ``p_parent = R(q) p_child + t``.

The tree keeps the **latest** transform of each edge (no interpolation, no history): a lookup at
the time of a message uses the most recent transform of every edge received so far. This is
causal and what a node calling ``lookupTransform(..., Time(0))`` sees.

    >>> tree = TfTree()
    >>> tree.set("map", "odom", (1, 0, 0, 0, 0, 0, 1), t_ns=0)
    >>> tree.set("odom", "base_footprint", (0, 2, 0, 0, 0, 0, 1), t_ns=0)
    >>> tree.lookup("map", "base_footprint")       # map <- base
    (1.0, 2.0, 0.0, 0.0, 0.0, 0.0, 1.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

Transform = tuple  # (tx, ty, tz, qx, qy, qz, qw)
IDENTITY: Transform = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


def qmul(a, b):
    """Hamilton product of quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def qnormalise(q):
    n = math.sqrt(sum(c * c for c in q))
    if not n > 0 or not math.isfinite(n):
        return None
    return tuple(c / n for c in q)


def qrotate(q, v):
    """Rotate vector v by unit quaternion q."""
    x, y, z, w = q
    vx, vy, vz = v
    # t = 2 q_vec x v ; v' = v + w t + q_vec x t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz), vz + w * tz + (x * ty - y * tx))


def compose(a: Transform, b: Transform) -> Transform:
    """``a ∘ b``: first b, then a (T_ac = T_ab ∘ T_bc)."""
    qa = a[3:]
    r = qrotate(qa, b[:3])
    q = qmul(qa, b[3:])
    return (a[0] + r[0], a[1] + r[1], a[2] + r[2]) + tuple(q)


def inverse(a: Transform) -> Transform:
    qi = (-a[3], -a[4], -a[5], a[6])
    t = qrotate(qi, a[:3])
    return (-t[0], -t[1], -t[2]) + qi


def rotation_matrix(q) -> np.ndarray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def apply(a: Transform, points: np.ndarray) -> np.ndarray:
    """Transform (n, 3) points of the child frame into the parent frame."""
    return points @ rotation_matrix(a[3:]).T + np.asarray(a[:3], dtype=np.float64)


def yaw_quaternion(yaw: float) -> tuple:
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


@dataclass
class Edge:
    parent: str
    transform: Transform
    t_ns: int
    static: bool


class TfTree:
    """Latest transform per edge (child -> parent); lookups through the lowest common ancestor."""

    MAX_DEPTH = 64

    def __init__(self):
        self.edges: dict[str, Edge] = {}
        self.reparented: list[tuple[str, str, str]] = []  #: (child, old parent, new parent)

    def set(self, parent: str, child: str, transform: Transform, t_ns: int, static: bool = False) -> bool:
        """Store the transform of edge parent -> child; False (ignored) if it is invalid (zero quaternion,
        non-finite values, a self loop) or would close a cycle."""
        q = qnormalise(transform[3:7])
        if q is None or parent == child or not all(math.isfinite(float(c)) for c in transform[:3]):
            return False
        if self._is_ancestor(child, parent):
            return False
        old = self.edges.get(child)
        if old is not None and old.parent != parent:
            self.reparented.append((child, old.parent, parent))
        tr = (float(transform[0]), float(transform[1]), float(transform[2])) + q
        self.edges[child] = Edge(parent, tr, int(t_ns), bool(static))
        return True

    def _is_ancestor(self, frame: str, of: str) -> bool:
        """True if ``frame`` is ``of`` or one of its ancestors."""
        cur, depth = of, 0
        while depth <= self.MAX_DEPTH:
            if cur == frame:
                return True
            e = self.edges.get(cur)
            if e is None:
                return False
            cur, depth = e.parent, depth + 1
        return True

    def _up(self, frame: str) -> list[str]:
        """frame, parent, grandparent, … up to the root."""
        out = [frame]
        while frame in self.edges and len(out) <= self.MAX_DEPTH:
            frame = self.edges[frame].parent
            out.append(frame)
        return out

    def path(self, target: str, source: str) -> tuple[list[str], list[str]] | None:
        """Child frames of the edges from ``source`` up to the common ancestor and from ``target`` up to
        it; None if the frames are not connected."""
        up_s, up_t = self._up(source), self._up(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            return None
        return up_s[: up_s.index(common)], up_t[: up_t.index(common)]

    def lookup(self, target: str, source: str) -> Transform | None:
        """Transform mapping points of ``source`` into ``target`` (T_target_source), or None."""
        if target == source:
            return IDENTITY
        p = self.path(target, source)
        if p is None:
            return None
        src_side, tgt_side = p
        t_common_src = IDENTITY
        for child in reversed(src_side):  # from the common ancestor down to source
            t_common_src = compose(t_common_src, self.edges[child].transform)
        t_common_tgt = IDENTITY
        for child in reversed(tgt_side):
            t_common_tgt = compose(t_common_tgt, self.edges[child].transform)
        return compose(inverse(t_common_tgt), t_common_src)

    def frames(self) -> list[str]:
        names = set(self.edges)
        names.update(e.parent for e in self.edges.values())
        return sorted(names)


__all__ = [
    "TfTree",
    "Transform",
    "IDENTITY",
    "compose",
    "inverse",
    "apply",
    "qmul",
    "qrotate",
    "rotation_matrix",
    "yaw_quaternion",
]
