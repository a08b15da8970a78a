"""pipeline.planning.plan_zmp: the multibody ZMP of planned frames (against closed forms) and the stance-sole test."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.planning.footstep_gait import Gait
from pipeline.planning.plan_zmp import inside_stance_sole, multibody_zmp, single_support_inside
from pipeline.robot import load_robot
from pipeline.robot.model import Robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("hoap2")


def _frames(robot: Robot, base_pos: np.ndarray, joints: np.ndarray, rate: float) -> RobotTrajectory:
    n = len(base_pos)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=rate, base_pos=base_pos,
                           base_quat=quat, joint_pos=joints)


def test_a_still_pose_has_its_zmp_under_the_com(robot: Robot) -> None:
    base, _, joints = robot.split_q(robot.pose_q("stand"))
    traj = _frames(robot, np.tile(np.add(base, [0.1, -0.2, 0.0]), (20, 1)), np.tile(joints, (20, 1)), 100.0)
    zmp = multibody_zmp(robot, traj)
    com = robot.com(robot.q(traj.base_pos[0], traj.base_quat[0], joints))
    np.testing.assert_allclose(zmp, np.tile(com[:2], (20, 1)), atol=1e-12)


def test_a_rigid_translation_gives_the_cart_table_zmp(robot: Robot) -> None:
    """Pure translation has no angular momentum about the CoM, so the ZMP is x - z a / g (a constant
    acceleration: the finite differences are exact away from the two end frames)."""
    rate, a = 100.0, np.array([0.8, -0.5])
    t = np.arange(40) / rate
    base, _, joints = robot.split_q(robot.pose_q("stand"))
    pos = np.tile(base, (40, 1))
    pos[:, :2] += 0.5 * a * t[:, None] ** 2
    traj = _frames(robot, pos, np.tile(joints, (40, 1)), rate)
    zmp = multibody_zmp(robot, traj)
    com = np.array([robot.com(robot.q(pos[k], traj.base_quat[k], joints)) for k in range(40)])
    expected = com[:, :2] - com[:, 2:3] * a / GRAVITY
    np.testing.assert_allclose(zmp[2:-2], expected[2:-2], atol=1e-9)
    assert np.abs(expected[2:-2] - com[2:-2, :2]).max() > 0.01  # the acceleration moves it (z a / g > 1 cm)


def test_a_swinging_arm_moves_the_zmp_off_the_com(robot: Robot) -> None:
    """The base still, one shoulder swinging fast: the CoM barely moves but the arm's angular momentum rate
    moves the ZMP (what the cart-table model of the planned CoM leaves out)."""
    rate = 100.0
    t = np.arange(60) / rate
    base, _, joints = robot.split_q(robot.pose_q("stand"))
    q = np.tile(joints, (60, 1))
    q[:, robot.joint_names.index(robot.joint_group("left_arm")[0])] += 0.6 * np.sin(2 * np.pi * 3.0 * t)
    traj = _frames(robot, np.tile(base, (60, 1)), q, rate)
    zmp = multibody_zmp(robot, traj)
    com = np.array([robot.com(robot.q(traj.base_pos[k], traj.base_quat[k], q[k])) for k in range(60)])
    acc = np.gradient(np.gradient(com, 1 / rate, axis=0), 1 / rate, axis=0)
    cart = com[:, :2] - com[:, 2:3] * acc[:, :2] / (acc[:, 2:3] + GRAVITY)
    assert np.abs(zmp - cart)[2:-2, 0].max() > 0.005  # measured 8.6 mm (the CoM itself moves 4.3 mm)


def _gait(zmp_rows: int) -> Gait:
    """Left sole in stance at (1, 0) turned by 90 degrees, the right one in the air; a double-support last frame."""
    pos = np.zeros((zmp_rows, 2, 3))
    pos[:, 0, :2] = [1.0, 0.0]
    pos[:, 1, :2] = [0.5, 0.0]
    contacts = np.zeros((zmp_rows, 2), bool)
    contacts[:, 0] = True
    contacts[-1, 1] = True
    return Gait(time=np.arange(zmp_rows) / 100.0, sole_pos=pos, sole_yaw=np.full((zmp_rows, 2), np.pi / 2),
                sole_pitch=np.zeros((zmp_rows, 2)), contacts=contacts, zmp=np.zeros((zmp_rows, 2)), footsteps=())


def test_inside_the_stance_sole_follows_its_yaw_and_the_margin() -> None:
    size = (0.2, 0.1)  # length along the sole's x (world y at 90 degrees), width across
    zmp = np.array([[1.0, 0.09],   # 9 cm along: inside the 10 cm half length
                    [1.025, 0.0],  # 2.5 cm across: inside the 5 cm half width
                    [1.06, 0.0],   # 6 cm across: outside
                    [1.0, 0.0]])   # the sole's centre, but a double-support frame: not counted
    assert inside_stance_sole(zmp, _gait(4), size, 0.0).tolist() == [True, True, False, False]
    assert inside_stance_sole(zmp, _gait(4), size, 0.02).tolist() == [False, True, False, False]
    assert single_support_inside(zmp, _gait(4), size, 0.0) == pytest.approx(2 / 3)
