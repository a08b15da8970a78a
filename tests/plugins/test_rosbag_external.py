"""Optional: the rosbag ingester on the real evo bags, which are GPL-3.0 and so never in this repository.

Runs only when ``SYNERGY_EXTERNAL_BAGS`` names a folder laid out as below (the files of ``MichaelGrupp/evo``
``test/data`` @ ``26d0953d4da0f0cb56f90ba6269a15e72f69d3ad``, renamed); otherwise every test here is skipped
with that reason. ``tests/plugins/test_rosbag_ingest.py`` checks the same behaviour on bags it writes itself.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.stages import StageContext
from pipeline.testing import check_artifact_roundtrip, check_deterministic
from plugins.rosbag_ingest import RosbagIngester, RosbagIngesterConfig

LAYOUT = {"ros1/evo_tf_example.bag": "test/data/tf_example.bag",
          "ros2_sqlite3/evo_tf_example/metadata.yaml": "test/data/tf_example/metadata.yaml",
          "ros2_sqlite3/evo_tf_example/tf_example.db3": "test/data/tf_example/tf_example.db3",
          "ros2_mcap/evo_nav2_turtlebot.mcap": "test/data/nav2_turtlebot.mcap"}
VARIABLE = "SYNERGY_EXTERNAL_BAGS"


def external_folder() -> Path | None:
    """The folder ``SYNERGY_EXTERNAL_BAGS`` names, when it holds every file of LAYOUT; else None."""
    value = os.environ.get(VARIABLE, "")
    if not value:
        return None
    folder = Path(value)
    return folder if all((folder / name).is_file() for name in LAYOUT) else None


FOLDER = external_folder()
pytestmark = pytest.mark.skipif(
    FOLDER is None,
    reason=f"optional suite on the GPL-3.0 evo bags (MichaelGrupp/evo test/data): set {VARIABLE} to a folder "
           f"holding {', '.join(LAYOUT)}"
           + (f"; {os.environ[VARIABLE]!r} lacks some of them" if os.environ.get(VARIABLE) else ""))


def ingest(path: Path, **cfg):
    return RosbagIngester(RosbagIngesterConfig(**{"plot": False, **cfg})).ingest(path, StageContext())


@pytest.fixture(scope="module")
def bags() -> Path:
    assert FOLDER is not None
    return FOLDER


def test_deterministic_and_round_trips(bags, tmp_path):
    m = check_deterministic(lambda: ingest(bags / "ros2_mcap" / "evo_nav2_turtlebot.mcap", world_frame="map"))
    check_artifact_roundtrip(m, tmp_path / "motion")


def test_evo_tf_ros1_and_ros2_sqlite3_give_the_same_points(bags):
    ros1 = ingest(bags / "ros1" / "evo_tf_example.bag")
    ros2 = ingest(bags / "ros2_sqlite3" / "evo_tf_example")
    db3 = ingest(bags / "ros2_sqlite3" / "evo_tf_example" / "tf_example.db3")
    for m in (ros1, ros2, db3):
        assert m.labels == ("base_link", "base_footprint") and m.markers.shape == (517, 2, 3)
        assert m.rate == pytest.approx(10.011) and 51.5 < m.duration < 51.7 and m.valid.all()
        assert m.source["bag_topics"] == {"/tf_static": {"type": "tf2_msgs/msg/TFMessage", "messages": 1},
                                          "/tf": {"type": "tf2_msgs/msg/TFMessage", "messages": 517}}
        assert m.source["point_frames"] == {"base_link": "base_footprint", "base_footprint": "odom"}
        assert m.source["streams"]["base_link"]["static"] and m.source["stamp"] == "header"
    assert np.abs(ros1.markers - ros2.markers).max() < 1e-9 and np.array_equal(ros2.markers, db3.markers)
    footprint = ros1.markers[:, 1]
    assert np.ptp(footprint[:, 0]) > 1.0 and np.ptp(footprint[:, 1]) > 2.5  # it drives around odom
    assert ros1.source["format"] == "ros1" and ros2.source["format"] == "ros2-sqlite3"
    assert ros1.source["sha256"] == "f2d32e00a3da8a02ac92a627235bffe674c60bac858ad55679a735d7c2fd6b28"
    folder = bags / "ros2_sqlite3" / "evo_tf_example"
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(folder.iterdir()))).hexdigest()
    assert ros2.source["sha256"] == db3.source["sha256"] == digest
    assert ros2.source["files"] == ["metadata.yaml", "tf_example.db3"]
    world = ingest(bags / "ros1" / "evo_tf_example.bag", world_frame="odom")
    assert world.source["point_frames"] == {"base_link": "odom", "base_footprint": "odom"}
    assert np.allclose(world.markers[:, 0], footprint)  # base_link sits on base_footprint (static, zero offset)


def test_mcap_turtlebot_points_and_dropouts(bags):
    m = ingest(bags / "ros2_mcap" / "evo_nav2_turtlebot.mcap")
    counts = {t: v["messages"] for t, v in m.source["bag_topics"].items()}
    assert counts == {"/odom": 2639, "/tf": 5422, "/tf_static": 1, "/amcl_pose": 135}
    assert m.source["format"] == "ros2-mcap" and m.source["stamp"] == "header"
    assert m.markers.shape[1] == 35 and {"base_link", "odom", "left_wheel", "/odom", "/amcl_pose"} <= set(m.labels)
    assert m.rate == pytest.approx(27.778) and 93.0 < m.duration < 94.0 and m.source["start_time_s"] == 929.8
    base, odom = m.labels.index("base_link"), m.labels.index("/odom")
    assert np.array_equal(m.valid[:, base], m.valid[:, odom])  # same odom->base_link data, two message types
    assert np.abs(m.markers[:, base] - m.markers[:, odom])[m.valid[:, base]].max() < 1e-9
    assert 0.9 < m.valid[:, base].mean() < 1.0  # the 1.76 s dropout is masked, not filled
    assert np.isnan(m.markers[~m.valid]).all() and m.valid[:, m.labels.index("bumper")].all()  # static: always


def test_mcap_world_frame_composes_tf_tree_including_tf_static(bags):
    m = ingest(bags / "ros2_mcap" / "evo_nav2_turtlebot.mcap", world_frame="map",
               frames=("base_link", "rplidar_link"), topics=("/tf", "/amcl_pose"))
    assert m.labels == ("base_link", "rplidar_link", "/amcl_pose")
    assert set(m.source["point_frames"].values()) == {"map"}
    base, lidar, amcl = (m.markers[:, k] for k in range(3))
    both = m.valid[:, 0] & m.valid[:, 1]
    offset = lidar[both] - base[both]  # rplidar_link = base_link -> shell_link -> rplidar_link (/tf_static)
    assert np.allclose(np.linalg.norm(offset[:, :2], axis=1), 0.04, atol=1e-4)
    assert np.allclose(offset[:, 2], 0.094 + 0.099, atol=1e-3)
    seen = m.valid[:, 0] & m.valid[:, 2]  # map->odom->base_link agrees with the AMCL estimate
    assert np.median(np.linalg.norm(base[seen] - amcl[seen], axis=1)) < 0.05


def test_unknown_topic_lists_topics_with_types(bags):
    with pytest.raises(DataError, match=r"evo_tf_example.bag: topic\(s\) \['/nope'\] not in the bag; its topics are "
                                        r"/tf_static \[tf2_msgs/msg/TFMessage\] x1, /tf \[tf2_msgs/msg/TFMessage\] x517"
                       ) as err:
        ingest(bags / "ros1" / "evo_tf_example.bag", topics=("/tf", "/nope"))
    assert err.value.evidence["topics"]["/tf"] == "tf2_msgs/msg/TFMessage"


def test_unknown_frame_lists_frames(bags):
    with pytest.raises(DataError, match=r"frame\(s\) \['hand'\] not found .*frames in the bag: "
                                        r"\['base_footprint', 'base_link', 'odom'\]"):
        ingest(bags / "ros1" / "evo_tf_example.bag", frames=("base_link", "hand"))
    with pytest.raises(DataError, match=r"world_frame 'earth' is not a TF frame of the bag; frames found: \["):
        ingest(bags / "ros1" / "evo_tf_example.bag", world_frame="earth")


def test_truncated_bags(bags, tmp_path):
    for name in ("ros1/evo_tf_example.bag", "ros2_mcap/evo_nav2_turtlebot.mcap"):
        data = (bags / name).read_bytes()
        cut = tmp_path / f"cut_{Path(name).name}"
        cut.write_bytes(data[: len(data) // 2])
        with pytest.raises(DataError, match=rf"cut_{Path(name).name}: damaged, truncated or not a ros"):
            ingest(cut)
