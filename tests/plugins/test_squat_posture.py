"""The default squat's null-space target: the demonstration's posture at each squat depth (plugins.squat._posture)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.robot import load_robot
from plugins.squat._compare import com_height_above_soles, depth_profile
from plugins.squat._posture import BINS, demonstration_posture

from .test_select_manipulability import retargeted_squat


@pytest.fixture(scope="module")
def demo():
    return retargeted_squat()


def test_the_target_is_the_start_pose_moved_as_the_human_s_joints_at_the_same_depth(demo):
    robot = load_robot("hoap2")
    start = robot.pose_q("stand")[7:]
    posture = demonstration_posture(robot, demo, start)
    qs = np.array([robot.q(p, o, j) for p, o, j in zip(demo.base_pos, demo.base_quat, demo.joint_pos, strict=True)])
    table = depth_profile(demo.joint_pos, com_height_above_soles(robot, qs), bins=BINS)
    assert np.allclose(posture(0.0), start)  # standing: the robot's own start pose
    assert np.allclose(posture(0.5 / BINS), start)  # the standing bin's centre: no displacement
    assert np.allclose(posture(1.0), start + table[-1])  # the deepest: the human's deepest displacement
    centre = (7 + 0.5) / BINS
    assert np.allclose(posture(centre), start + table[7])
    assert np.allclose(posture(centre + 0.5 / BINS), start + (table[7] + table[8]) / 2)  # linear between centres
    assert np.allclose(posture(-0.3), posture(0.0)) and np.allclose(posture(1.7), posture(1.0))  # clipped phase
    # the human's squat moves the arms: the target at the bottom does too (elbows, shoulders; summed > 1 rad)
    arms = list(robot.joint_group_indices("arms"))
    assert np.abs(posture(1.0)[arms] - start[arms]).sum() > 1.0


def test_a_demonstration_that_does_not_squat_says_so(demo):
    robot = load_robot("hoap2")
    still = dataclasses.replace(demo, **{f: np.repeat(getattr(demo, f)[:1], demo.n_frames, axis=0)
                                         for f in ("joint_pos", "base_pos", "base_quat")})
    with pytest.raises(InputError, match=r"the CoM height varies by 0\.00 mm only: no squat to compare"):
        demonstration_posture(robot, still, robot.pose_q("stand")[7:])
