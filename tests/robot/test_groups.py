"""robot.toml [groups] and [tasks]: joint groups are data, checked when the robot loads (issue #21 problem 5)."""

from __future__ import annotations

import pytest

from pipeline.errors import RobotError
from pipeline.robot import load_robot
from pipeline.robot.description import COMPOSED_GROUPS, REQUIRED_GROUPS, load_description
from pipeline.robot.model import Robot

from ._edited import edited_robot_folder


@pytest.mark.parametrize("name", ["hoap2", "kid"])
def test_every_robot_declares_the_required_groups_in_joint_order(name):
    robot = load_robot(name)
    for group in REQUIRED_GROUPS:
        joints = robot.joint_group(group)
        assert joints and set(joints) <= set(robot.joint_names)
        idx = robot.joint_group_indices(group)
        assert [robot.joint_names[i] for i in idx] == list(joints) and list(idx) == sorted(idx)
    for whole, (a, b) in COMPOSED_GROUPS.items():
        assert set(robot.joint_group(whole)) == set(robot.joint_group(a)) | set(robot.joint_group(b))
    # legs and the upper body split the joints; "hands" is absent: neither robot has hand joints
    assert sorted(robot.joint_group_indices("legs") + robot.joint_group_indices("upper_body")) == list(range(robot.n))
    assert "hands" not in robot.description.groups


def test_the_groups_follow_the_model_not_the_names():
    hoap2, kid = load_robot("hoap2"), load_robot("kid")
    assert len(hoap2.joint_group("right_arm")) == 4 and len(kid.joint_group("right_arm")) == 3
    assert hoap2.joint_group("waist") == ("waist_pitch",) and kid.joint_group("waist") == ("waist_yaw", "waist_pitch")
    # kid's hips are yaw-roll-pitch, HOAP-2's yaw-pitch-roll: each group comes back in its robot's joint order
    assert kid.joint_group("left_leg")[:3] == ("l_hip_yaw", "l_hip_roll", "l_hip_pitch")
    assert hoap2.joint_group("left_leg")[:3] == ("l_hip_yaw", "l_hip_pitch", "l_hip_roll")


def test_asking_for_an_undeclared_group_names_robot_toml_and_the_fix():
    robot = load_robot("kid")
    with pytest.raises(RobotError, match=r"kid/robot.toml: no joint group 'hands' in \[groups\]; add hands = \[joint"):
        robot.joint_group("hands")


@pytest.mark.parametrize(("edit", "message"), [
    (('waist = ["waist_yaw", "waist_pitch"]', 'waist = ["waist_yaw", "waist_roll"]'),
     r"robot.toml: \[groups\] waist names \['waist_roll'\], not joints of kid.xml; its joints are l_hip_yaw"),
    (('waist = ["waist_yaw", "waist_pitch"]', 'waist = ["waist_yaw", "waist_yaw"]'),
     r"robot.toml: \[groups\] waist lists \['waist_yaw'\] more than once; list each joint once"),
    (('waist = ["waist_yaw", "waist_pitch"]\n', ''),
     r"robot.toml: \[groups\] lacks waist; every robot declares legs, left_leg"),
    (('waist = ["waist_yaw", "waist_pitch"]', 'waist = "waist_yaw"'),
     r"robot.toml: \[groups\] waist must be a list of joint names; each a list of the MJCF"),
    (('right_arm = ["r_shoulder_pitch", "r_shoulder_roll", "r_elbow"]', 'right_arm = ["r_shoulder_pitch"]'),
     r"robot.toml: \[groups\] arms must be exactly left_arm and right_arm together"),
    (('right_hand = "r_hand"', 'right_hand = "r_fist"'),
     r"robot.toml: \[frames\] right_hand = 'r_fist' is no site or body of kid.xml; name one of its sites"),
    (('[tasks.squat]\n', '[tasks]\nsquat = 3\n'),
     r"robot.toml: \[tasks\] must hold one table per task"),
])
def test_a_bad_groups_or_frames_table_is_refused_when_the_robot_loads(tmp_path, edit, message):
    folder = edited_robot_folder(tmp_path, "kid", *edit)
    with pytest.raises(RobotError, match=message) as caught:
        Robot(load_description(folder))
    assert str(folder / "robot.toml") in str(caught.value)


def test_a_robot_toml_without_groups_is_refused(tmp_path):
    folder = edited_robot_folder(tmp_path, "kid", "[groups]", "[no_groups]")
    with pytest.raises(RobotError, match=r"robot.toml: missing key 'groups'; see models/.*/robot.toml for the format"):
        load_description(folder)
