"""``rosbag`` executor: export a RobotTrajectory as a ROS 2 bag for ROS-based drivers.

The bag holds one ``trajectory_msgs/msg/JointTrajectory`` with every frame as a point (positions and
finite-difference velocities, ``time_from_start`` = frame / rate) and one ``sensor_msgs/msg/JointState``
per frame, stamped ``start_time + frame / rate``. Storage is MCAP or SQLite 3 (rosbags, ROS 2 Humble types).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureSpace, Policy, RobotTrajectory, Rollout
from pipeline.errors import ConfigError, InputError
from pipeline.stages import Executor, StageContext

TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"
JOINT_STATE = "sensor_msgs/msg/JointState"


@dataclass(frozen=True)
class RosbagExecutorConfig:
    storage: Literal["mcap", "sqlite3"] = "mcap"
    trajectory_topic: str = "/joint_trajectory"
    joint_state_topic: str = "/joint_states"
    frame_id: str = "base_link"
    start_time: float = 0.0
    """[s] ROS time of frame 0 (header stamps and bag timestamps)."""
    path: str = ""
    """Bag folder to write; empty: ``trajectory_bag`` beside the artifact (the run's extras)."""


class RosbagExecutor(Executor):
    """Write a trajectory as a ROS 2 bag (JointTrajectory + JointState per frame, MCAP or SQLite)."""

    name = "rosbag"
    version = "0.1.0"
    accepts = ("robot_trajectory",)
    input_required = True
    Config = RosbagExecutorConfig
    config: RosbagExecutorConfig

    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout:
        cfg = self.config
        if not isinstance(item, RobotTrajectory):
            raise InputError("the rosbag executor exports RobotTrajectory artifacts; give it a retarget output")
        if cfg.storage not in ("mcap", "sqlite3"):
            raise ConfigError(f"[execute] storage must be 'mcap' or 'sqlite3', got {cfg.storage!r}")
        path = Path(cfg.path) if cfg.path else ctx.extra_path("trajectory_bag")
        if path is None:
            raise ConfigError("[execute] the rosbag executor needs a place for the bag: set path, or run it in "
                              "a run folder")
        if path.exists():
            shutil.rmtree(path)  # rosbags refuses to overwrite; this stage owns the folder
        counts = write_bag(item, path, cfg)
        n = item.n_frames
        stats: dict[str, Any] = {"bag_path": str(path), "storage": cfg.storage, "messages": counts,
                                 "duration_s": (n - 1) / item.rate, "frames": n}
        return Rollout(robot=item.robot, backend="rosbag", joint_names=item.joint_names,
                       time=np.arange(n) / item.rate, joint_pos=item.joint_pos, joint_target=item.joint_pos,
                       base_pos=item.base_pos, base_quat=item.base_quat, com=np.zeros((n, 3)),
                       zmp=np.full((n, 2), np.nan), contacts=np.zeros((n, 2), dtype=bool),
                       support_margin=np.full(n, np.nan), reward=np.zeros(n), fell=False, summary_stats=stats)


def _stamp(t: float) -> tuple[int, int]:
    ns = round(t * 1e9)
    return ns // 1_000_000_000, ns % 1_000_000_000


def write_bag(traj: RobotTrajectory, path: Path, cfg: RosbagExecutorConfig) -> dict[str, int]:
    """Write the bag folder; returns the number of messages per topic."""
    from rosbags.rosbag2 import StoragePlugin, Writer  # imported here: listing the plugins does not need rosbags
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    Time, Duration = ts.types["builtin_interfaces/msg/Time"], ts.types["builtin_interfaces/msg/Duration"]
    Header = ts.types["std_msgs/msg/Header"]
    Point = ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    names = list(traj.joint_names)
    q = np.asarray(traj.joint_pos, dtype=np.float64)
    dq = np.gradient(q, 1.0 / traj.rate, axis=0) if traj.n_frames > 1 else np.zeros_like(q)
    empty = np.zeros(0, dtype=np.float64)
    plugin = StoragePlugin.MCAP if cfg.storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        c_traj = writer.add_connection(cfg.trajectory_topic, TRAJECTORY, typestore=ts)
        c_state = writer.add_connection(cfg.joint_state_topic, JOINT_STATE, typestore=ts)
        t0 = _stamp(cfg.start_time)
        points = [Point(positions=q[k].copy(), velocities=dq[k].copy(), accelerations=empty, effort=empty,
                        time_from_start=Duration(*_stamp(k / traj.rate))) for k in range(traj.n_frames)]
        msg = ts.types[TRAJECTORY](header=Header(stamp=Time(*t0), frame_id=cfg.frame_id), joint_names=names,
                                   points=points)
        writer.write(c_traj, round(cfg.start_time * 1e9), ts.serialize_cdr(msg, TRAJECTORY))
        for k in range(traj.n_frames):
            t = cfg.start_time + k / traj.rate
            state = ts.types[JOINT_STATE](header=Header(stamp=Time(*_stamp(t)), frame_id=cfg.frame_id), name=names,
                                          position=q[k].copy(), velocity=dq[k].copy(), effort=empty)
            writer.write(c_state, round(t * 1e9), ts.serialize_cdr(state, JOINT_STATE))
    return {cfg.trajectory_topic: 1, cfg.joint_state_topic: traj.n_frames}


@hookimpl
def synergy_executors() -> list[type[Executor]]:
    return [RosbagExecutor]
