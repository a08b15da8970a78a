"""The IK's acceleration parts (pipeline/robot/ik/): the constant-velocity prediction, the acceleration box
(:class:`AccelerationBounds`: its centre in the joint limits, braking ahead of them), the pull towards the
prediction (:class:`Acceleration`) and a box that misses the earlier ones, on HOAP-2."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.robot.ik import (
    Acceleration,
    AccelerationBounds,
    FramePosition,
    IKConfig,
    JointBounds,
    Kinematics,
    VelocityBounds,
    predict,
    solve,
)


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _random_q(robot, seed: int) -> np.ndarray:
    return robot.random_q(np.random.default_rng(seed))


def test_predict_continues_the_last_step(robot):
    q0 = _random_q(robot, 1)
    q1 = pin.integrate(robot.model, q0, np.random.default_rng(2).normal(0, 0.05, robot.nv))
    q2 = predict(robot, q1, q0)
    np.testing.assert_allclose(pin.difference(robot.model, q1, q2), pin.difference(robot.model, q0, q1), atol=1e-9)


def test_the_box_is_around_the_prediction_clipped_into_the_limits(robot):
    box = AccelerationBounds(robot, 100.0, dt=0.01)
    lo, hi = box.box()
    assert np.all(np.isinf(lo)) and np.all(np.isinf(hi))  # not active: no bound
    mid = (robot.lower + robot.upper) / 2
    box.previous = robot.q(np.zeros(3), np.array([0, 0, 0, 1.0]), mid)
    box.prediction = robot.q(np.zeros(3), np.array([0, 0, 0, 1.0]), mid + 0.001)
    box.active = True
    lo, hi = box.box()
    np.testing.assert_allclose((lo + hi) / 2, mid + 0.001, atol=1e-12)
    np.testing.assert_allclose(hi - lo, 2 * 100.0 * 0.01**2, atol=1e-12)
    past = robot.upper + 0.05  # a prediction past the upper limit: the box still meets the joint limits
    box.prediction = robot.q(np.zeros(3), np.array([0, 0, 0, 1.0]), past)
    box.previous = robot.q(np.zeros(3), np.array([0, 0, 0, 1.0]), robot.upper - 0.001)
    lo, hi = box.box()
    assert np.all(lo <= robot.upper) and np.all(hi >= lo)


def test_the_box_brakes_ahead_of_a_limit(robot):
    a, dt = 100.0, 0.01
    box = AccelerationBounds(robot, a, dt=dt)
    d = 0.004  # close to the upper limit, moving towards it at 1 rad/s: it must slow down
    prev = robot.upper - d
    box.previous = robot.q(np.zeros(3), np.array([0, 0, 0, 1.0]), prev)
    box.prediction = robot.q(np.zeros(3), np.array([0, 0, 0, 1.0]), prev + 1.0 * dt)
    box.active = True
    _, hi = box.box()
    v = (hi - prev) / dt  # the fastest velocity left: it still stops before the limit at a
    assert np.all(v < 1.0)
    np.testing.assert_allclose(v**2, 2 * a * (d - v * dt), rtol=1e-9)


def test_limits_must_be_positive(robot):
    with pytest.raises(InputError, match="AccelerationBounds"):
        AccelerationBounds(robot, 0.0)


def test_a_far_target_moves_the_joints_within_the_acceleration_box(robot):
    """Joints at rest, a hand target far away: the velocity box alone lets the step jump to v_max·dt, the
    acceleration box keeps the change of velocity within a·dt² (and the other boxes hold)."""
    kin = Kinematics(robot)
    q0 = robot.pose_q("stand")
    frame = robot.frame_id(robot.keypoint_frame("left_hand"))
    pin.framesForwardKinematics(robot.model, kin.data, q0)
    target = kin.data.oMf[frame].translation + np.array([0.1, 0.1, 0.1])
    dt, v, a = 0.01, 5.0, 100.0
    vel = VelocityBounds(robot, v, dt)
    vel.reference = q0
    acc = AccelerationBounds(robot, a, dt)
    acc.previous, acc.prediction, acc.active = q0, q0, True
    tasks = [FramePosition(frame, target)]
    base = np.zeros(robot.nv, dtype=bool)
    base[:6] = True  # the base held: the joints reach
    fast = solve(kin, q0, tasks, [JointBounds(robot), vel], IKConfig(iterations=5), frozen=base).q
    slow = solve(kin, q0, tasks, [JointBounds(robot), vel, acc], IKConfig(iterations=5), frozen=base).q
    assert np.abs(fast[7:] - q0[7:]).max() > 5 * a * dt * dt
    assert np.abs(slow[7:] - q0[7:]).max() <= a * dt * dt + 1e-12
    assert np.all(slow[7:] >= robot.lower - 1e-12) and np.all(slow[7:] <= robot.upper + 1e-12)


def test_a_box_that_misses_the_earlier_ones_pins_to_their_edge(robot):
    kin = Kinematics(robot)
    q0 = robot.pose_q("stand")
    vel = VelocityBounds(robot, 1.0, 0.01)
    vel.reference = q0
    off = AccelerationBounds(robot, 1.0, 0.01)  # a box 0.5 rad above the velocity box: disjoint
    off.previous, off.active = q0, True
    off.prediction = q0.copy()
    off.prediction[7:] = np.clip(q0[7:] + 0.5, robot.lower, robot.upper)
    q = solve(kin, q0, [Acceleration(robot, q0, weight=1.0)], [JointBounds(robot), vel, off], IKConfig(iterations=1)).q
    moved = off.prediction[7:] - 1e-4 > q0[7:] + 0.01
    np.testing.assert_allclose(q[7:][moved], q0[7:][moved] + 0.01, atol=1e-12)  # the velocity box's edge


def test_the_pull_goes_to_the_prediction(robot):
    kin = Kinematics(robot)
    q0 = robot.pose_q("stand")
    pred = pin.integrate(robot.model, q0, np.full(robot.nv, 0.01))
    q = solve(kin, q0, [Acceleration(robot, pred, weight=1.0)], [JointBounds(robot)], IKConfig(iterations=3)).q
    np.testing.assert_allclose(pin.difference(robot.model, pred, q), 0.0, atol=1e-9)
