"""Which topics and frames of a bag play which role: found, not guessed.

:func:`resolve` takes the configured topics (``cfg.bag``) and the bag's topics and returns a
:class:`TopicPlan`: the configuration to read the bag with, and one line per choice it made.

- A configured topic that the bag has, with an accepted type, is used.
- A configured topic missing from the bag, where the bag has exactly one topic of the needed
  type, is replaced by that topic ("bag.imu_topic: /livox/imu is not in the bag; using /imu/data
  (sensor_msgs/msg/Imu, 11850 messages)"); with several candidates the error lists them with
  types and counts and gives the config line to add; with none, the role is missing.
- Sources fall back the same way: speed from ``cmd_vel`` → odometry twist → wheel joint states;
  pose from TF → odometry (when TF does not hold the map → base chain). Frames too: when the
  configured map / base frames are not in the bag, the odometry's ``frame_id`` /
  ``child_frame_id`` (or the TF tree's root and its ``base_link`` / ``base_footprint``) are used.
  Frames are read from the first TF / odometry messages (:func:`peek_frames`).
- No ``PointCloud2`` topic at all is not an error: the run is IMU-only (``has_cloud`` False).

``bag.auto_topics: false`` turns every fallback off (the configured names must be there).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from roughsense.config import BagConfig
from roughsense.errors import BagError
from roughsense.io.bags.adapters import frame_id, msgtypes
from roughsense.io.bags.storage import TopicSummary

IMU_TYPES = msgtypes("imu")
CLOUD_TYPES = msgtypes("cloud")
TF_TYPES = msgtypes("tf")
ODOM_TYPES = msgtypes("odom")
TWIST_TYPES = msgtypes("twist")
JOINT_TYPES = msgtypes("joints")

#: roles a reader may need: the IMU, the pose, the speed, a cloud (map or scans)
ROLES = ("imu", "pose", "speed", "cloud")
BASE_NAMES = ("base_footprint", "base_link")
MAP_NAMES = ("map", "world", "odom")


@dataclass
class Frames:
    """Frames seen in the first messages of a bag: TF edges (parent, child), odometry frames."""

    tf_edges: set = field(default_factory=set)
    odom: tuple[str, str] | None = None  #: (header.frame_id, child_frame_id) of the odometry

    @property
    def tf_frames(self) -> set:
        return {f for e in self.tf_edges for f in e}

    def roots(self) -> list[str]:
        children = {c for _, c in self.tf_edges}
        return sorted({p for p, _ in self.tf_edges if p not in children})

    def connected(self, a: str, b: str) -> bool:
        """a and b in one TF tree (ignoring direction)."""
        adj: dict[str, set] = {}
        for p, c in self.tf_edges:
            adj.setdefault(p, set()).add(c)
            adj.setdefault(c, set()).add(p)
        seen, todo = {a}, [a]
        while todo:
            for n in adj.get(todo.pop(), ()):
                if n not in seen:
                    seen.add(n)
                    todo.append(n)
        return b in seen


@dataclass
class TopicPlan:
    """The configuration to read a bag with (``cfg``), what was chosen (``notes``), whether it has
    a cloud topic (``has_cloud``)."""

    cfg: BagConfig
    notes: list[str] = field(default_factory=list)
    has_cloud: bool = False
    frames: Frames = field(default_factory=Frames)


def _of_type(topics: dict[str, TopicSummary], types) -> list[str]:
    return sorted(t for t, info in topics.items() if info.msgtype in types)


def _describe(topics, name) -> str:
    info = topics[name]
    return f"{name} ({info.msgtype}, {info.count} messages)"


class _Resolver:
    def __init__(self, topics: dict[str, TopicSummary], cfg: BagConfig, path: str, reader=None):
        self.topics = topics
        self.cfg = cfg
        self.path = path
        self.reader = reader
        self.auto = cfg.auto_topics
        self.notes: list[str] = []
        self.problems: list[str] = []
        self.frames = Frames()

    def set(self, **kw) -> None:
        self.cfg = dataclasses.replace(self.cfg, **kw)

    def pick(self, key: str, types, role: str, required: bool, exclude=()) -> str | None:
        """The topic for config key ``key`` (e.g. "imu_topic"): the configured one, or the only
        one of the type; None (and a problem if ``required``) otherwise."""
        name = getattr(self.cfg, key)
        info = self.topics.get(name)
        want = " or ".join(types)
        if info is not None:
            if info.msgtype in types:
                return name
            cands = [t for t in _of_type(self.topics, types) if t not in exclude and t != name]
            self.problems.append(
                f"topic {name} ({role}, bag.{key}) has type {info.msgtype}, expected {want} "
                f"({self._candidates(cands)})"
            )
            return None
        cands = [t for t in _of_type(self.topics, types) if t not in exclude]
        if self.auto and len(cands) == 1:
            self.notes.append(
                f"bag.{key}: {name} is not in the bag; using {_describe(self.topics, cands[0])}"
            )
            self.set(**{key: cands[0]})
            return cands[0]
        if len(cands) > 1:
            self.problems.append(
                f"missing topic {name} for the {role} (bag.{key}); the bag has {len(cands)} topics of "
                f"type {want}: "
                + ", ".join(_describe(self.topics, c) for c in cands)
                + f" — choose one in the config, e.g. 'bag: {{{key}: {cands[0]}}}'"
            )
        elif required:
            self.problems.append(
                f"missing topic {name} for the {role} (bag.{key}), expected type {want} "
                f"({self._candidates(cands)})"
            )
        return None

    def _candidates(self, cands: list[str]) -> str:
        if not cands:
            return "the bag has no topic of that type"
        more = ", ..." if len(cands) > 6 else ""
        return (
            f"the bag's topics of that type: {', '.join(_describe(self.topics, c) for c in cands[:6])}{more}"
        )

    # ------------------------------------------------------------------ roles
    def imu(self, required: bool) -> None:
        self.pick("imu_topic", IMU_TYPES, "IMU", required)

    def cloud(self) -> bool:
        return self.pick("cloud_topic", CLOUD_TYPES, "cloud (map or scans)", False) is not None

    def tf(self) -> bool:
        ok = self.pick("tf_topic", TF_TYPES, "pose via TF", False, exclude=(self.cfg.tf_static_topic,))
        info = self.topics.get(self.cfg.tf_static_topic)
        if info is not None and info.msgtype not in TF_TYPES:
            self.problems.append(
                f"topic {self.cfg.tf_static_topic} has type {info.msgtype}, expected {' or '.join(TF_TYPES)}"
            )
        return ok is not None

    def odom(self, required: bool, role: str) -> bool:
        return self.pick("odom_topic", ODOM_TYPES, role, required) is not None

    def pose(self, required: bool) -> None:
        c = self.cfg
        has_tf = self.tf()
        if c.pose_source == "tf":
            self.peek(tf=has_tf, odom=False)
            f = self.frames
            if has_tf and f.connected(c.map_frame, c.base_frame) and c.base_frame in f.tf_frames:
                return
            if has_tf and self.auto and self._tf_frames():
                return
            if self.auto and self.odom(False, "pose"):
                why = (
                    f"no TF topic {c.tf_topic}"
                    if not has_tf
                    else f"TF has no chain {c.map_frame} -> {c.base_frame}"
                )
                self.notes.append(f"bag.pose_source: tf -> odom ({why}); pose from {self.cfg.odom_topic}")
                self.set(pose_source="odom")
            else:
                if required and has_tf:
                    self.problems.append(
                        f"TF ({c.tf_topic}) has no chain from '{c.map_frame}' (bag.map_frame) to "
                        f"'{c.base_frame}' (bag.base_frame) in its first messages (frames: "
                        f"{', '.join(sorted(f.tf_frames)) or 'none'}) and the bag has no odometry"
                    )
                elif required:
                    self.problems.append(
                        f"missing topic {c.tf_topic} for the pose via TF (bag.tf_topic, pose_source=tf), "
                        f"expected type {' or '.join(TF_TYPES)}, and no odometry topic"
                    )
                return
        elif not self.odom(required, "pose (pose_source=odom)"):
            return
        self.peek(tf=has_tf, odom=True)
        self._odom_frames()

    def _tf_frames(self) -> bool:
        """Map and base frames from the TF tree itself when the configured ones are absent."""
        c, f = self.cfg, self.frames
        base = (
            c.base_frame
            if c.base_frame in f.tf_frames
            else next((b for b in BASE_NAMES if b in f.tf_frames), None)
        )
        if base is None:
            return False
        mp: str | None = None
        if c.map_frame in f.tf_frames and f.connected(c.map_frame, base):
            mp = c.map_frame
        else:
            mp = next((m for m in MAP_NAMES if m in f.roots() and f.connected(m, base)), None)
        if mp is None:
            return False
        for key, old, new in (("map_frame", c.map_frame, mp), ("base_frame", c.base_frame, base)):
            if old != new:
                self.notes.append(f"bag.{key}: '{old}' is not in the bag's TF; using '{new}'")
        self.set(map_frame=mp, base_frame=base)
        return True

    def _odom_frames(self) -> None:
        c, f = self.cfg, self.frames
        if f.odom is None or not self.auto:
            return
        parent, child = f.odom
        tf = f.tf_frames
        if parent and c.map_frame != parent and c.map_frame not in tf:
            self.notes.append(
                f"bag.map_frame: '{c.map_frame}' is not in the bag; using '{parent}' "
                f"(the frame of {c.odom_topic})"
            )
            self.set(map_frame=parent)
        if child and c.base_frame != child and c.base_frame not in tf:
            self.notes.append(
                f"bag.base_frame: '{c.base_frame}' is not in the bag; using '{child}' "
                f"(the child frame of {c.odom_topic})"
            )
            self.set(base_frame=child)

    def speed(self, required: bool) -> None:
        c = self.cfg
        order = {
            "cmd_vel": ("cmd_vel", "odom", "joint_states"),
            "odom": ("odom", "cmd_vel", "joint_states"),
            "joint_states": ("joint_states", "odom", "cmd_vel"),
        }[c.speed_source]
        n0 = len(self.problems)
        if self._speed_from(order[0], required):
            return
        first = self.problems[n0:]
        del self.problems[n0:]
        key = _SPEED_KEYS[c.speed_source]
        for src in order[1:] if self.auto else ():
            n1 = len(self.problems)
            ok = self._speed_from(src, False)
            del self.problems[n1:]
            if ok:
                self.notes.append(
                    f"bag.speed_source: {c.speed_source} -> {src} ({getattr(c, key)} is not usable); "
                    f"speed from {getattr(self.cfg, _SPEED_KEYS[src])}"
                )
                self.set(speed_source=src)
                return
        if required:
            self.problems.extend(
                first
                or [
                    f"no speed: topic {getattr(c, key)} (bag.{key}, speed_source={c.speed_source}) is missing"
                ]
            )
            if self.auto:
                self.problems[-1] += ", and the bag has no Twist, Odometry or JointState topic to use instead"

    def _speed_from(self, src: str, required: bool) -> bool:
        if src == "cmd_vel":
            return (
                self.pick("cmd_vel_topic", TWIST_TYPES, "speed (speed_source=cmd_vel)", required) is not None
            )
        if src == "odom":
            return self.odom(required, "speed (speed_source=odom)")
        return (
            self.pick("joint_states_topic", JOINT_TYPES, "speed (speed_source=joint_states)", required)
            is not None
        )

    # ------------------------------------------------------------------ frames
    def peek(self, tf: bool, odom: bool, n_tf: int = 200) -> None:
        """Read the first TF messages and the first odometry message for their frames."""
        r = self.reader
        if r is None:
            return
        c = self.cfg
        tf_topics = {c.tf_topic, c.tf_static_topic} if tf else {c.tf_static_topic}
        for conn in r.connections:
            if conn.topic in tf_topics and conn.msgtype in TF_TYPES:
                for i, (_, _, raw) in enumerate(r.messages(connections=[conn])):
                    if i >= n_tf:
                        break
                    try:
                        msg = r.deserialize(raw, conn.msgtype)
                        for ts in msg.transforms:
                            self.frames.tf_edges.add(
                                (frame_id(ts.header.frame_id), frame_id(ts.child_frame_id))
                            )
                    except Exception:  # noqa: BLE001 - a corrupt message: the replay reports it
                        continue
            if (
                odom
                and conn.topic == c.odom_topic
                and conn.msgtype in ODOM_TYPES
                and self.frames.odom is None
            ):
                for _, _, raw in r.messages(connections=[conn]):
                    try:
                        msg = r.deserialize(raw, conn.msgtype)
                        self.frames.odom = (frame_id(msg.header.frame_id), frame_id(msg.child_frame_id))
                    except Exception:  # noqa: BLE001 - as above
                        continue
                    break


_SPEED_KEYS = {"cmd_vel": "cmd_vel_topic", "odom": "odom_topic", "joint_states": "joint_states_topic"}


def resolve(
    topics: dict[str, TopicSummary],
    cfg: BagConfig,
    path: str = "bag",
    reader=None,
    need: tuple[str, ...] = ROLES,
) -> TopicPlan:
    """The :class:`TopicPlan` of a bag for the roles in ``need`` (see the module doc); raises
    :class:`~roughsense.errors.BagError` listing the bag's topics when a needed role is missing or
    ambiguous. "cloud" in ``need`` means: read the cloud topic if there is one — a cloud is never
    required (without one ``has_cloud`` is False and a run is IMU-only)."""
    r = _Resolver(topics, cfg, path, reader)
    r.imu("imu" in need)
    has_cloud = r.cloud() if "cloud" in need else False
    if "pose" in need or has_cloud:
        r.pose("pose" in need)
    r.speed("speed" in need)
    if r.problems:
        # one line: each problem names the topic, its type and the types expected, with the
        # candidates of those types; `roughsense info BAG` prints the whole topic table
        raise BagError(
            f"bag {path}: "
            + "; ".join(r.problems)
            + "; set the topic names in the config's bag: section (`roughsense info` lists the bag's topics)"
        )
    return TopicPlan(r.cfg, r.notes, has_cloud, r.frames)


__all__ = ["TopicPlan", "Frames", "resolve", "ROLES"]
