"""The rosbag ingester on the PR2 bag of tests/data and on ROS 1, ROS 2 sqlite3 and MCAP bags written to tmp_path.

The written bags (tests/_bags.py) are checked against the values written; the same checks on the real evo bags
(GPL-3.0, never in the repository) are in test_rosbag_external.py, run when SYNERGY_EXTERNAL_BAGS is set."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Ros1Reader
from rosbags.typesys import Stores, get_typestore
from scipy.spatial.transform import Rotation

from pipeline.errors import DataError
from pipeline.stages import StageContext
from pipeline.testing import check_artifact_roundtrip, check_deterministic, check_plugin_class
from plugins.rosbag_ingest import RosbagIngester, RosbagIngesterConfig, synergy_ingesters

from .._bags import FORMATS, Drive, drive, write_bag
from ..conftest import clip

ROS2 = get_typestore(Stores.ROS2_HUMBLE)


def ingest(path: Path, ctx: StageContext | None = None, **cfg):
    return RosbagIngester(RosbagIngesterConfig(**{"plot": False, **cfg})).ingest(path, ctx or StageContext())


@pytest.fixture(scope="module")
def robot_drive() -> Drive:
    return drive()


@pytest.fixture(scope="module")
def drives(tmp_path_factory, robot_drive) -> dict[str, Path]:
    """The same drive written as a ROS 1 bag, a ROS 2 sqlite3 folder and a ROS 2 MCAP folder."""
    root = tmp_path_factory.mktemp("drives")
    return {fmt: write_bag(root / ("drive.bag" if fmt == "ros1" else fmt.replace("-", "_")), robot_drive.topics, fmt)
            for fmt in FORMATS}


# -- small synthetic bags ------------------------------------------------------------------------
def _header(ns: int, frame: str = "world"):
    t = ROS2.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
    return ROS2.types["std_msgs/msg/Header"](stamp=t, frame_id=frame)


def _pose(ns: int, x: float):
    ty = ROS2.types
    pose = ty["geometry_msgs/msg/Pose"](position=ty["geometry_msgs/msg/Point"](x=x, y=2.0, z=0.5),
                                        orientation=ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))
    return ty["geometry_msgs/msg/PoseStamped"](header=_header(ns), pose=pose)


def _joints(q: float):  # header stamps left at zero, as some drivers do
    return ROS2.types["sensor_msgs/msg/JointState"](
        header=_header(0, ""), name=["hip", "knee"], position=np.array([q, -q]), velocity=np.zeros(0),
        effort=np.zeros(0))


T0 = 1_000 * 10**9  # header stamps at 1000 s; receive times 5 ms later
POSE_NS = [T0 + i * 10**8 for i in range(31) if not 10 < i < 16]  # 10 Hz over 3 s, a 0.6 s dropout


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> Path:
    string = ROS2.types["std_msgs/msg/String"]
    return write_bag(tmp_path_factory.mktemp("bags") / "synthetic", {
        "/pose": ("geometry_msgs/msg/PoseStamped", [(ns + 5 * 10**6, _pose(ns, (ns - T0) / 1e9)) for ns in POSE_NS]),
        "/joints": ("sensor_msgs/msg/JointState",
                    [(T0 + i * 10**7, _joints(i / 100)) for i in range(301) if not 100 < i < 120]),
        "/chatter": ("std_msgs/msg/String", [(T0, string(data="hello"))]),
    }, "ros2-mcap")


# -- conformance ------------------------------------------------------------------------------------
def test_plugin_class_conforms_and_is_exported():
    check_plugin_class(RosbagIngester)
    assert RosbagIngester.name == "rosbag" and RosbagIngester.suffixes == (".bag", ".mcap", ".db3")
    assert synergy_ingesters() == [RosbagIngester]


def test_deterministic_and_round_trips(drives, tmp_path):
    m = check_deterministic(lambda: ingest(drives["ros2-mcap"], world_frame="odom"))
    check_artifact_roundtrip(m, tmp_path / "motion")


# -- the PR2 bag (tests/data) ------------------------------------------------------------------------
def test_pr2_old_ros1_bag_falls_back_and_gives_joint_space_motion():
    path = clip("pr2_joint_states_indexed.bag")
    m = ingest(path)
    assert m.markers.shape == (1598, 0, 3) and m.joint_pos is not None and m.joint_pos.shape == (1598, 42)
    assert m.joint_names[0] == "fl_caster_rotation_joint" and m.joint_names[-1] == "l_gripper_joint"
    assert m.rate == 100.0 and m.duration == pytest.approx(15.97) and m.first_frame == 0
    src = m.source
    assert src["format"] == "ros1" and src["reader"].startswith("rosbags.rosbag1.Reader")
    assert "std_msgs/msg/Header" in src["fallback_reason"] and src["stamp"] == "header"
    assert src["topics"] == {"joint_states": {"type": "sensor_msgs/msg/JointState", "messages": 1598}}
    assert src["sha256"] == "09380a2f04c3af0d375e2e37f336458a4474c3dc08da85f08fd1bff0df84ebe9"
    assert src["start_time_s"] == pytest.approx(291.566)
    # the grid falls on the 100 Hz header stamps: resampled values are the messages themselves
    store = get_typestore(Stores.ROS1_NOETIC)
    with Ros1Reader(path) as reader:
        raw = [store.deserialize_ros1(data, c.msgtype) for c, _, data in reader.messages()]
    raw.sort(key=lambda msg: (msg.header.stamp.sec, msg.header.stamp.nanosec))
    expected = np.array([msg.position for msg in raw])
    assert np.allclose(m.joint_pos, expected, atol=1e-9)


# -- a drive written as ROS 1, ROS 2 sqlite3 and MCAP ---------------------------------------------------
def _at(grid_s: np.ndarray, stamps_ns: np.ndarray, t0: int) -> np.ndarray:
    """Index into ``grid_s`` (s from the start) of each stamp (each lies on the grid)."""
    index = np.round((stamps_ns - t0) / 1e9 * 50).astype(int)
    assert np.allclose(grid_s[index], (stamps_ns - t0) / 1e9, atol=1e-9)
    return index


def test_ros1_ros2_sqlite3_and_mcap_give_the_points_and_joints_written(drives, robot_drive):
    d = robot_drive
    read = {fmt: ingest(path) for fmt, path in drives.items()}
    read["db3"] = ingest(drives["ros2-sqlite3"] / "ros2_sqlite3.db3")
    written = {topic: {"type": ty, "messages": len(items)} for topic, (ty, items) in d.topics.items()}
    for m in read.values():
        assert m.labels == ("base_footprint", "base_link", "lidar", "/pose") and m.joint_names == ("left", "right")
        assert m.rate == 50.0 and m.markers.shape == (401, 4, 3) and m.duration == pytest.approx(8.0)
        assert m.source["bag_topics"] == written and m.source["stamp"] == "header"
        assert m.source["start_time_s"] == 1000.0 and m.first_frame == 0
        assert m.source["point_frames"] == {"base_footprint": "odom", "base_link": "base_footprint",
                                            "lidar": "base_link", "/pose": "odom"}
        assert m.source["streams"]["base_link"]["static"] and m.source["streams"]["lidar"]["static"]
        assert not m.source["streams"]["base_footprint"]["static"]
    assert {fmt: read[fmt].source["format"] for fmt in FORMATS} == {fmt: fmt for fmt in FORMATS}
    assert read["db3"].source["format"] == "ros2-sqlite3"
    ros1 = read["ros1"]
    for m in read.values():
        assert np.array_equal(m.valid, ros1.valid) and np.abs(m.markers - ros1.markers)[m.valid].max() < 1e-12
        assert m.joint_pos is not None and ros1.joint_pos is not None
        assert np.abs(m.joint_pos - ros1.joint_pos).max() < 1e-12
    t = np.arange(401) / 50
    # the points are the transforms written: at each /tf stamp exactly, linear in between
    at_tf = _at(t, d.tf_ns, d.t0)
    assert np.abs(ros1.markers[at_tf, 0] - d.footprint).max() < 1e-9
    assert np.allclose(ros1.markers[:, 1], d.base_offset) and np.allclose(ros1.markers[:, 2], d.lidar_offset)
    assert np.allclose(ros1.markers[5:11, 0], np.linspace(ros1.markers[5, 0], ros1.markers[10, 0], 6))
    # the /tf dropout (3.0 s to 4.0 s, 10 periods) is masked, not filled; static links and /pose are whole
    hole = (t > 3.0 + 1e-9) & (t < 4.0 - 1e-9)
    assert np.array_equal(~ros1.valid[:, 0], hole) and np.isnan(ros1.markers[hole, 0]).all()
    assert ros1.valid[:, 1:].all()
    # the pose topic carries the same curve as /tf: they agree where both have data
    assert np.abs(ros1.markers[at_tf, 3] - d.footprint).max() < 1e-9
    assert ros1.joint_pos is not None
    assert np.abs(ros1.joint_pos[_at(t, d.joint_ns, d.t0)] - d.wheels).max() < 1e-12


def test_sha256_and_files_name_what_was_read(drives):
    ros1, folder = ingest(drives["ros1"]), ingest(drives["ros2-sqlite3"])
    db3 = ingest(drives["ros2-sqlite3"] / "ros2_sqlite3.db3")
    assert ros1.source["sha256"] == hashlib.sha256(drives["ros1"].read_bytes()).hexdigest()
    files = sorted(drives["ros2-sqlite3"].iterdir())
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in files)).hexdigest()
    assert folder.source["sha256"] == db3.source["sha256"] == digest
    assert folder.source["files"] == ["metadata.yaml", "ros2_sqlite3.db3"] and "files" not in ros1.source
    assert ingest(drives["ros2-mcap"]).source["files"] == ["metadata.yaml", "ros2_mcap.mcap"]


@pytest.mark.parametrize("fmt", FORMATS)
def test_world_frame_composes_tf_and_tf_static(drives, robot_drive, fmt):
    d = robot_drive
    m = ingest(drives[fmt], world_frame="odom", frames=("base_footprint", "base_link", "lidar"), topics=("/tf",),
               rate=10.0)
    assert m.labels == ("base_footprint", "base_link", "lidar") and m.markers.shape == (81, 3, 3)
    assert set(m.source["point_frames"].values()) == {"odom"} and m.source["world_frame"] == "odom"
    at_tf = np.round((d.tf_ns - d.t0) / 1e8).astype(int)
    assert m.valid[at_tf].all() and (~m.valid).sum() == 3 * (81 - len(at_tf))
    heading = Rotation.from_euler("z", d.yaw[:, None])
    base = d.footprint + heading.apply(d.base_offset)
    lidar = base + (heading * Rotation.from_euler("z", d.base_yaw)).apply(d.lidar_offset)
    for k, expected in enumerate((d.footprint, base, lidar)):
        assert np.abs(m.markers[at_tf, k] - expected).max() < 1e-9


# -- resampling, stamps, joints on synthetic bags -------------------------------------------------------
def test_pose_resampled_linearly_and_dropout_masked(synthetic):
    with pytest.raises(DataError, match=r"labels renames \['/hnad'\], which are not points here"):
        ingest(synthetic, topics=("/pose",), labels=("/hnad=hand",))
    m = ingest(synthetic, topics=("/pose",), rate=20.0, labels=("/pose=hand",))
    assert m.labels == ("hand",) and m.source["stamp"] == "header" and m.rate == 20.0
    assert m.markers.shape == (61, 1, 3) and m.source["start_time_s"] == 1000.0
    t = np.arange(61) / 20.0
    ok = m.valid[:, 0]
    assert np.allclose(m.markers[ok, 0, 0], t[ok], atol=1e-9)  # x = t, halfway samples interpolated
    assert np.allclose(m.markers[ok, 0, 1:], [2.0, 0.5])
    hole = (t > 1.0) & (t < 1.6)  # samples 1.0 s and 1.6 s are 6 periods apart: invalid between them
    assert not ok[hole].any() and ok[~hole].all() and np.isnan(m.markers[hole]).all()
    with pytest.raises(DataError, match="gaps in 1 markers"):
        RosbagIngester(RosbagIngesterConfig(plot=False, topics=("/pose",), rate=20.0, gaps="error")).read(
            synthetic, StageContext())


def test_joint_state_without_header_stamps_uses_receive_time_and_refuses_silent_gaps(synthetic):
    with pytest.raises(DataError, match=r"2 joints have dropouts .* gaps = \"fill\"") as err:
        ingest(synthetic, topics=("/joints",))
    assert set(err.value.evidence["gaps"]) == {"hip", "knee"}
    m = ingest(synthetic, topics=("joints",), gaps="fill", max_gap=0.5)
    assert m.source["stamp"] == "receive" and m.rate == 100.0 and m.joint_names == ("hip", "knee")
    assert m.joint_pos is not None and m.joint_pos.shape == (301, 2) and m.markers.shape == (301, 0, 3)
    assert np.allclose(m.joint_pos[:, 0], np.arange(301) / 100) and np.allclose(m.joint_pos[:, 1], -m.joint_pos[:, 0])
    assert m.repairs["joint_gaps_filled"] == {"hip": 19, "knee": 19}


def test_plots_are_written(synthetic, tmp_path):
    ingest(synthetic, StageContext(extras_dir=tmp_path), topics=("/pose", "/joints"), gaps="fill", max_gap=0.5,
           plot=True)
    assert (tmp_path / "markers.png").stat().st_size > 0 and (tmp_path / "joints.png").stat().st_size > 0


# -- errors -------------------------------------------------------------------------------------------------
def test_unknown_topic_lists_topics_with_types(drives):
    with pytest.raises(DataError, match=r"drive.bag: topic\(s\) \['/nope'\] not in the bag; its topics are "
                                        r"/tf \[tf2_msgs/msg/TFMessage\] x72, "
                                        r"/tf_static \[tf2_msgs/msg/TFMessage\] x1, "
                                        r"/pose \[geometry_msgs/msg/PoseStamped\] x161, "
                                        r"/joints \[sensor_msgs/msg/JointState\] x401; fix \[ingest\] topics") as err:
        ingest(drives["ros1"], topics=("/tf", "/nope"))
    assert err.value.evidence["topics"]["/tf"] == "tf2_msgs/msg/TFMessage"


def test_unknown_frame_lists_frames(drives):
    with pytest.raises(DataError, match=r"frame\(s\) \['hand'\] not found .*frames in the bag: "
                                        r"\['base_footprint', 'base_link', 'lidar', 'odom'\]"):
        ingest(drives["ros1"], frames=("base_link", "hand"))
    with pytest.raises(DataError, match=r"world_frame 'earth' is not a TF frame of the bag; frames found: \["):
        ingest(drives["ros2-mcap"], world_frame="earth")


def test_unsupported_type_and_no_supported_topics(synthetic, tmp_path):
    with pytest.raises(DataError, match=r"unsupported message type on /chatter \[std_msgs/msg/String\]; supported "
                                        r"types: geometry_msgs/msg/PoseStamped, .*sensor_msgs/msg/JointState"):
        ingest(synthetic, topics=("/pose", "/chatter"))
    only = write_bag(tmp_path / "only_strings",
                     {"/chatter": ("std_msgs/msg/String", [(T0, ROS2.types["std_msgs/msg/String"](data="x"))])})
    with pytest.raises(DataError, match=r"no topic of a supported type; the bag has /chatter \[std_msgs/msg/String\]"):
        ingest(only)


def test_folder_that_is_not_a_bag(tmp_path):
    (tmp_path / "notes.txt").write_text("no bag here")
    with pytest.raises(DataError, match=r"a folder but not a ROS 2 bag \(no metadata.yaml; it holds \['notes.txt'\]"):
        ingest(tmp_path)


def test_empty_junk_and_truncated_files(drives, tmp_path):
    empty = tmp_path / "empty.bag"
    empty.write_bytes(b"")
    with pytest.raises(DataError, match=r"empty.bag: the file is empty \(0 bytes\)"):
        ingest(empty)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all" * 10)
    with pytest.raises(DataError, match=r"junk.mcap: not a ROS bag"):
        ingest(junk)
    for path in (drives["ros1"], clip("pr2_joint_states_indexed.bag"), drives["ros2-mcap"] / "ros2_mcap.mcap"):
        data = path.read_bytes()
        cut = tmp_path / f"cut_{path.name}"
        cut.write_bytes(data[: len(data) // 2])
        with pytest.raises(DataError, match=rf"cut_{path.name}: damaged, truncated or not a ros"):
            ingest(cut)
