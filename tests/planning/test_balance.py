"""pipeline.planning.balance: the held ends and the refusals of the ZMP re-plan (the plan itself is played in
tests/plugins/test_mujoco_balance.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.errors import InputError
from pipeline.planning.balance import hold_ends, plan_balance
from pipeline.robot import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def stand(robot, frames: int, rate: float = 50.0) -> RobotTrajectory:
    base, quat, joints = robot.split_q(robot.pose_q("stand"))
    ramp = np.linspace(0.0, 0.1, frames)[:, None]
    return RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(base, (frames, 1)), base_quat=np.tile(quat, (frames, 1)),
                           joint_pos=np.clip(joints + ramp * np.ones(robot.n), robot.lower, robot.upper))


def test_hold_ends_repeats_the_first_and_last_frame(robot):
    traj = stand(robot, 10)
    held = hold_ends(traj, 0.1)  # 5 frames at 50 Hz on either side
    assert held.n_frames == 20 and held.rate == traj.rate
    np.testing.assert_array_equal(held.joint_pos[:6], np.tile(traj.joint_pos[0], (6, 1)))
    np.testing.assert_array_equal(held.joint_pos[-6:], np.tile(traj.joint_pos[-1], (6, 1)))
    np.testing.assert_array_equal(held.joint_pos[5:15], traj.joint_pos)
    assert hold_ends(traj, 0.0) is traj


def test_the_plan_refuses_a_short_trajectory_and_a_margin_wider_than_the_sole(robot):
    with pytest.raises(InputError, match=r"needs a trajectory longer than 9 frames .* got 5"):
        plan_balance(robot, stand(robot, 5))
    with pytest.raises(InputError, match=r"margin = 0.5 m must be >= 0 and below half the sole width"):
        plan_balance(robot, stand(robot, 40), margin=0.5)
