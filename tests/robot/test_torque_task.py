"""pipeline.robot.ik.torque_task.StaticTorque on HOAP-2 (real Pinocchio model): its rows are
pipeline.robot.feasibility's static torques, its Jacobian their derivative, and a solve with it brings the joints
over their cap back to it (issue #19)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import InputError
from pipeline.robot import feasibility, load_robot
from pipeline.robot.ik import Damping, IKConfig, IKProblem, JointBounds, Kinematics
from pipeline.robot.ik.torque_task import StaticTorque

ROBOT = load_robot("hoap2")


def _one_foot_pose() -> np.ndarray:
    """The stand pose rolled 0.25 rad about the forward axis: one sole stays within the contact height, the other
    lifts, and the stance leg holds the body on a lever arm."""
    q = ROBOT.pose_q("stand").copy()
    roll = pin.Quaternion(pin.rpy.rpyToMatrix(0.25, 0.0, 0.0)) * pin.Quaternion(q[6], q[3], q[4], q[5])
    q[3:7] = [roll.x, roll.y, roll.z, roll.w]
    data = ROBOT.model.createData()
    on = feasibility.soles_on_ground(ROBOT, data, q)
    if on[0] == on[1]:  # rolled the other way round: the same pose mirrored
        q[3:7] = [-roll.x, roll.y, roll.z, roll.w]
    return q


def test_static_torques_are_the_preflights_held_still_torques() -> None:
    q = _one_foot_pose()
    data = ROBOT.model.createData()
    on = feasibility.soles_on_ground(ROBOT, data, q)
    assert sum(on) == 1
    qs = np.stack([q, q, q])
    _, still = feasibility.torques(ROBOT, qs, 100.0)
    assert np.abs(feasibility.static_torques(ROBOT, data, q) - still[1]).max() < 1e-9
    assert np.abs(feasibility.static_torques(ROBOT, data, q, stance=on) - still[1]).max() < 1e-12
    # no sole given: the base is held, the torques are gravity's joint rows
    held = feasibility.static_torques(ROBOT, data, q, stance=[False, False])
    assert np.abs(held - np.array(pin.computeGeneralizedGravity(ROBOT.model, data, q))[6:]).max() < 1e-12
    assert np.abs(held - still[1]).max() > 0.1  # the stance sole's wrench changes them
    assert feasibility.planning_torque(9.0) == pytest.approx(9.0 * (1 - feasibility.TORQUE_MARGIN))


def test_jacobian_is_the_derivative_of_the_static_torques() -> None:
    q = _one_foot_pose()
    limit = np.full(ROBOT.n, 9.0)
    task = StaticTorque(ROBOT, limit, cap=np.full(ROBOT.n, 1e-3))  # every joint with any torque over its cap
    assert task.activate(q)
    kin = Kinematics(ROBOT)
    kin.update(q)
    jac, err = np.zeros((ROBOT.n, ROBOT.nv)), np.zeros(ROBOT.n)
    task.compute(kin, q, jac, err)
    tau = task.torques(q, task.stance)
    rows = task.active
    assert np.allclose(err[rows], (np.sign(tau[rows]) * 1e-3 - tau[rows]) / 9.0)
    rng = np.random.default_rng(0)
    dq = rng.normal(size=ROBOT.nv) * 1e-4
    moved = task.torques(pin.integrate(ROBOT.model, q, dq), task.stance)
    predicted = (jac @ dq) * 9.0
    assert np.abs(predicted[rows] - (moved - tau)[rows]).max() < 1e-3 * np.abs((moved - tau)[rows]).max()


def test_a_solve_brings_the_joints_over_their_cap_back_to_it() -> None:
    q = _one_foot_pose()
    data = ROBOT.model.createData()
    before = np.abs(feasibility.static_torques(ROBOT, data, q))
    cap = np.full(ROBOT.n, 0.6 * before.max())  # the stance leg's worst joint 40 % over
    task = StaticTorque(ROBOT, np.full(ROBOT.n, before.max()), cap)
    assert task.over(q).any()
    assert task.activate(q)
    stance = list(task.stance)
    kin = Kinematics(ROBOT)
    out = q
    for k in range(3):
        task.activate(out, keep=k > 0)
        out = IKProblem(kin, [task, Damping(ROBOT, 1e-4)], [JointBounds(ROBOT)]).solve(out, IKConfig(10)).q
    after = np.abs(task.torques(out, stance))
    assert after.max() <= cap[0] * 1.01
    assert np.all(out[7:] >= ROBOT.lower - 1e-9) and np.all(out[7:] <= ROBOT.upper + 1e-9)
    task.deactivate()
    assert not task.active.any() and not task.weight.any()


def test_limits_and_caps_are_checked() -> None:
    with pytest.raises(InputError, match="StaticTorque: limits"):
        StaticTorque(ROBOT, np.full(ROBOT.n, 9.0), np.full(ROBOT.n, 10.0))
    with pytest.raises(InputError, match="StaticTorque: limits"):
        StaticTorque(ROBOT, 0.0, 0.0)
