"""Compliance compensation: static torques against MuJoCo's own equilibrium, and the servo offsets."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pipeline.control.servo_compensation import StaticTorques, servo_offsets
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.robot.simulation import Simulation


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def test_single_support_torques_carry_the_weight_on_the_stance_sole(robot):
    """Independent checks: the gravity joint torques are MuJoCo's bias forces at rest, and the stance sole's
    wrench implied by the torques carries the robot's weight."""
    q = robot.pose_q("stand")
    sim = Simulation(robot)
    sim.reset(q)
    mujoco.mj_forward(sim.model, sim.data)
    tau = StaticTorques(robot)(q, (True, False))
    jc = robot.frame_jacobian("l_sole", q)
    gravity_joints = np.array(sim.data.qfrc_bias[6:])  # MuJoCo at rest: gravity only
    wrench = np.linalg.lstsq(jc[:, 6:].T, gravity_joints - tau, rcond=None)[0]
    np.testing.assert_allclose(jc[:, 6:].T @ wrench, gravity_joints - tau, atol=1e-9)
    assert wrench[2] == pytest.approx(robot.mass * 9.81, rel=1e-6)  # the sole carries the weight
    assert np.linalg.norm(wrench[:2]) < 1e-6 * robot.mass  # and nothing pushes it sideways


def test_double_support_load_is_shared_like_the_model_is_symmetric(robot):
    q = robot.pose_q("stand")
    tau = StaticTorques(robot)(q, (True, True))
    names = robot.joint_names
    for joint in ("hip_pitch", "knee", "ankle_pitch"):
        assert tau[names.index(f"l_{joint}")] == pytest.approx(tau[names.index(f"r_{joint}")], rel=2e-3)
    single = StaticTorques(robot)(q, (True, False))
    assert abs(single[names.index("l_knee")]) > 1.8 * abs(tau[names.index("l_knee")])


def test_offsets_make_the_servos_hold_the_stand_pose(robot):
    """In MuJoCo, 1 s on the stand pose: the bare servos sag under gravity (18 mrad at the waist), the
    compensated ones hold the pose (measured 0.03 mrad)."""
    q = robot.pose_q("stand")
    sim = Simulation(robot)
    kp, _ = sim.servo_gains()
    offsets = servo_offsets(StaticTorques(robot)(q, (True, True)), kp)
    errors = []
    for extra in (np.zeros(robot.n), offsets):
        sim.reset(q, q[7:] + extra)
        sim.step(q[7:] + extra, n=1000)
        errors.append(np.abs(sim.joint_pos() - q[7:]).max())
    assert errors[0] > 0.01
    assert errors[1] < 0.01 * errors[0]


def test_servo_offsets_and_bad_input(robot):
    np.testing.assert_allclose(servo_offsets([6.0, -3.0], [60.0, 30.0]), [0.1, -0.1])
    np.testing.assert_allclose(servo_offsets([6.0], [60.0], [0.6], [5.0]), [0.15])
    with pytest.raises(InputError, match=r"servo gains must be > 0, got min 0.0"):
        servo_offsets([1.0], [0.0])
    with pytest.raises(InputError, match=r"stance must name at least one sole on the ground"):
        StaticTorques(robot)(robot.pose_q("stand"), (False, False))


def test_static_torques_are_the_preflights_static_torques(robot):
    """One contact balance (pipeline.robot.feasibility.contact_torques): the servo compensation's torques at rest on
    both soles are the preflight's static torques of the same standing frames."""
    from pipeline.robot import feasibility

    q = robot.pose_q("stand")
    _, still = feasibility.torques(robot, np.array([q, q]), 100.0)
    np.testing.assert_allclose(StaticTorques(robot)(q, (True, True)), still[0], rtol=0, atol=1e-9)
    assert np.abs(still[0]).max() > 0.1  # a real load, not zeros


def test_contact_torques_take_the_soles_near_the_ground_or_hold_the_base(robot):
    import pinocchio as pin

    from pipeline.robot.feasibility import contact_torques

    q = robot.pose_q("stand")
    data = robot.model.createData()
    gravity = np.array(pin.computeGeneralizedGravity(robot.model, data, q))[:, None]
    on_ground = contact_torques(robot, data, q, gravity)
    np.testing.assert_allclose(on_ground, contact_torques(robot, data, q, gravity, (True, True)), atol=1e-12)
    lifted = q.copy()
    lifted[2] += 0.1  # no sole within contact_height: the base is held, the joint rows are gravity's own
    gravity_lifted = np.array(pin.computeGeneralizedGravity(robot.model, data, lifted))[:, None]
    np.testing.assert_array_equal(contact_torques(robot, data, lifted, gravity_lifted), gravity_lifted[6:])
    assert np.abs(on_ground - gravity[6:]).max() > 0.1  # standing, the soles carry load the joints feel
