"""Small ROS bags written by ``rosbags``' own writers, for the tests that need a real bag file.

:func:`write_bag` writes the same messages as a ROS 1 ``.bag`` (Noetic typestore, which lacks tf2_msgs: its
one-line definition is added here; ROS 1 serialisation), a ROS 2 sqlite3 bag folder or a ROS 2 MCAP bag folder
(Humble typestore, CDR). Messages are given store-neutral as ``(msgtype, fields)`` built by :func:`tf`,
:func:`pose` and :func:`joints`; :func:`drive` is a made-up mobile robot (odom -> base_footprint on /tf,
base_footprint -> base_link -> lidar on /tf_static, its pose on /pose, two wheel joints on /joints) whose
written values the tests compare with what the ingester reads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

ROS1 = get_typestore(Stores.ROS1_NOETIC)
ROS1.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"))
ROS2 = get_typestore(Stores.ROS2_HUMBLE)
FORMATS = ("ros1", "ros2-sqlite3", "ros2-mcap")

Message = tuple[str, dict[str, Any]]  # (msgtype, fields) before it is built for one typestore
Topics = dict[str, tuple[str, list[tuple[int, Message]]]]  # topic -> (msgtype, [(receive ns, message)])


def tf(stamp_ns: int, links: list[tuple[str, str, np.ndarray, np.ndarray]]) -> Message:
    """A tf2_msgs/TFMessage: one TransformStamped per (parent, child, xyz, quaternion xyzw)."""
    return "tf2_msgs/msg/TFMessage", {"transforms": [
        ("geometry_msgs/msg/TransformStamped", {"header": _header(stamp_ns, parent), "child_frame_id": child,
                                                 "transform": ("geometry_msgs/msg/Transform", {
                                                     "translation": _xyz("geometry_msgs/msg/Vector3", xyz),
                                                     "rotation": _quat(quat)})})
        for parent, child, xyz, quat in links]}


def pose(stamp_ns: int, frame: str, xyz: np.ndarray) -> Message:
    """A geometry_msgs/PoseStamped at ``xyz`` (identity orientation) in ``frame``."""
    return "geometry_msgs/msg/PoseStamped", {"header": _header(stamp_ns, frame), "pose": (
        "geometry_msgs/msg/Pose", {"position": _xyz("geometry_msgs/msg/Point", xyz),
                                   "orientation": _quat(np.array([0.0, 0.0, 0.0, 1.0]))})}


def joints(stamp_ns: int, names: list[str], positions: np.ndarray) -> Message:
    """A sensor_msgs/JointState with positions only (velocity and effort empty)."""
    return "sensor_msgs/msg/JointState", {"header": _header(stamp_ns, ""), "name": list(names),
                                          "position": np.asarray(positions, np.float64),
                                          "velocity": np.zeros(0), "effort": np.zeros(0)}


def _header(stamp_ns: int, frame: str) -> Message:
    stamp = ("builtin_interfaces/msg/Time", {"sec": stamp_ns // 10**9, "nanosec": stamp_ns % 10**9})
    return "std_msgs/msg/Header", {"stamp": stamp, "frame_id": frame}


def _xyz(msgtype: str, xyz: np.ndarray) -> Message:
    return msgtype, {"x": float(xyz[0]), "y": float(xyz[1]), "z": float(xyz[2])}


def _quat(q: np.ndarray) -> Message:
    return "geometry_msgs/msg/Quaternion", {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])}


def build(store: Any, value: Any) -> Any:
    """``value`` with every (msgtype, fields) built as ``store``'s message class (ROS 1 Header gets seq 0;
    ROS 1 time is a builtin_interfaces/Time in rosbags' ROS 1 store too)."""
    if isinstance(value, list):
        return [build(store, v) for v in value]
    if not (isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], dict)):
        return value
    msgtype, fields = value
    built = {key: build(store, v) for key, v in fields.items()}
    if msgtype == "std_msgs/msg/Header" and "seq" in store.types[msgtype].__dataclass_fields__:
        built["seq"] = 0
    return store.types[msgtype](**built)


def write_bag(path: Path, topics: Topics, fmt: str = "ros2-mcap") -> Path:
    """Write ``topics`` as a bag of format ``fmt`` (one of FORMATS) at ``path`` (a file for ros1, a folder
    for ROS 2) and return ``path``."""
    if fmt == "ros1":
        with Ros1Writer(path) as writer:
            for topic, (msgtype, items) in topics.items():
                conn = writer.add_connection(topic, msgtype, typestore=ROS1)
                for ns, message in items:
                    writer.write(conn, ns, ROS1.serialize_ros1(build(ROS1, message), msgtype))
        return path
    plugin = {"ros2-sqlite3": StoragePlugin.SQLITE3, "ros2-mcap": StoragePlugin.MCAP}[fmt]
    with Ros2Writer(path, version=9, storage_plugin=plugin) as writer2:
        for topic, (msgtype, items) in topics.items():
            conn2 = writer2.add_connection(topic, msgtype, typestore=ROS2)
            for ns, message in items:
                writer2.write(conn2, ns, ROS2.serialize_cdr(build(ROS2, message), msgtype))
    return path


@dataclass(frozen=True)
class Drive:
    """What :func:`drive` wrote: stamps [ns] and the values of each stream."""

    t0: int
    tf_ns: np.ndarray  # (N,) stamps of the /tf samples written (10 Hz, a dropout left out)
    footprint: np.ndarray  # (N, 3) base_footprint in odom
    yaw: np.ndarray  # (N,) base_footprint heading [rad]
    base_offset: np.ndarray  # base_link in base_footprint (static)
    lidar_offset: np.ndarray  # lidar in base_link (static; base_link is yawed by base_yaw)
    base_yaw: float
    pose_ns: np.ndarray  # (P,) /pose stamps (20 Hz, no dropout)
    joint_ns: np.ndarray  # (J,) /joints stamps (50 Hz)
    wheels: np.ndarray  # (J, 2) left, right wheel angles
    topics: Topics


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])


def drive(t0_s: int = 1000, seconds: float = 8.0, dropout: tuple[float, float] = (3.0, 4.0)) -> Drive:
    """A robot driving a curve in odom for ``seconds`` from ``t0_s``: /tf (10 Hz, no samples strictly inside
    ``dropout`` [s from start]), /tf_static (one message, two links), /pose (20 Hz, base_footprint's position
    in odom from the same curve), /joints (50 Hz, wheels "left"/"right"). Receive times are stamps + 2 ms."""
    t0, late = t0_s * 10**9, 2 * 10**6

    def curve(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xyz = np.stack([0.4 * t, 1.5 * np.sin(0.5 * t), np.zeros_like(t)], axis=1)
        return xyz, np.arctan2(0.75 * np.cos(0.5 * t), 0.4 * np.ones_like(t))

    t_tf = np.arange(int(seconds * 10) + 1) / 10
    t_tf = t_tf[~((t_tf > dropout[0] + 1e-9) & (t_tf < dropout[1] - 1e-9))]
    tf_ns = t0 + np.round(t_tf * 1e9).astype(np.int64)
    footprint, yaw = curve(t_tf)
    base_offset, lidar_offset, base_yaw = np.array([0.05, 0.0, 0.1]), np.array([0.04, 0.0, 0.19]), np.pi / 2
    static = tf(t0, [("base_footprint", "base_link", base_offset, _yaw_quat(base_yaw)),
                     ("base_link", "lidar", lidar_offset, _yaw_quat(0.0))])
    t_pose = np.arange(int(seconds * 20) + 1) / 20
    pose_ns = t0 + np.round(t_pose * 1e9).astype(np.int64)
    t_joint = np.arange(int(seconds * 50) + 1) / 50
    joint_ns = t0 + np.round(t_joint * 1e9).astype(np.int64)
    wheels = np.stack([3.0 * t_joint, 2.5 * t_joint], axis=1)
    topics: Topics = {
        "/tf": ("tf2_msgs/msg/TFMessage", [(int(ns) + late, tf(int(ns), [("odom", "base_footprint", p, _yaw_quat(a))]))
                                           for ns, p, a in zip(tf_ns, footprint, yaw, strict=True)]),
        "/tf_static": ("tf2_msgs/msg/TFMessage", [(t0 + late, static)]),
        "/pose": ("geometry_msgs/msg/PoseStamped", [(int(ns) + late, pose(int(ns), "odom", p))
                                                    for ns, p in zip(pose_ns, curve(t_pose)[0], strict=True)]),
        "/joints": ("sensor_msgs/msg/JointState", [(int(ns) + late, joints(int(ns), ["left", "right"], w))
                                                   for ns, w in zip(joint_ns, wheels, strict=True)]),
    }
    return Drive(t0, tf_ns, footprint, yaw, base_offset, lidar_offset, base_yaw, pose_ns, joint_ns, wheels, topics)
