"""The first command never steps the robot: a far start pose is refused, or reached by a checked move."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bridge.preflight import Limits
from pipeline.bridge.start_pose import MIN_JERK_PEAK_SPEED, min_jerk, move_to_start
from pipeline.errors import InputError
from pipeline.robot import load_robot

from .conftest import constant, execute

FAR = {"r_shoulder_roll": -1.2}  # the stand pose has the arm at 0: frame 0 is 1.2 rad from the robot


def test_a_far_first_frame_is_refused_before_any_command(emulator):
    emu = emulator()
    with pytest.raises(InputError) as info:
        execute(constant(FAR), emu)
    msg = str(info.value)
    print(f"\n{msg}")
    assert msg.startswith("start pose: joint r_shoulder_roll measures ") and "\n" not in msg
    assert "frame 0 commands -1.2000 rad" in msg and "over start_tolerance 0.0500 rad" in msg
    assert "set move_to_start = true" in msg
    ev = info.value.evidence
    assert ev["joint"] == "r_shoulder_roll" and abs(ev["measured"]) < 0.05 and ev["commanded"] == -1.2
    assert info.value.exit_code == 2
    assert emu.stats.sessions == 1 and emu.stats.commands == 0  # measured, nothing commanded


def test_start_tolerance_is_configurable(emulator):
    emu = emulator()
    with pytest.raises(InputError, match=r"joint r_shoulder_roll .* over start_tolerance 0\.0100 rad"):
        execute(constant({"r_shoulder_roll": -0.03}), emu, start_tolerance=0.01)
    for move in (False, True):  # within the tolerance there is nothing to move
        s = execute(constant({"r_shoulder_roll": -0.03}), emu, start_tolerance=0.04, move_to_start=move).summary_stats
        assert s["stop_reason"] == "completed" and "move_to_start" not in s and s["frames_total"] == 51


def test_move_to_start_respects_the_velocity_limit_on_the_robot(emulator):
    emu = emulator()
    traj = constant(FAR)
    rollout = execute(traj, emu, move_to_start=True)
    s = rollout.summary_stats
    move = s["move_to_start"]
    j = traj.joint_names.index("r_shoulder_roll")
    target, measured = np.asarray(rollout.joint_target), np.asarray(rollout.joint_pos)
    commanded_speed = np.abs(np.diff(target[:, j])).max() * traj.rate
    # measured speed over 5-frame spans: each ACK's q is sampled when the command arrives, so single-frame
    # differences carry the scheduling jitter of a loaded machine
    t = np.asarray(rollout.time)
    measured_speed = (np.abs(measured[5:] - measured[:-5]) / (t[5:] - t[:-5])[:, None]).max()
    print(f"\nmove to start: {move}, commanded peak {commanded_speed:.2f} rad/s, measured peak "
          f"{measured_speed:.2f} rad/s (limit 5), final error {s['final_error_max_rad']:.4f} rad")
    assert s["stop_reason"] == "completed" and move["joint"] == "r_shoulder_roll"
    assert move["frames"] == s["frames_total"] - traj.n_frames > 0
    assert abs(move["max_offset_rad"] - 1.2) < 0.05
    # the segment's peak speed is half the 5 rad/s limit (move_to_start_speed = 0.5), the robot stays under it
    assert commanded_speed == pytest.approx(2.5, rel=0.02) and measured_speed < 5.0
    assert np.abs(target[0] - measured[0]).max() < 0.05  # the first command is where the robot stood
    assert np.allclose(target[move["frames"]:], np.asarray(traj.joint_pos)[: len(target) - move["frames"]])
    assert s["final_error_max_rad"] < 0.05 and measured[-1, j] < -1.15
    # the move was preflighted and simulated from the measured pose: the report covers the whole stream
    assert s["preflight"]["frames"] == s["frames_total"] and s["preflight"]["max_velocity_rad_s"] < 2.6


def test_min_jerk_segment_shape():
    q = min_jerk(np.zeros(2), np.array([1.0, -2.0]), 101)
    assert np.allclose(q[0], 0) and np.allclose(q[-1], [1.0, -2.0]) and np.allclose(q[50], [0.5, -1.0])
    v = np.diff(q, axis=0) * 100
    assert v[:, 0].max() == pytest.approx(MIN_JERK_PEAK_SPEED, rel=1e-3) and np.all(v[:, 0] >= 0)
    robot = load_robot("hoap2")
    moved = move_to_start(np.asarray(constant({}).joint_pos[0]), constant(FAR), robot,
                          Limits(velocity=5.0, effort=9.0), speed=0.5)
    assert moved.duration_s == pytest.approx(MIN_JERK_PEAK_SPEED * 1.2 / 2.5, abs=0.011)


def test_the_move_keeps_the_feet_on_the_ground_when_the_measured_legs_differ():
    """A robot measured with both knees 0.3 rad more bent than frame 0 (sag, or still settling): under frame 0's
    base its soles would float by millimetres; the move's base is lowered so that the soles start where frame 0
    has them."""
    import pinocchio as pin

    robot = load_robot("hoap2")
    traj = constant(FAR)
    measured = np.asarray(traj.joint_pos[0], dtype=float).copy()
    for name in ("l_knee", "r_knee"):
        measured[robot.joint_names.index(name)] += 0.3
    moved = move_to_start(measured, traj, robot, Limits(velocity=5.0, effort=9.0), speed=0.5).trajectory
    data = robot.model.createData()
    soles = [robot.frame_id(robot.description.feet.left_sole_site),
             robot.frame_id(robot.description.feet.right_sole_site)]

    def sole_heights(k: int, base_pos, base_quat) -> list[float]:
        pin.framesForwardKinematics(robot.model, data, robot.q(base_pos, base_quat, moved.joint_pos[k]))
        return [float(data.oMf[f].translation[2]) for f in soles]

    ground = sole_heights(len(moved.joint_pos) - 1, moved.base_pos[-1], moved.base_quat[-1])
    assert np.allclose(sole_heights(0, traj.base_pos[0], traj.base_quat[0]), ground, atol=1e-3) is False
    for k in (0, len(moved.joint_pos) // 4):
        assert np.allclose(sole_heights(k, moved.base_pos[k], moved.base_quat[k]), ground, atol=1e-9)
