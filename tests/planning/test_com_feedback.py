"""pipeline.planning.com_feedback and its parts: the first-order walk IK (WalkIK.com_sensitivity), the feedback
on a real MuJoCo state, and the closed-loop playback (pipeline.robot.playback.play with feedback)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.control.walk_ik import WalkIK
from pipeline.errors import InputError
from pipeline.planning.com_feedback import ComFeedback
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from pipeline.robot.playback import PlaybackConfig, play
from pipeline.robot.simulation import Simulation


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("hoap2")


def _targets(robot: Robot, q: np.ndarray) -> tuple[list[pin.SE3], np.ndarray, np.ndarray]:
    soles = [pin.SE3(*robot.frame_placement(f, q)[::-1]) for f in ("l_sole", "r_sole")]
    return soles, robot.com(q), robot.frame_placement(robot.description.base_body, q)[1]


def test_com_sensitivity_is_the_joint_change_of_a_resolved_shifted_com(robot: Robot) -> None:
    """Independent check: the walk IK solved again for a CoM 1 mm off, soles and base orientation kept (at a
    walking posture: the CoM 3 cm below the stand pose's, whose knees are nearly straight, and 1 cm sideways)."""
    stand = robot.pose_q("stand")
    legs = np.array([robot.joint_names.index(j) for j in robot.joint_group("legs")])
    ik = WalkIK(robot)
    soles, com, base = _targets(robot, stand)
    com = com + np.array([0.01, 0.01, -0.03])
    q = ik.solve(stand, soles, com, base, iterations=60).q
    sens = ik.com_sensitivity(q)
    assert sens.shape == (robot.n, 2)
    others = np.setdiff1d(np.arange(robot.n), legs)
    assert np.all(sens[others] == 0.0)  # waist and arms are not solved for
    for axis in (0, 1):
        step = np.zeros(3)
        step[axis] = 1e-3
        moved = ik.solve(q, soles, com + step, base, iterations=60)
        assert moved.sole_error < 1e-10 and moved.com_error < 1e-10
        fd = (moved.q[7:] - q[7:]) / 1e-3
        np.testing.assert_allclose(sens[:, axis], fd, atol=0.01 * np.abs(fd).max())  # second order in the step
        assert np.abs(fd).max() > 1.0  # rad/m: the legs do move


def _stand_feedback(robot: Robot, **kw: Any) -> tuple[ComFeedback, Simulation]:
    """A 2 s 'plan' holding the stand pose, and a simulation at that pose."""
    q = robot.pose_q("stand")
    sim = Simulation(robot)
    sim.reset(q)
    n = 201
    soles = np.tile(sim.sole_positions()[None], (n, 1, 1))
    com = np.tile(robot.com(q), (n, 1))
    sens = np.tile(WalkIK(robot).com_sensitivity(q)[None], (n, 1, 1))
    return ComFeedback(rate=100.0, com=com, sole_pos=soles, share=np.full(n, 0.5), sensitivity=sens, **kw), sim


def test_the_feedback_pulls_a_moving_com_back_and_ignores_a_robot_moved_as_a_whole(robot: Robot) -> None:
    feedback, sim = _stand_feedback(robot, gain=2.0, velocity_weight=0.5)
    np.testing.assert_allclose(feedback(sim, 0.0), 0.0, atol=1e-9)  # on the plan: no correction
    sim.data.qvel[0] = 0.1  # the whole robot moving forward at 0.1 m/s
    omega = np.sqrt(GRAVITY / robot.com(robot.pose_q("stand"))[2])
    offset = feedback(sim, 0.0)
    expected = feedback.sensitivity[0] @ np.array([-2.0 * 0.5 * 0.1 / omega, 0.0])
    np.testing.assert_allclose(offset, expected, atol=1e-6)
    assert feedback.errors[-1] == pytest.approx(0.5 * 0.1 / omega, rel=1e-6)
    sim.data.qvel[0] = 0.0
    sim.data.qpos[0] += 0.05  # soles and CoM 5 cm off the plan together: a step that landed elsewhere
    np.testing.assert_allclose(feedback(sim, 0.0), 0.0, atol=1e-9)
    assert feedback.stats()["feedback_com_error_max_m"] == pytest.approx(0.5 * 0.1 / omega, rel=1e-6)


def test_the_shift_is_clipped_and_bad_settings_are_refused(robot: Robot) -> None:
    feedback, sim = _stand_feedback(robot, gain=100.0, max_shift=0.01)
    sim.data.qvel[1] = 1.0
    np.testing.assert_allclose(feedback(sim, 0.0), feedback.sensitivity[0] @ np.array([0.0, -0.01]), atol=1e-9)
    with pytest.raises(InputError, match=r"gain and velocity_weight must be >= 0.*gain=-1"):
        _stand_feedback(robot, gain=-1.0)


class _Constant:
    """A feedback that asks for +0.05 rad on one joint from the start."""

    period = 0.005

    def __init__(self, n: int, joint: int) -> None:
        self.offset = np.zeros(n)
        self.offset[joint] = 0.05
        self.calls: list[float] = []

    def __call__(self, sim: Simulation, t: float) -> np.ndarray:
        self.calls.append(t)
        return self.offset


def test_playback_adds_the_feedback_offset_ramped_over_one_period(robot: Robot) -> None:
    q = robot.pose_q("stand")
    targets = np.repeat(robot.split_q(q)[2][None], 2, axis=0)
    joint = robot.joint_names.index(robot.joint_group("legs")[0])
    feedback = _Constant(robot.n, joint)
    cfg = PlaybackConfig(record_rate=1000.0)
    closed = play(Simulation(robot), q, np.array([0.0, 0.1]), targets, cfg, feedback=feedback)
    opened = play(Simulation(robot), q, np.array([0.0, 0.1]), targets, cfg)
    assert feedback.calls == pytest.approx(np.arange(0.0, 0.1 + 1e-9, 0.005).tolist())  # every 5 ms, from t = 0
    sent = closed.joint_target[:, joint] - targets[0, joint]
    np.testing.assert_allclose(sent[:5], 0.05 * np.arange(1, 6) / 5, atol=1e-12)  # ramp over the first period
    np.testing.assert_allclose(sent[5:], 0.05, atol=1e-12)
    np.testing.assert_allclose(opened.joint_target, np.repeat(targets[:1], len(opened.time), axis=0), atol=1e-12)
    assert closed.joint_pos[-1, joint] - opened.joint_pos[-1, joint] > 0.01  # the servo followed the offset
