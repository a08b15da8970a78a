"""Private helpers of :mod:`plugins.rosbag_ingest`: open a bag, decode it into sample streams, resample them.

A *stream* is one time series: a TF child frame (position and orientation in its parent frame), a pose
topic (position and orientation in its header frame) or one joint of a JointState topic (position).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline.errors import DataError

if TYPE_CHECKING:  # SciPy and rosbags are imported when a bag is read, not when the plugins are listed
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag1 import Reader as Ros1Reader
    from rosbags.typesys import Stores
    from scipy.spatial.transform import Rotation

SUPPORTED: dict[str, str] = {
    "geometry_msgs/msg/PoseStamped": "pose",
    "geometry_msgs/msg/PoseWithCovarianceStamped": "pose",
    "nav_msgs/msg/Odometry": "pose",
    "geometry_msgs/msg/TransformStamped": "tf",
    "tf2_msgs/msg/TFMessage": "tf",
    "sensor_msgs/msg/JointState": "joint",
}
MAGIC = {b"#ROSBAG V2.0": "ros1", b"\x89MCAP0\r\n": "ros2-mcap", b"SQLite format 3\x00": "ros2-sqlite3"}
GENERIC_READ_ERRORS = (OSError, ValueError, KeyError, IndexError, EOFError, AssertionError, TypeError, AttributeError)
GAP_PERIODS = 2.0
"""A stream is invalid at a grid time whose bracketing samples are more than this many median periods apart."""


@lru_cache(maxsize=1)
def read_errors() -> tuple[type[BaseException], ...]:
    """What a damaged bag raises while it is read: rosbags' errors (imported on first use) and the generic ones."""
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Ros1ReaderError
    from rosbags.rosbag2 import ReaderError as Ros2ReaderError
    from rosbags.serde import SerdeError
    from rosbags.typesys import TypesysError

    return (AnyReaderError, Ros1ReaderError, Ros2ReaderError, SerdeError, TypesysError, *GENERIC_READ_ERRORS)


@lru_cache(maxsize=2)
def _typestore(store: Stores) -> Any:
    from rosbags.typesys import get_typestore

    return get_typestore(store)


@dataclass
class Stream:
    """Samples of one point (x, y, z, qx, qy, qz, qw) or one joint (q,); stamps in integer nanoseconds."""

    label: str
    kind: str  # "tf" | "pose" | "joint"
    topic: str
    parent: str = ""
    static: bool = False
    header: list[int] = field(default_factory=list)
    receive: list[int] = field(default_factory=list)
    values: list[tuple[float, ...]] = field(default_factory=list)

    def add(self, header: int, receive: int, value: tuple[float, ...]) -> None:
        self.header.append(header)
        self.receive.append(receive)
        self.values.append(value)


def frame_name(name: str) -> str:
    """TF frame ids without the leading slash ROS 1 tf allowed ("/odom" -> "odom")."""
    return name.lstrip("/")


def bag_sha256(files: Iterable[Path]) -> str:
    """sha256 of the bytes of ``files`` read one after another (a folder's files in sorted name order)."""
    digest = hashlib.sha256()
    for path in files:
        with path.open("rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
    return digest.hexdigest()


def locate(source: Path) -> tuple[Path, str, list[Path]]:
    """(what AnyReader opens, format, files that make up the bag) or a DataError naming the fix."""
    if source.is_dir():
        if not (source / "metadata.yaml").is_file():
            inside = sorted(p.name for p in source.iterdir())[:20]
            raise DataError(f"{source}: a folder but not a ROS 2 bag (no metadata.yaml; it holds {inside or 'nothing'})"
                            "; pass a rosbag2 folder (metadata.yaml + .db3 or .mcap), a ROS 1 .bag or a .mcap file",
                            path=str(source), contents=inside)
        files = sorted(p for p in source.iterdir() if p.is_file())
        return source, "ros2-mcap" if any(p.suffix == ".mcap" for p in files) else "ros2-sqlite3", files
    if not source.is_file():
        raise DataError(f"{source}: no such file or folder; fix the path", path=str(source))
    with source.open("rb") as fh:
        head = fh.read(16)
    if not head:
        raise DataError(f"{source}: the file is empty (0 bytes); re-record or re-copy the bag", path=str(source))
    fmt = next((f for magic, f in MAGIC.items() if head.startswith(magic)), None)
    if fmt is None:
        raise DataError(f"{source}: not a ROS bag (starts with {head[:12]!r}); expected a ROS 1 .bag, a ROS 2 .mcap, "
                        "or a rosbag2 folder / its .db3", path=str(source), head=head.hex())
    if fmt == "ros2-sqlite3":
        if not (source.parent / "metadata.yaml").is_file():
            raise DataError(f"{source}: a .db3 without the metadata.yaml of its rosbag2 folder {source.parent}; "
                            "copy the whole bag folder", path=str(source))
        return locate(source.parent)
    return source, fmt, [source]


class Bag:
    """An open bag: ``topics`` maps topic -> (message type, message count); ``messages`` decodes."""

    def __init__(self, source: Path) -> None:
        self.source = source
        self.path, self.format, self.files = locate(source)
        self.reader = "rosbags.highlevel.AnyReader"
        self.fallback_reason = ""
        self._any: AnyReader | None = None
        self._ros1: Ros1Reader | None = None

    def __enter__(self) -> Bag:
        from rosbags.highlevel import AnyReader
        from rosbags.rosbag1 import Reader as Ros1Reader
        from rosbags.typesys import Stores

        try:
            self._any = AnyReader([self.path], default_typestore=_typestore(Stores.ROS2_HUMBLE))
            self._any.open()
            conns = self._any.connections
        except read_errors() as exc:
            self._any = None
            if self.format != "ros1":
                raise self.damaged(exc) from None
            try:  # old ROS 1 bags whose embedded definitions AnyReader rejects (roslib/Header)
                self._ros1 = Ros1Reader(self.path)
                self._ros1.open()
            except read_errors() as exc2:
                raise self.damaged(exc, exc2) from None
            conns = self._ros1.connections
            self.reader = "rosbags.rosbag1.Reader + ROS1_NOETIC typestore"
            self.fallback_reason = f"{type(exc).__name__}: {exc}"
        self._conns = list(conns)
        self.topics: dict[str, tuple[str, int]] = {}
        for c in self._conns:
            kind, count = self.topics.get(c.topic, (c.msgtype, 0))
            self.topics[c.topic] = (kind, count + int(c.msgcount))
        return self

    def __exit__(self, *exc: object) -> None:
        for reader in (self._any, self._ros1):
            if reader is not None:
                reader.close()

    def damaged(self, *excs: BaseException) -> DataError:
        why = "; ".join(f"{type(e).__name__}: {e}" for e in excs)
        return DataError(f"{self.source}: damaged, truncated or not a {self.format} bag ({why}); re-copy the bag"
                         + (" or run `rosbag reindex` on it" if self.format == "ros1" else ""),
                         path=str(self.source), format=self.format, errors=[str(e) for e in excs])

    def messages(self, topics: Iterable[str]) -> Iterator[tuple[str, str, int, Any]]:
        """(topic, msgtype, receive time [ns], decoded message) in bag order."""
        wanted = set(topics)
        conns = [c for c in self._conns if c.topic in wanted]
        try:
            if self._any is not None:
                for c, stamp, raw in self._any.messages(connections=conns):
                    yield c.topic, c.msgtype, int(stamp), self._any.deserialize(raw, c.msgtype)
            elif self._ros1 is not None:
                from rosbags.typesys import Stores

                store = _typestore(Stores.ROS1_NOETIC)
                for c, stamp, raw in self._ros1.messages(connections=conns):
                    yield c.topic, c.msgtype, int(stamp), store.deserialize_ros1(raw, c.msgtype)
        except read_errors() as exc:
            raise self.damaged(exc) from None


def _ns(stamp: Any) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _pose(pose: Any) -> tuple[float, ...]:
    p, q = pose.position, pose.orientation
    return (p.x, p.y, p.z, q.x, q.y, q.z, q.w)


def collect(messages: Iterable[tuple[str, str, int, Any]]) -> dict[tuple[str, str], Stream]:
    """Streams keyed by (kind, label): ("tf", child frame), ("pose", topic), ("joint", joint name)."""
    out: dict[tuple[str, str], Stream] = {}
    for topic, msgtype, receive, msg in messages:
        kind = SUPPORTED[msgtype]
        if kind == "tf":
            for tr in msg.transforms if msgtype.endswith("TFMessage") else [msg]:
                child, parent = frame_name(tr.child_frame_id), frame_name(tr.header.frame_id)
                s = out.setdefault(("tf", child), Stream(child, "tf", topic, parent, topic.endswith("tf_static")))
                if s.parent != parent:
                    raise DataError(f"TF frame {child!r} has two parents ({s.parent!r} on {s.topic}, {parent!r} on "
                                    f"{topic}); select one topic in [ingest] topics", frame=child,
                                    parents=[s.parent, parent])
                s.static = s.static and topic.endswith("tf_static")
                t, r = tr.transform.translation, tr.transform.rotation
                s.add(_ns(tr.header.stamp), receive, (t.x, t.y, t.z, r.x, r.y, r.z, r.w))
        elif kind == "pose":
            pose = msg.pose if msgtype.endswith("PoseStamped") else msg.pose.pose
            s = out.setdefault(("pose", topic), Stream(topic, "pose", topic, frame_name(msg.header.frame_id)))
            s.add(_ns(msg.header.stamp), receive, _pose(pose))
        else:
            for name, pos in zip(msg.name, msg.position, strict=False):
                if np.isfinite(pos):
                    out.setdefault(("joint", name), Stream(name, "joint", topic)).add(
                        _ns(msg.header.stamp), receive, (float(pos),))
    return out


@dataclass
class Series:
    """A stream ready for resampling: sorted unique stamps [ns], values (N, D), median period [ns]."""

    t: np.ndarray
    v: np.ndarray
    period: float
    static: bool
    duplicates: int

    @classmethod
    def of(cls, s: Stream, use_header: bool) -> Series:
        t = np.asarray(s.header if use_header else s.receive, dtype=np.int64)
        v = np.asarray(s.values, dtype=float)
        if s.static:  # a static transform holds for all time: keep its last value
            return cls(t[-1:], v[-1:], np.nan, True, 0)
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        last = np.r_[t[1:] != t[:-1], True]  # of repeated stamps keep the last received sample
        period = float(np.median(np.diff(t[last]))) if last.sum() > 1 else np.nan
        return cls(t[last], v[last], period, False, int((~last).sum()))

    def sample(self, grid: np.ndarray, rotations: bool = False) -> tuple[np.ndarray, np.ndarray, Rotation | None]:
        """Values (T, D) linear in time, validity (T,), and (if asked) slerped rotations from columns 3:7."""
        n = len(self.t)
        if self.static:
            idx, w, ok = np.zeros(len(grid), int), np.zeros(len(grid)), np.ones(len(grid), bool)
        else:
            j = np.searchsorted(self.t, grid, side="right") - 1
            exact = (j >= 0) & (self.t[np.clip(j, 0, n - 1)] == grid)
            idx = np.clip(j, 0, max(n - 2, 0))
            nxt = np.minimum(idx + 1, n - 1)
            span = (self.t[nxt] - self.t[idx]).astype(float)
            inside = (j >= 0) & (j < n - 1) & (span <= GAP_PERIODS * self.period)
            w = np.where(inside & ~exact, (grid - self.t[idx]) / np.where(span > 0, span, 1.0), 0.0)
            idx = np.where(exact, np.clip(j, 0, n - 1), idx)
            ok = exact | inside
        nxt = np.minimum(idx + 1, n - 1)
        values = self.v[idx] * (1 - w)[:, None] + self.v[nxt] * w[:, None]
        if not rotations:
            return values, ok, None
        qa, qb = self.v[idx, 3:7], self.v[nxt, 3:7]
        good = (np.linalg.norm(qa, axis=1) > 1e-9) & (np.linalg.norm(qb, axis=1) > 1e-9)
        ok = ok & good
        qa[~good], qb[~good] = (0, 0, 0, 1), (0, 0, 0, 1)
        from scipy.spatial.transform import Rotation

        ra, rb = Rotation.from_quat(qa), Rotation.from_quat(qb)
        return values, ok, ra * Rotation.from_rotvec((ra.inv() * rb).as_rotvec() * w[:, None])


def fill_joint_gaps(series: Series, grid: np.ndarray, values: np.ndarray, ok: np.ndarray, max_gap_s: float
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Bridge invalid grid times whose bracketing samples are at most ``max_gap_s`` apart (linear)."""
    j = np.clip(np.searchsorted(series.t, grid, side="right") - 1, 0, max(len(series.t) - 2, 0))
    nxt = np.minimum(j + 1, len(series.t) - 1)
    span = (series.t[nxt] - series.t[j]).astype(float)
    bridge = ~ok & (series.t[j] <= grid) & (grid <= series.t[nxt]) & (span <= max_gap_s * 1e9) & (span > 0)
    w = (grid - series.t[j]) / np.where(span > 0, span, 1.0)
    lin = series.v[j, 0] * (1 - w) + series.v[nxt, 0] * w
    return np.where(bridge, lin, values[:, 0])[:, None], ok | bridge


def chain(parents: dict[str, str], frame: str) -> list[str]:
    """``frame`` and its ancestors up to the root of its TF tree."""
    out = [frame]
    while out[-1] in parents:
        out.append(parents[out[-1]])
        if len(out) > len(parents) + 1:
            raise DataError(f"the TF tree has a cycle through {out[-1]!r}: {' -> '.join(out)}", frames=out)
    return out


def links_between(parents: dict[str, str], frame: str, world: str) -> list[str] | None:
    """Child frames of the TF links that connect ``frame`` to ``world`` (None when not connected)."""
    up, down = chain(parents, frame), chain(parents, world)
    common = next((a for a in up if a in down), None)
    if common is None:
        return None
    return up[: up.index(common)] + down[: down.index(common)]


class Tree:
    """The TF tree on a time grid: expresses points given in one frame in another (links cached)."""

    def __init__(self, parents: dict[str, str], links: dict[str, Series], grid: np.ndarray) -> None:
        self.parents, self.links, self.grid = parents, links, grid
        self._cache: dict[str, tuple[Rotation, np.ndarray, np.ndarray]] = {}

    def _link(self, child: str) -> tuple[Rotation, np.ndarray, np.ndarray]:
        if child not in self._cache:
            values, ok, rot = self.links[child].sample(self.grid, rotations=True)
            assert rot is not None
            self._cache[child] = (rot, values[:, :3], ok)
        return self._cache[child]

    def _to_ancestor(self, frame: str, ancestor: str) -> tuple[Rotation, np.ndarray, np.ndarray]:
        from scipy.spatial.transform import Rotation

        n = len(self.grid)
        rot, trans, ok = Rotation.identity(n), np.zeros((n, 3)), np.ones(n, bool)
        while frame != ancestor:  # T_parent_frame = T_parent_child @ T_child_frame, walking up
            r, t, good = self._link(frame)
            rot, trans, ok = r * rot, r.apply(trans) + t, ok & good
            frame = self.parents[frame]
        return rot, trans, ok

    def express(self, points: np.ndarray, frame: str, world: str) -> tuple[np.ndarray, np.ndarray]:
        """(T, 3) points given in ``frame`` -> (T, 3) in ``world`` and where every link was valid."""
        up, down = chain(self.parents, frame), chain(self.parents, world)
        common = next(a for a in up if a in down)
        r_af, t_af, ok_f = self._to_ancestor(frame, common)
        r_aw, t_aw, ok_w = self._to_ancestor(world, common)
        return r_aw.inv().apply(r_af.apply(points) + t_af - t_aw), ok_f & ok_w
