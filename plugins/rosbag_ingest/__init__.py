"""``rosbag`` ingester: ROS 1 ``.bag``, ROS 2 sqlite3 bag folders (or their ``.db3``) and ``.mcap`` into a Motion.

Reading: ``rosbags.highlevel.AnyReader`` (ROS 2 Humble typestore for bags without embedded definitions); old
ROS 1 bags whose embedded definitions it rejects (``roslib/Header``) are read with ``rosbags.rosbag1.Reader``
and the ROS 1 Noetic typestore (``source["reader"]`` says which, ``source["fallback_reason"]`` why).

Points (metres, in the bag's axes, z up per REP-103; ``up_axis`` rotates other data to z up; a ground plane
fitted to the lowest points over time whose normal is far from ``up_axis`` is warned about, naming the axis
to set: :mod:`plugins.rosbag_ingest._up_axis`):

- ``tf2_msgs/TFMessage`` and ``geometry_msgs/TransformStamped``: one point per child frame (TF frame ids lose a
  leading "/"), at the translation of the child in its parent frame, or — with ``world_frame`` — the child's
  origin in that frame, composed through the TF tree of every TF topic in the bag (``/tf`` and ``/tf_static``,
  up and down parent chains; rotations slerped per link). Topics named ``*tf_static`` hold for all time.
- ``geometry_msgs/PoseStamped``, ``PoseWithCovarianceStamped``, ``nav_msgs/Odometry``: the pose's position,
  one point named after the topic, in its header frame (or ``world_frame``).
- ``sensor_msgs/JointState``: a joint-space Motion (``joint_names``, ``joint_pos`` (T, J), markers (T, 0, 3)
  unless point topics are selected too); a joint is named by its JointState name, NaN positions are dropped.
``source["point_frames"]`` names the frame each point is expressed in; ``labels`` renames ("old=new").

Time and resampling (recorded in ``source["resampling"]`` and ``source["streams"]``):

1. Stamps: header stamps when every non-static sample used has a non-zero one, else every sample uses the
   bag's receive time (``source["stamp"]`` is "header" or "receive"; the two clocks are never mixed).
2. Each stream (TF child, pose topic, joint) is sorted by stamp; of repeated stamps the last received is kept.
3. Grid: ``rate`` Hz, or with ``rate = 0`` the fastest stream's median rate (1 / median interval between
   consecutive stamps, rounded to 1e-3 Hz) so that no stream is downsampled. It runs from the first to the
   last common time (latest first stamp to earliest last stamp over the non-static streams):
   t_k = t_0 + k / rate, k = 0 .. floor((t_end - t_0) * rate); ``first_frame`` = 0, ``source["start_time_s"]``
   is t_0 on the chosen clock.
4. Each stream is linearly interpolated between the samples bracketing t_k; when those are more than 2 of
   the stream's median periods apart (a dropout) it is invalid there: NaN and ``valid`` False, never filled
   here (the ``gaps`` policy of :mod:`pipeline.gaps` then applies). A point composed through TF is valid
   only where every link is.
5. Joints cannot be masked (``joint_pos`` must be finite): a joint gap is a DataError, unless ``gaps =
   "fill"`` and the bracketing samples are at most ``max_gap`` s apart; then it is bridged linearly and
   listed in ``repairs["joint_gaps_filled"]``.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import Motion
from pipeline.axes import to_z_up
from pipeline.errors import ConfigError, DataError
from pipeline.gaps import GapOptions, find_gaps
from pipeline.stages import Ingester, StageContext
from plugins.rosbag_ingest._read import (
    GAP_PERIODS,
    SUPPORTED,
    Bag,
    Series,
    Stream,
    Tree,
    bag_sha256,
    collect,
    fill_joint_gaps,
    frame_name,
    links_between,
)
from plugins.rosbag_ingest._up_axis import ground_plane_check


@dataclass(frozen=True)
class RosbagIngesterConfig(GapOptions):
    topics: tuple[str, ...] = ()
    """Topics to read; empty = every topic of a supported type (see SUPPORTED)."""
    frames: tuple[str, ...] = ()
    """TF child frames to keep as points; empty = all (pose topics are chosen by ``topics`` only)."""
    world_frame: str = ""
    """Express every point in this TF frame (composing /tf and /tf_static); empty = each in its own parent frame."""
    labels: tuple[str, ...] = ()
    """Renames, "frame_or_topic=label" (e.g. "/amcl_pose=amcl")."""
    rate: float = 0.0
    """[Hz] rate of the uniform time grid; 0 = the fastest stream's median message rate."""
    up_axis: Literal["x", "y", "z"] = "z"
    """Vertical axis of the bag's frames (ROS is z up, REP-103); a ground plane fitted to the data that
    disagrees is warned about (``repairs["warnings"]``, ``source["ground_plane"]``)."""
    plot: bool = False
    """Write markers.png (points) and/or joints.png (joint positions) beside the artifact."""


def _listing(topics: dict[str, tuple[str, int]]) -> str:
    return ", ".join(f"{t} [{ty}] x{n}" for t, (ty, n) in topics.items()) or "(none)"


class RosbagIngester(Ingester):
    """Read a ROS 1/2 bag (TF, poses, odometry, joint states) into a Motion resampled onto a uniform clock."""

    name = "rosbag"
    version = "0.1.0"
    suffixes = (".bag", ".mcap", ".db3")
    Config = RosbagIngesterConfig
    config: RosbagIngesterConfig

    def _topics(self, bag: Bag) -> list[str]:
        cfg, src, supported = self.config, bag.source, ", ".join(SUPPORTED)
        if not cfg.topics:
            found = [t for t, (ty, _) in bag.topics.items() if ty in SUPPORTED]
            if not found:
                raise DataError(f"{src}: no topic of a supported type; the bag has {_listing(bag.topics)}; "
                                f"supported types: {supported}", path=str(src), topics=dict(bag.topics))
            return found
        by_name = {t.lstrip("/"): t for t in bag.topics}
        chosen = [by_name.get(t.lstrip("/"), t) for t in cfg.topics]
        missing = [t for t in chosen if t not in bag.topics]
        if missing:
            raise DataError(f"{src}: topic(s) {missing} not in the bag; its topics are {_listing(bag.topics)}; "
                            "fix [ingest] topics", path=str(src), missing=missing,
                            topics={t: ty for t, (ty, _) in bag.topics.items()})
        bad = {t: bag.topics[t][0] for t in chosen if bag.topics[t][0] not in SUPPORTED}
        if bad:
            raise DataError(f"{src}: unsupported message type on {', '.join(f'{t} [{ty}]' for t, ty in bad.items())}"
                            f"; supported types: {supported}; drop the topic from [ingest] topics",
                            path=str(src), unsupported=bad, supported=list(SUPPORTED))
        return chosen

    def _points(self, src: Path, streams: dict[tuple[str, str], Stream], topics: list[str]
                ) -> tuple[list[tuple[str, str, Stream | None]], dict[str, list[str]]]:
        """(label, frame it is given in, its stream or None for a frame origin) and what was dropped."""
        cfg, world = self.config, frame_name(self.config.world_frame)
        tf = {label: s for (kind, label), s in streams.items() if kind == "tf"}
        parents = {c: s.parent for c, s in tf.items()}
        every = sorted(set(parents) | set(parents.values()))
        children = [c for c, s in tf.items() if s.topic in topics]
        if world and world not in every:
            raise DataError(f"{src}: world_frame {world!r} is not a TF frame of the bag; frames found: {every}",
                            path=str(src), frame=world, frames=every)
        frames = [frame_name(f) for f in cfg.frames]
        missing = [f for f in frames if f not in children and not (world and f in every)]
        if missing:
            raise DataError(f"{src}: frame(s) {missing} not found as child frames on topics {topics}: "
                            f"{children or 'none'} (all TF frames in the bag: {every or 'none'}); fix [ingest] "
                            "frames, or set world_frame to place a root frame", path=str(src), missing=missing,
                            frames=every, child_frames=children)
        points: list[tuple[str, str, Stream | None]] = []
        for f in frames or children:
            if f != world:
                points.append((f, parents[f], tf[f]) if f in tf else (f, f, None))
        points += [(s.label, s.parent, s) for (kind, _), s in streams.items() if kind == "pose" and s.topic in topics]
        if not world:
            return points, {}
        apart = [p[0] for p in points if links_between(parents, p[1], world) is None]
        explicit = [p for p in apart if p in frames or p in cfg.topics]
        if explicit:
            raise DataError(f"{src}: {explicit} are not connected to world_frame {world!r} in the TF tree; "
                            "choose another world_frame or leave them out", path=str(src), points=explicit)
        return [p for p in points if p[0] not in apart], {"not_connected_to_world_frame": apart}

    def ingest(self, source: Path, ctx: StageContext) -> Motion:
        cfg = self.config
        if not (np.isfinite(cfg.rate) and cfg.rate >= 0):
            raise ConfigError(f"[ingest] rate is {cfg.rate}; expected 0 (median rate) or a positive rate in Hz")
        renames = dict(item.split("=", 1) for item in cfg.labels if "=" in item)
        if len(renames) != len(cfg.labels):
            raise ConfigError(f"[ingest] labels {list(cfg.labels)}: every entry must be \"name=label\"")
        with Bag(source) as bag:
            topics = self._topics(bag)
            tf_topics = [t for t, (ty, _) in bag.topics.items() if SUPPORTED.get(ty) == "tf"]
            streams = collect(bag.messages(set(topics) | set(tf_topics if cfg.world_frame or cfg.frames else ())))
            info: dict[str, Any] = {
                "file": str(source), "sha256": bag_sha256(bag.files), "format": bag.format, "reader": bag.reader,
                "topics": {t: {"type": bag.topics[t][0], "messages": bag.topics[t][1]} for t in topics},
                "bag_topics": {t: {"type": ty, "messages": n} for t, (ty, n) in bag.topics.items()}}
            if bag.path.is_dir():
                info["files"] = [p.name for p in bag.files]
            if bag.fallback_reason:
                info["fallback_reason"] = bag.fallback_reason
        points, dropped = self._points(source, streams, topics)
        joints = [s for (kind, _), s in streams.items() if kind == "joint" and s.topic in topics]
        world = frame_name(cfg.world_frame)
        parents = {label: s.parent for (kind, label), s in streams.items() if kind == "tf"}
        link_names = sorted({c for _, frame, _ in points for c in links_between(parents, frame, world) or []}
                            if world else set())
        used = [s for _, _, s in points if s is not None] + joints + [streams["tf", c] for c in link_names]
        if not points and not joints:
            raise DataError(f"{source}: no samples on topics {topics}; pick topics with messages "
                            f"({_listing(bag.topics)})", path=str(source), topics=topics)
        use_header = all(all(h > 0 for h in s.header) for s in used if not s.static)
        series = {id(s): Series.of(s, use_header) for s in used}
        moving = [x for x in series.values() if not x.static and len(x.t) > 1]
        if not moving:
            raise DataError(f"{source}: nothing moves: the selected streams are static transforms or hold a single "
                            "sample; select a topic with a time series", path=str(source), topics=topics)
        start, end = max(int(x.t[0]) for x in moving), min(int(x.t[-1]) for x in moving)
        if start > end:
            raise DataError(f"{source}: the selected streams share no common time (latest start {start / 1e9:.3f} s "
                            f"is after earliest end {end / 1e9:.3f} s); select fewer topics or frames",
                            path=str(source), start_ns=start, end_ns=end)
        rate = cfg.rate or round(max(1e9 / x.period for x in moving), 3)
        steps = np.arange(int((end - start) * rate / 1e9 + 1e-6) + 1)
        grid = np.minimum(start + np.round(steps * (1e9 / rate)).astype(np.int64), end)  # integer ns
        unknown = sorted(set(renames) - {p[0] for p in points})
        if unknown:
            raise DataError(f"{source}: [ingest] labels renames {unknown}, which are not points here; points: "
                            f"{[p[0] for p in points]}", path=str(source), unknown=unknown)
        labels = tuple(renames.get(p[0], p[0]) for p in points)
        dupes = sorted({lab for lab in labels if labels.count(lab) > 1})
        if dupes:
            raise DataError(f"{source}: point labels {dupes} repeat (a topic and a frame share a name); rename them "
                            "with [ingest] labels = [\"name=new\"]", path=str(source), labels=dupes)
        tree = Tree(parents, {c: series[id(streams["tf", c])] for c in link_names}, grid)
        markers = np.full((len(grid), len(points), 3), np.nan)
        valid = np.zeros((len(grid), len(points)), bool)
        stats: dict[str, dict[str, Any]] = {}
        for k, (_, frame, s) in enumerate(points):
            pos, ok = (series[id(s)].sample(grid)[:2] if s is not None
                       else (np.zeros((len(grid), 3)), np.ones(len(grid), bool)))
            if world:
                pos, good = tree.express(pos[:, :3], frame, world)
                ok = ok & good
            markers[ok, k], valid[:, k] = pos[ok, :3], ok
            stats[labels[k]] = self._stat(s, series.get(id(s)), ok, world or frame)
        joint_stats: dict[str, dict[str, Any]] = {}
        joint_pos, filled = self._joints(source, joints, series, grid, joint_stats)
        info.update({
            "stamp": "header" if use_header else "receive", "units": "m", "up_axis": cfg.up_axis,
            "world_frame": world, "point_frames": {lab: stats[lab]["frame"] for lab in labels},
            "start_time_s": float(grid[0]) / 1e9, "duration_s": float(grid[-1] - grid[0]) / 1e9, "streams": stats,
            "joint_streams": joint_stats,
            "resampling": {"method": "linear per point and joint between bracketing samples (rotations of TF links "
                                     "slerped)", "rate_hz": rate, "rate_rule": "config" if cfg.rate else
                           "fastest stream's median rate", "frames": len(grid), "grid": "from the latest first "
                           "stamp to the earliest last stamp of the non-static streams",
                           "invalid_when": f"bracketing samples more than {GAP_PERIODS:g} median periods apart"},
            **dropped})
        ground = ground_plane_check(markers, valid, cfg.up_axis) if points else {"checked": False,
                                                                                   "reason": "no points"}
        info["ground_plane"] = ground
        repairs: dict[str, Any] = {"joint_gaps_filled": filled} if filled else {}
        if "warning" in ground:
            warnings.warn(f"{source}: {ground['warning']}", stacklevel=2)
            repairs["warnings"] = [ground["warning"]]
        motion = Motion(markers=to_z_up(markers, cfg.up_axis), valid=valid, labels=labels, rate=rate, first_frame=0,
                        source=info, repairs=repairs,
                        joint_names=tuple(s.label for s in joints) if joints else (), joint_pos=joint_pos)
        self._plot(motion, ctx)
        return motion

    @staticmethod
    def _stat(s: Stream | None, x: Series | None, ok: np.ndarray, frame: str) -> dict[str, Any]:
        out: dict[str, Any] = {"topic": s.topic if s else "", "frame": frame, "valid_fraction": float(ok.mean())}
        if s is not None and x is not None:
            out.update(samples=len(s.values), static=x.static, duplicate_stamps=x.duplicates,
                       median_period_s=None if x.static or not np.isfinite(x.period) else x.period / 1e9)
        return out

    def _joints(self, src: Path, joints: list[Stream], series: dict[int, Series], grid: np.ndarray,
                stats: dict[str, dict[str, Any]]) -> tuple[np.ndarray | None, dict[str, int]]:
        cfg = self.config
        cols: list[np.ndarray] = []
        filled: dict[str, int] = {}
        holes: dict[str, list[list[float]]] = {}
        for s in joints:
            x = series[id(s)]
            values, ok = x.sample(grid)[:2]
            if not ok.all() and cfg.gaps == "fill":
                before = int(ok.sum())
                values, ok = fill_joint_gaps(x, grid, values, ok, cfg.max_gap)
                filled[s.label] = int(ok.sum()) - before
            if not ok.all():
                rel = (grid - grid[0]) / 1e9
                holes[s.label] = [[round(float(rel[a]), 3), round(float(rel[b - 1]), 3)] for a, b in find_gaps(ok)]
            cols.append(values[:, 0])
            stats[s.label] = {"topic": s.topic, "samples": len(s.values), "median_period_s": x.period / 1e9}
        if holes:
            first = "; ".join(f"{j} at {r[:3]} s" for j, r in list(holes.items())[:4])
            raise DataError(f"{src}: {len(holes)} joints have dropouts (no sample within {GAP_PERIODS:g} periods): "
                            f"{first}; a Motion cannot mask joint samples: set [ingest] gaps = \"fill\" with a "
                            "large enough max_gap to bridge them linearly, or select other topics",
                            path=str(src), gaps=holes)
        return (np.stack(cols, axis=1) if cols else None), filled

    def _plot(self, motion: Motion, ctx: StageContext) -> None:
        if not self.config.plot:
            return
        path = ctx.extra_path("markers.png") if motion.labels else None
        if path is not None:
            from pipeline.plots import plot_markers  # Matplotlib only when plotting

            plot_markers(motion, path)
        path = ctx.extra_path("joints.png") if motion.joint_pos is not None else None
        if path is not None and motion.joint_pos is not None:
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(9, 4))
            t = np.arange(motion.joint_pos.shape[0]) / motion.rate
            step = max(1, len(motion.joint_names) // 12)
            for j in range(0, len(motion.joint_names), step):
                ax.plot(t, motion.joint_pos[:, j], lw=1, label=motion.joint_names[j])
            ax.set(xlabel="time [s]", ylabel="position [rad or m]", title=f"{motion.source.get('file')}: "
                   f"{len(motion.joint_names)} joints @ {motion.rate:g} Hz")
            ax.legend(fontsize=6, ncol=2)
            fig.tight_layout()
            fig.savefig(path, dpi=100)
            plt.close(fig)


@hookimpl
def synergy_ingesters() -> list[type[Ingester]]:
    return [RosbagIngester]
