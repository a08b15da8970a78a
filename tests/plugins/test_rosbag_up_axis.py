"""Bags whose data are not z up (issue #18, class 9): the fitted ground plane warns and ``up_axis`` fixes it.

Bags are written with rosbags' own writers (tests/_bags.py): a pose and a TF child driving a circle of
radius 2 m on a floor, with the floor's normal along z (ROS) or along y (a y-up capture frame).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from pipeline.stages import StageContext
from plugins.rosbag_ingest import RosbagIngester, RosbagIngesterConfig

from .._bags import pose, tf, write_bag

T0 = 1000 * 10**9


def _circle(n: int = 100) -> np.ndarray:
    a = np.linspace(0.0, 1.5 * np.pi, n)
    return np.stack([2.0 * np.cos(a), 2.0 * np.sin(a), np.full(n, 0.05)], axis=-1)  # (n, 3), floor z = 0.05


def _bag(tmp_path, floor_up: str, fmt: str = "ros2-mcap"):
    track = _circle()
    if floor_up == "y":  # the same drive in a y-up frame: x forward, y up, z = -left
        track = np.stack([track[:, 0], track[:, 2], -track[:, 1]], axis=-1)
    stamps = [T0 + k * 20_000_000 for k in range(len(track))]  # 50 Hz
    topics = {
        "/pose": ("geometry_msgs/msg/PoseStamped", [(s + 1000, pose(s, "map", p))
                                                   for s, p in zip(stamps, track, strict=True)]),
        "/tf": ("tf2_msgs/msg/TFMessage", [(s + 1000, tf(s, [("map", "robot", p, np.array([0, 0, 0, 1.0]))]))
                                           for s, p in zip(stamps, track, strict=True)]),
    }
    return write_bag(tmp_path / ("bag.bag" if fmt == "ros1" else "bag"), topics, fmt), track


def _read(path, **cfg):
    return RosbagIngester(RosbagIngesterConfig(plot=False, **cfg)).read(path, StageContext(show_progress=False))


@pytest.mark.parametrize("fmt", ["ros1", "ros2-mcap"])
def test_a_y_up_bag_read_as_z_up_warns_naming_the_axis_to_set(tmp_path, fmt):
    path, track = _bag(tmp_path, "y", fmt)
    with pytest.warns(UserWarning, match=r"normal \(0\.00, 1\.00, 0\.00\) 90 deg from z: the bag looks y up; "
                                         r"set \[ingest\] up_axis = \"y\" if it is"):
        m = _read(path)
    ground = m.source["ground_plane"]
    assert ground["checked"] and ground["nearest_axis"] == "y" and ground["tilt_from_up_deg"] == 90.0
    assert m.repairs["warnings"] == [ground["warning"]]
    assert m.labels == ("robot", "/pose") and m.rate == 50.0 and m.markers.shape == (100, 2, 3)
    assert np.allclose(m.markers[:, 1], track, atol=1e-9)  # as written: z up assumed, nothing rotated


def test_setting_up_axis_y_rotates_the_bag_z_up_and_the_warning_goes(tmp_path):
    path, _ = _bag(tmp_path, "y")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = _read(path, up_axis="y")
    assert m.source["ground_plane"]["checked"] and "warning" not in m.source["ground_plane"]
    assert m.source["up_axis"] == "y" and "warnings" not in m.repairs
    assert np.allclose(m.markers[:, 1], _circle(), atol=1e-9)  # back to the z-up drive
    assert np.allclose(m.markers[:, 1, 2], 0.05)


def test_a_z_up_bag_passes_the_check_and_a_straight_line_is_not_checked(tmp_path):
    path, _ = _bag(tmp_path, "z")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = _read(path)
    assert m.source["ground_plane"]["checked"] and m.source["ground_plane"]["tilt_from_up_deg"] < 1e-6
    line = np.stack([np.linspace(0, 3, 50), np.zeros(50), np.zeros(50)], axis=-1)
    stamps = [T0 + k * 20_000_000 for k in range(50)]
    bag = write_bag(tmp_path / "line", {"/pose": ("geometry_msgs/msg/PoseStamped", [
        (s + 1000, pose(s, "map", p)) for s, p in zip(stamps, line, strict=True)])})
    ground = _read(bag).source["ground_plane"]
    assert not ground["checked"] and "do not span a plane" in ground["reason"]
