"""The HOAP-2 model: Pinocchio and MuJoCo agree; figures match the published ones."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import RobotError
from pipeline.robot import load_robot
from pipeline.testing import kinematics_disagreement, standing_height


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def test_21_core_joints_with_limits(robot):
    assert robot.n == 21
    assert robot.joint_names[:6] == ("l_hip_yaw", "l_hip_pitch", "l_hip_roll", "l_knee", "l_ankle_pitch",
                                     "l_ankle_roll")
    assert "waist_pitch" in robot.joint_names and "l_elbow" in robot.joint_names
    assert np.all(robot.lower < robot.upper)
    knee = robot.joint_names.index("l_knee")
    assert robot.upper[knee] == pytest.approx(np.deg2rad(130), abs=1e-4)


def test_mass_and_height_match_the_published_figures(robot):
    assert robot.mass == pytest.approx(7.16, abs=0.01)
    model = robot.mj_model
    assert float(model.body_subtreemass[1]) == pytest.approx(robot.mass, abs=1e-9)
    assert standing_height(robot) == pytest.approx(0.49, abs=0.02)


def test_pinocchio_and_mujoco_agree_on_com_and_every_body(robot):
    worst_com, worst_body = kinematics_disagreement(robot, samples=100)
    assert worst_com < 1e-9
    assert worst_body < 1e-9


def test_every_mujoco_body_is_a_pinocchio_frame(robot):
    model = robot.mj_model
    names = {model.body(b).name for b in range(1, model.nbody)}
    assert names <= set(robot.body_positions(robot.pose_q("stand")))


def test_com_jacobian_matches_finite_differences(robot):
    rng = np.random.default_rng(3)
    eps = 1e-7
    for _ in range(10):
        q = robot.random_q(rng)
        jac = robot.com_jacobian(q)
        fd = np.zeros_like(jac)
        for i in range(robot.nv):
            dv = np.zeros(robot.nv)
            dv[i] = eps
            fd[:, i] = (robot.com(robot.integrate(q, dv)) - robot.com(robot.integrate(q, -dv))) / (2 * eps)
        assert np.max(np.abs(jac - fd)) < 1e-6


def test_frame_jacobian_matches_finite_differences(robot):
    q = robot.random_q(np.random.default_rng(11))
    jac = robot.frame_jacobian("r_hand", q)
    eps = 1e-7
    for i in range(robot.nv):
        dv = np.zeros(robot.nv)
        dv[i] = eps
        plus, _ = robot.frame_placement("r_hand", robot.integrate(q, dv))
        minus, _ = robot.frame_placement("r_hand", robot.integrate(q, -dv))
        assert np.allclose(jac[:3, i], (plus - minus) / (2 * eps), atol=1e-6)


def test_stand_pose_has_flat_soles_on_the_ground_and_arms_down(robot):
    q = robot.pose_q("stand")
    for side in ("l", "r"):
        pos, rot = robot.frame_placement(f"{side}_sole", q)
        assert pos[2] == pytest.approx(0.0, abs=1e-6)
        assert np.allclose(rot, np.eye(3), atol=1e-6)
        hand, _ = robot.frame_placement(f"{side}_hand", q)
        shoulder, _ = robot.frame_placement(f"{side}_shoulder_site", q)
        assert hand[2] < shoulder[2] - 0.15


def test_waist_pitch_positive_leans_the_torso_forward(robot):
    q = robot.pose_q("stand")
    i = 7 + robot.joint_names.index("waist_pitch")
    head0, _ = robot.frame_placement("head_site", q)
    q[i] = 0.5
    head1, _ = robot.frame_placement("head_site", q)
    assert head1[0] > head0[0] + 0.05


def test_quaternion_conventions_round_trip(robot):
    q = robot.random_q(np.random.default_rng(5))
    assert np.allclose(robot.q_from_mj(robot.mj_qpos(q)), q)
    _, quat_wxyz, _ = robot.split_q(q)
    assert np.allclose(pin.Quaternion(q[6], *q[3:6]).coeffs(), q[3:7])
    assert quat_wxyz[0] == q[6]


def test_unknown_robot_pose_frame_and_joint_are_clear_errors(robot):
    with pytest.raises(RobotError, match=r"unknown robot 'hoap3'; available robots: g1, hoap2"):
        load_robot("hoap3")
    with pytest.raises(RobotError, match=r"unknown pose 'sit'; poses in robot.toml: stand"):
        robot.pose_q("sit")
    with pytest.raises(RobotError, match=r"no frame 'nose'"):
        robot.frame_id("nose")
    with pytest.raises(RobotError, match=r"unknown joints \['l_wrist'\]"):
        robot.joint_vector({"l_wrist": 1.0})
