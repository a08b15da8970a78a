"""Joint-space motions (JointState bags) skip marker retargeting when their joints match the robot."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import Motion
from pipeline.errors import DataError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.testing import check_plugin_class
from plugins.joint_retarget import JointRetargeter, JointRetargeterConfig
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.rosbag_ingest import RosbagIngester, RosbagIngesterConfig

from ..conftest import clip


def joint_motion(names, values, rate=50.0):
    values = np.asarray(values, float)
    return Motion(markers=np.zeros((len(values), 0, 3)), valid=np.zeros((len(values), 0), bool), labels=(),
                  rate=rate, joint_names=tuple(names), joint_pos=values, source={"file": "joints.bag"})


def test_matching_joints_are_copied_and_the_rest_hold_the_pose():
    robot = load_robot("hoap2")
    t = np.linspace(0, 1, 51)
    motion = joint_motion(["r_elbow", "l_knee_motor"], np.c_[-0.5 * t, 0.3 + 0.2 * t])
    traj = JointRetargeter(JointRetargeterConfig(joint_map={"l_knee_motor": "l_knee"})).retarget(motion,
                                                                                                StageContext())
    stand = robot.split_q(robot.pose_q("stand"))[2]
    assert traj.joint_pos.shape == (51, 21) and traj.rate == 50.0
    assert np.allclose(traj.joint_pos[:, robot.joint_names.index("r_elbow")], -0.5 * t)
    assert np.allclose(traj.joint_pos[:, robot.joint_names.index("l_knee")], 0.3 + 0.2 * t)
    held = robot.joint_names.index("waist_pitch")
    assert np.allclose(traj.joint_pos[:, held], stand[held])
    assert traj.report["joints_from_motion"] == ["l_knee", "r_elbow"]


def test_the_pr2_bag_does_not_match_hoap2_and_says_how_to_map():
    motion = RosbagIngester(RosbagIngesterConfig()).read(clip("pr2_joint_states_indexed.bag"), StageContext())
    with pytest.raises(DataError, match=r"none of the motion's 42 joints .* is a joint of hoap2 .* joint_map"):
        JointRetargeter().retarget(motion, StageContext())


def test_out_of_limit_angles_name_frame_and_joint():
    with pytest.raises(DataError, match=r"frame 2: joint l_knee = 3.0000 rad is outside"):
        JointRetargeter().retarget(joint_motion(["l_knee"], [[0.1], [0.2], [3.0]]), StageContext())


def test_riley_points_joint_space_motions_to_the_joints_retargeter():
    with pytest.raises(DataError, match=r"a joint-space motion \(1 joints, no markers\); retarget it with "
                                        r"\[retarget\] plugin = \"joints\""):
        RileyRetargeter(RileyConfig(plot=False)).retarget(joint_motion(["l_knee"], [[0.1], [0.2]]), StageContext())


def test_conforms():
    check_plugin_class(JointRetargeter)
