"""CoM shifts with the legs on HOAP-2, checked with independent Pinocchio calls on the result."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.control.com_shift import ComShifter
from pipeline.errors import InputError
from pipeline.robot import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _soles(robot, q):
    return [robot.frame_placement(robot.keypoint_frame(f"{side}_foot"), q) for side in ("left", "right")]


def test_the_shifter_moves_the_robot_toml_legs_group_by_default(robot):
    legs = ComShifter(robot).joints
    assert legs == robot.joint_group("legs") and len(legs) == 12 and "waist_pitch" not in legs


@pytest.mark.parametrize("stance", [(True, True), (True, False)])
def test_shift_reaches_the_target_and_keeps_the_stance_soles_and_the_base_orientation(robot, stance):
    q = robot.pose_q("stand")
    target = robot.com(q)[:2] + np.array([0.01, -0.015])
    result = ComShifter(robot).shift_com(q, target, stance=stance)
    assert np.linalg.norm(robot.com(result.q)[:2] - target) < 1e-8
    before, after = _soles(robot, q), _soles(robot, result.q)
    for side in (0, 1):
        if stance[side]:
            assert np.linalg.norm(after[side][0] - before[side][0]) < 1e-8
            assert np.linalg.norm(pin.log3(after[side][1] @ before[side][1].T)) < 1e-8
    base = robot.description.base_body
    rot = pin.log3(robot.frame_placement(base, result.q)[1] @ robot.frame_placement(base, q)[1].T)
    assert np.linalg.norm(rot) < 1e-6
    arms = [i for i, j in enumerate(robot.joint_names) if j not in robot.joint_group("legs")]
    np.testing.assert_array_equal(result.q[7:][arms], q[7:][arms])  # arms and waist are frozen
    assert result.com_error < 1e-8 and result.sole_error < 1e-8


def test_shift_maps_are_the_first_order_of_the_shift(robot):
    q = robot.pose_q("stand")
    shifter = ComShifter(robot)
    maps = shifter.shift_maps(q)
    delta = np.array([0.002, -0.001])
    result = shifter.shift_com(q, robot.com(q)[:2] + delta)
    first_order = maps[:, :2] @ delta
    change = result.q[7:] - q[7:]
    assert np.linalg.norm(change - first_order) < 0.02 * np.linalg.norm(change)


def test_a_shift_beyond_reach_keeps_the_joints_within_their_limits_and_gives_way_with_the_com(robot):
    q = robot.pose_q("stand")
    target = robot.com(q)[:2] + np.array([0.0, 0.12])  # 12 cm sideways over the left sole alone: out of reach
    result = ComShifter(robot).shift_com(q, target, stance=(True, False), iterations=30)
    j = result.q[7:]
    assert np.all(j >= robot.lower) and np.all(j <= robot.upper)
    assert result.com_error > 0.03 and result.iterations == 30  # the residual is reported, not hidden
    moved = np.linalg.norm(_soles(robot, result.q)[0][0] - _soles(robot, q)[0][0])
    assert moved == pytest.approx(result.sole_error, abs=1e-12)
    assert moved < 0.005  # the stance sole gives way far less (measured 1.6 mm; 14 mm before #21, 39 mm alike)


def test_bad_joints_and_stance_are_refused(robot):
    with pytest.raises(InputError, match=r"ComShifter: unknown joints \['l_toe'\]"):
        ComShifter(robot, joints=["l_toe"])
    with pytest.raises(InputError, match=r"stance must name at least one sole on the ground"):
        ComShifter(robot).shift_com(robot.pose_q("stand"), [0.0, 0.0], stance=(False, False))
