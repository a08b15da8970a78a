"""G1's retarget smoothness (issues #19, #25): the floating base's accelerations at lift-off and where a held sole
lets go, and the options that remove them (riley's ``liftoff_time`` and ``pin_tolerance``, "auto": robot.toml's
``[retarget]``, set by no robot: both are off by default). Real clips, short windows, real IK."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import ConfigError, DataError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter, robot_option
from plugins.riley.touchdown import RELEASE_START, TouchdownBlend, release_weights

from ..conftest import clip
from .test_riley_retarget import ingest


def _window(name: str, start: int, stop: int):
    motion = ingest(clip(name))
    return dataclasses.replace(motion, markers=motion.markers[start:stop], valid=motion.valid[start:stop])


def _retarget(motion, robot_name: str = "g1", **cfg):
    return RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(
        motion, StageContext(robot_name=robot_name, show_progress=False))


def _base_acceleration(traj) -> float:
    """[m/s²] the largest |second difference| of the base position times rate²."""
    return float(np.linalg.norm(np.diff(traj.base_pos, 2, axis=0), axis=1).max() * traj.rate**2)


def test_release_weights_fall_from_held_to_the_swing_weight():
    grounded = np.zeros((20, 2), bool)
    grounded[:5, 0] = True  # left lifts off after frame 4 and stays up
    grounded[:5, 1] = grounded[8:, 1] = True  # right lifts off after 4 and touches down again at 8
    w = release_weights(grounded, 20.0, 2.0, frames=6)
    assert np.all(w[:5] == 20.0)
    ramp = w[5:11, 0]
    assert RELEASE_START > ramp[0] > 1e3 and np.all(np.diff(ramp) < 0) and ramp[-1] > 2.0
    assert np.all(w[11:, 0] == 2.0)
    assert np.array_equal(w[5:8, 1], ramp[:3]) and np.all(w[8:, 1] == 20.0)  # cut short by the touchdown
    assert np.array_equal(release_weights(grounded, 20.0, 2.0, frames=0), np.where(grounded, 20.0, 2.0))


def test_a_short_stance_hands_its_led_offset_on_fading():
    """A sole that touches down at frame 2 far from its locked pose and lifts off again at frame 4, before its lead of
    6 frames ends: with ``fade`` the swing targets start at the last led pose and reach the plain ones 6 frames on;
    without, the target jumps back to the locked pose in one frame."""
    n, frames = 16, 6
    grounded = np.zeros((n, 1), bool)
    grounded[2:4] = True
    locked_p = np.zeros((1, 3))
    swing = [np.array([[0.01 * max(t - 3, 0), 0.0, 0.0]]) for t in range(n)]  # feet.py's lift-off blend from the lock
    start = (np.array([[0.1, 0.05, 0.02]]), pin.exp3(np.array([0.0, 0.0, 0.3]))[None])
    out = {}
    for fade in (False, True):
        blend = TouchdownBlend(grounded, frames, fade=fade)
        out[fade] = [blend.lead(t, (locked_p if grounded[t, 0] else swing[t], np.eye(3)[None]), lambda: start)
                     for t in range(n)]
    jump = {fade: float(np.linalg.norm(out[fade][4][0] - out[fade][3][0])) for fade in out}
    assert jump[False] > 0.08  # back to the locked pose at once
    assert jump[True] < 0.35 * jump[False]
    for t in range(4, 4 + frames):  # the offset fades: each frame closer to the plain swing target
        assert np.linalg.norm(out[True][t + 1][0] - swing[t + 1]) < np.linalg.norm(out[True][t][0] - swing[t])
    assert all(np.allclose(out[True][t][0], swing[t]) and np.allclose(out[True][t][1], np.eye(3))
               for t in range(4 + frames, n))
    assert all(np.array_equal(out[True][t][0], out[False][t][0]) for t in range(4))  # the lead itself unchanged


def test_g1_lifts_off_without_the_jump_of_the_base():
    """G1's Plug-in Gait walk, frames 0-120 (three lift-offs): with the sole released at once the stretched
    double-support legs let the robot rise 1.5 cm in a frame (base acceleration measured 265 m/s²; the human's pelvis
    scaled to G1: 20 m/s² at most on the whole clip); released over 0.05 s, 73 m/s², for 1.5 mm of keypoint RMS."""
    motion = _window("btk_pig_fullbody_walk.c3d", 0, 120)
    auto, at_once = _retarget(motion, liftoff_time=0.05), _retarget(motion)
    assert _base_acceleration(auto) < 0.4 * _base_acceleration(at_once)
    assert auto.report["keypoint_rms_m"] <= at_once.report["keypoint_rms_m"] + 0.002
    for traj in (auto, at_once):
        report = traj.report
        assert report["penetration_max_mm"] <= 2.0 and report["joint_limit_violations"] == 0
        assert report["foot_skate_mean_mm"] <= 0.1


def test_the_auto_options_read_robot_toml(monkeypatch):
    g1, hoap2 = load_robot("g1"), load_robot("hoap2")
    for robot in (g1, hoap2):
        assert robot_option(robot, "liftoff_time", "auto") == 0.0 and robot_option(robot, "pin_tolerance", "auto") == 0
    assert robot_option(hoap2, "liftoff_time", 0.1) == 0.1
    monkeypatch.setitem(g1.description.extra["retarget"], "liftoff_time", 0.05)
    assert robot_option(g1, "liftoff_time", "auto") == 0.05


@pytest.mark.parametrize("robot_name", ["hoap2", "g1"])
def test_the_defaults_retarget_as_with_both_off(robot_name):
    motion = _window("btk_pig_fullbody_walk.c3d", 0, 80)
    auto, off = _retarget(motion, robot_name), _retarget(motion, robot_name, liftoff_time=0.0, pin_tolerance=0.0)
    assert np.array_equal(auto.joint_pos, off.joint_pos) and np.array_equal(auto.base_pos, off.base_pos)
    assert "pin_repair" not in auto.report


def test_a_bad_robot_toml_value_is_named(monkeypatch):
    robot = load_robot("g1")
    monkeypatch.setitem(robot.description.extra["retarget"], "pin_tolerance", "soon")
    with pytest.raises(DataError, match=r"robot.toml: \[retarget\] pin_tolerance = 'soon'"):
        robot_option(robot, "pin_tolerance", "auto")


@pytest.mark.parametrize("option", ["liftoff_time", "pin_tolerance"])
def test_negative_values_are_refused_with_the_option_named(option):
    with pytest.raises(ConfigError, match=option):
        RileyConfig(**{option: -0.1})


def test_pin_tolerance_solves_again_the_frames_whose_held_soles_the_step_let_go():
    """G1's karate, frames 3200-3320 at the clip's own speed: the regular step lets held soles slide (skate measured
    21 mm/frame); with ``pin_tolerance`` the frames it left > 1 mm off are solved again holding them (8.1 mm/frame;
    where no pose within the ankle rolls' ±15° holds both soles of the wide stance they still drift, and holding
    them costs keypoint RMS: 5.8 -> 8.7 cm, so the option is off by default)."""
    motion = _window("cmu_135_02_karate_empi.c3d", 3200, 3320)
    held, plain = _retarget(motion, pin_tolerance=0.001), _retarget(motion)
    assert "pin_repair" not in plain.report
    entry = held.report["pin_repair"]
    assert entry["frames"] > 0 and entry["still_off_frames"] <= entry["frames"] and entry["tolerance_mm"] == 1.0
    assert held.report["foot_skate_mean_mm"] < 0.5 * plain.report["foot_skate_mean_mm"]
    assert held.report["penetration_max_mm"] <= 2.0 and held.report["joint_limit_violations"] == 0


def test_torque_margin_sets_the_reliefs_cap():
    """G1's walk BVH, 130 frames, with the torque relief: every pose's static torques within ``1 − torque_margin``
    of the limits (+ the relief's slack), the margin riley's option gives (0.2 here, 0.1 by default)."""
    from pipeline.robot import feasibility
    from plugins.riley.torque import SLACK

    motion = _window("cmu_12_01_walk.bvh", 0, 130)
    robot = load_robot("g1")
    for margin in (0.1, 0.2):
        traj = _retarget(motion, torque_relief="on", torque_margin=margin)
        qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
        still = feasibility.torques(robot, qs, traj.rate)[1]
        ratio = np.abs(still) / robot.effort_limits
        assert traj.report["torque_relief"]["frames"] > 0 and traj.report["torque_relief"]["still_over_frames"] == 0
        assert ratio.max() <= 1 - margin + SLACK + 1e-9
        assert ratio.max() > 1 - margin - 0.05  # held at the cap, not far below it


def test_torque_margin_is_validated():
    with pytest.raises(ConfigError, match="torque_margin"):
        RileyConfig(torque_margin=1.5)


def _output(scale: float, need: float):
    """A 2-frame, 1-joint output retargeted at ``scale`` whose report says it needs ``need`` (as
    tests/plugins/test_riley_retime.py's: the search runs whatever ``retarget_at`` gives)."""
    from pipeline.artifacts import RobotTrajectory

    return RobotTrajectory(robot="g1", joint_names=("j",), rate=120.0 / scale, base_pos=np.zeros((2, 3)),
                           base_quat=np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)), joint_pos=np.zeros((2, 1)),
                           report={"feasible": need <= scale, "time_scale_needed": need, "time_scale": scale,
                                   "notes": []})


def test_refine_goes_down_from_the_first_output_that_passes():
    """G1's jump twist's sequence: the first try needs 62.9, the output at 63.0 passes needing 39.5 there; refined, the
    output at 39.5 passes too and is kept. Where the lower try fails (the basketball's 25.6 then 23.5 needing 24.0),
    the output that passed is kept, the failed try listed after it."""
    from plugins.riley.retime import retarget_feasible

    jump = {1.0: 62.94, 63.0: 39.5, 39.5: 39.5}
    plain = retarget_feasible(lambda s: _output(s, jump[s]))
    assert [t["time_scale"] for t in plain.report["time_scale_search"]] == [1.0, 63.0]
    refined = retarget_feasible(lambda s: _output(s, jump[s]), refine=2)
    assert [t["time_scale"] for t in refined.report["time_scale_search"]] == [1.0, 63.0, 39.5]
    assert refined.report["time_scale"] == 39.5 and refined.report["feasible"] is True
    ball = {1.0: 25.59, 25.6: 23.5, 23.5: 24.0}
    kept = retarget_feasible(lambda s: _output(s, ball[s]), refine=2)
    assert [t["time_scale"] for t in kept.report["time_scale_search"]] == [1.0, 25.6, 23.5]
    assert kept.report["time_scale"] == 25.6 and kept.report["feasible"] is True and not kept.report["notes"]
    with pytest.raises(ConfigError, match="refine_time_scale"):
        RileyConfig(refine_time_scale=-1)
