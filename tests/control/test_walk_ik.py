"""Whole-body walk IK on HOAP-2 (pipeline/control/walk_ik.py), checked with independent Pinocchio calls."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.control.walk_ik import WalkIK
from pipeline.errors import InputError
from pipeline.robot import load_robot


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _targets(robot, q):
    soles = [pin.SE3(*robot.frame_placement(f, q)[::-1]) for f in ("l_sole", "r_sole")]
    base = robot.frame_placement(robot.description.base_body, q)[1]
    return soles, robot.com(q), base


def test_a_posture_of_the_legs_is_found_again_from_its_soles_com_and_base(robot):
    stand = robot.pose_q("stand")
    rng = np.random.default_rng(0)
    goal = stand.copy()
    legs = [robot.joint_names.index(j) for j in robot.joint_group("legs")]
    goal[7 + np.array(legs)] += rng.uniform(-0.1, 0.1, len(legs))
    goal[:3] += [0.01, -0.02, 0.0]
    soles, com, base = _targets(robot, goal)
    result = WalkIK(robot).solve(stand, soles, com, base, iterations=60)
    assert result.sole_error < 1e-10 and result.com_error < 1e-10 and result.iterations < 60
    got = _targets(robot, result.q)
    for a, b in zip(got[0], soles, strict=True):
        np.testing.assert_allclose(a.translation, b.translation, atol=1e-10)
        assert np.linalg.norm(pin.log3(a.rotation.T @ b.rotation)) < 1e-10
    np.testing.assert_allclose(got[1], com, atol=1e-10)
    others = [i for i in range(robot.n) if i not in legs]
    np.testing.assert_array_equal(result.q[7:][others], stand[7:][others])  # waist and arms untouched


def test_an_unreachable_sole_stays_within_the_limits_and_shows_as_a_residual(robot):
    stand = robot.pose_q("stand")
    soles, com, base = _targets(robot, stand)
    soles[0] = pin.SE3(soles[0].rotation, soles[0].translation + np.array([0.0, 0.0, 0.3]))  # 30 cm up: beyond the knee
    result = WalkIK(robot).solve(stand, soles, com, base, iterations=40)
    j = result.q[7:]
    assert np.all(j >= robot.lower) and np.all(j <= robot.upper)
    assert result.sole_error > 0.01


def test_the_solve_is_deterministic_and_bad_input_is_refused(robot):
    stand = robot.pose_q("stand")
    soles, com, base = _targets(robot, stand)
    com = com + np.array([0.01, 0.0, -0.01])
    a, b = (WalkIK(robot).solve(stand, soles, com, base) for _ in range(2))
    np.testing.assert_array_equal(a.q, b.q)
    with pytest.raises(InputError, match=r"WalkIK: unknown joints \['l_toe'\]"):
        WalkIK(robot, joints=["l_toe"])
    with pytest.raises(InputError, match=r"WalkIK: soles must be the \(left, right\) placements, got 1"):
        WalkIK(robot).solve(stand, soles[:1], com, base)
    with pytest.raises(InputError, match=r"com"):
        WalkIK(robot).solve(stand, soles, [0.0, 0.0], base)
