"""pipeline.planning.leg_stiffness: the gains from mass, CoM height and servo stiffness, and the offset it sends
for a real MuJoCo state (the walks it makes G1 play are in tests/plugins/test_mujoco_footsteps_g1.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.errors import InputError
from pipeline.planning.footstep_plan import COM_DROP_FRACTION
from pipeline.planning.leg_stiffness import AUTO_RATIO, AUTO_THRESHOLD, LegStiffness, auto_gains, stiffness_gains
from pipeline.robot import load_robot
from pipeline.robot.simulation import Simulation


def test_gains_make_each_leg_joint_ratio_times_the_pendulum_stiffness() -> None:
    g1 = load_robot("g1")
    kp = Simulation(g1).servo_gains()[0]
    height = 0.615
    gains = stiffness_gains(g1, kp, height, 5.0)
    legs = np.array([n in g1.joint_group("legs") for n in g1.joint_names])
    pendulum = g1.mass * GRAVITY * height  # 201 N·m/rad
    np.testing.assert_allclose((1 + gains[legs]) * kp[legs], 5.0 * pendulum)  # every G1 leg servo is softer
    assert np.all(gains[~legs] == 0)
    assert np.all(stiffness_gains(g1, kp, height, 0.0) == 0)
    hoap2 = load_robot("hoap2")  # its servos (60 N·m/rad) are 3.4 times its pendulum (17.6 N·m/rad at 0.25 m)
    assert np.all(stiffness_gains(hoap2, Simulation(hoap2).servo_gains()[0], 0.25, 3.0) == 0)
    with pytest.raises(InputError, match=r"^leg stiffness ratio = -1\.0: must be a finite number >= 0 \(0: off\)$"):
        stiffness_gains(g1, kp, height, -1.0)


def test_the_offset_holds_the_legs_at_the_plan_plus_the_inner_feedback() -> None:
    robot = load_robot("hoap2")
    sim = Simulation(robot)
    stand = robot.pose_q("stand")
    joints = robot.split_q(stand)[2]
    deflected = joints + 0.01 * np.arange(robot.n) / robot.n
    sim.reset(robot.q(*robot.split_q(stand)[:2], deflected))
    desired = np.stack([joints, joints + 0.02])  # the plan at 100 Hz: the joints, then 20 mrad more
    gains = np.full(robot.n, 2.0)
    inner_offset = np.linspace(-0.005, 0.005, robot.n)

    class Inner:
        period = 0.002
        def __init__(self) -> None:
            self.calls: list[float] = []

        def __call__(self, sim: Simulation, t: float) -> np.ndarray:
            self.calls.append(t)
            return inner_offset

        def stats(self) -> dict[str, float | None]:
            return {"inner": 1.0}

    alone = LegStiffness(rate=100.0, desired=desired, gains=gains)
    np.testing.assert_allclose(alone(sim, 0.005), -2.0 * (deflected - (joints + 0.01)), atol=1e-12)  # halfway
    inner = Inner()
    wrapped = LegStiffness(rate=100.0, desired=desired, gains=gains, inner=inner)
    assert wrapped.period == 0.001 and wrapped.inner_period == 0.002  # itself every 1 ms, the inner one at its own
    halfway = 0.5 * inner_offset  # the inner offset ramped from 0 over its period, as the playback ramps one
    np.testing.assert_allclose(wrapped(sim, 0.0), halfway - 2.0 * (deflected - joints - halfway), atol=1e-12)
    planned = joints + 0.02 * 0.1  # at 1 ms of the 100 Hz plan
    expected = inner_offset - 2.0 * (deflected - planned - inner_offset)
    np.testing.assert_allclose(wrapped(sim, 0.001), expected, atol=1e-12)
    wrapped(sim, 0.002)
    wrapped(sim, 0.003)
    assert inner.calls == [0.0, 0.002]  # the wrapped feedback at its own period only
    assert wrapped.stats() == {"inner": 1.0, "leg_stiffness_gain_max": 2.0}


def test_auto_boosts_only_the_leg_servos_softer_than_three_pendulums() -> None:
    for name, boosted in (("hoap2", 0), ("g1", 12), ("kid", 2)):  # kid: only its hip yaws (1.6 x its pendulum)
        robot = load_robot(name)
        height = (1 - COM_DROP_FRACTION) * float(robot.com(robot.pose_q("stand"))[2])  # the footstep plan's
        kp = Simulation(robot).servo_gains()[0]
        pendulum = robot.mass * GRAVITY * height
        gains = auto_gains(robot, kp, height)
        soft = np.array([n in robot.joint_group("legs") for n in robot.joint_names]) & (kp < AUTO_THRESHOLD * pendulum)
        assert int(np.count_nonzero(gains)) == int(soft.sum()) == boosted, name
        np.testing.assert_allclose((1 + gains[soft]) * kp[soft], AUTO_RATIO * pendulum)
        assert np.all(gains[~soft] == 0)
