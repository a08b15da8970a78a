"""The quality report's held-sole pose (issues #19, #25): ``stance_tilt_deg`` (the angle between a sole's normal and
the vertical over the human's stance frames) and ``corner_slip_*_mm`` (the largest horizontal motion of a sole's
corners between consecutive stance frames, rotation included), beside the centre's foot skate. Constructed sole poses
and short windows of real clips (G1's breakdance at its found time scale 93.4, where held soles flipped over at
8d9fc6f; HOAP-2's walk, where they stay flat)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pipeline.control.support import sole_corners
from pipeline.robot import feasibility, load_robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.quality import (
    after_lead,
    batched_sole_corners,
    plot_report,
    sole_tilt_deg,
    stance_steps,
    stance_tilt,
)

from ..conftest import clip
from .test_riley_retarget import ingest


def _retarget(name: str, robot_name: str, start: int | None = None, stop: int | None = None, **cfg):
    motion = ingest(clip(name))
    if start is not None:
        motion = dataclasses.replace(motion, markers=motion.markers[start:stop], valid=motion.valid[start:stop])
    return RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(
        motion, StageContext(robot_name=robot_name, show_progress=False))


def test_a_sole_turned_90_degrees_reports_90_and_one_upside_down_180():
    rots = np.stack([np.eye(3), pin.exp3(np.array([np.pi / 2, 0, 0])), pin.exp3(np.array([0, -np.pi / 2, 0])),
                     pin.exp3(np.array([np.pi, 0, 0])), pin.exp3(np.array([0, 0, 2.0]))])[None]  # (1, 5, 3, 3)
    assert np.allclose(sole_tilt_deg(rots), [[0, 90, 90, 180, 0]], atol=1e-6)  # a yaw does not tilt
    tilt = np.repeat(sole_tilt_deg(rots), 2, axis=0)
    stance = np.array([[True, True, False, False, True], [False, False, False, False, False]])
    out = stance_tilt(tilt, stance)
    assert out["left"]["max"] == pytest.approx(90.0) and out["left"]["frames"] == 3
    assert 0 < out["left"]["p99"] <= 90.0 + 1e-9
    assert out["right"] == {"p99": 0.0, "max": 0.0, "frames": 0}  # no stance: no figures
    assert "p99_after_lead" not in out["left"]  # no lead frames given: none left out


def test_a_pure_yaw_of_a_pinned_sole_slips_its_corners_but_not_its_centre():
    """G1's sole pinned at one point, turning 1 degree a frame about the vertical: the centre skate is 0, every
    corner moves 2 r sin(0.5°) (r the half diagonal) a frame."""
    size = load_robot("g1").description.feet.sole_size
    n = 20
    pos = np.tile([0.1, -0.2, 0.0], (2, n, 1))
    yaw = np.radians(np.arange(n, dtype=float))
    rot = np.stack([pin.exp3(np.array([0.0, 0.0, a])) for a in yaw])
    rots = np.stack([rot, np.repeat(np.eye(3)[None], n, axis=0)])  # right sole held still
    corners = batched_sole_corners(pos, rots, size)
    for t in (0, 7, n - 1):  # the batched corners are sole_corners's
        assert np.allclose(corners[0, t], sole_corners(pos[0, t], rots[0, t], size))
    stance = np.ones((2, n), bool)
    stance[0, 10] = False  # a lift-off between frames 9 and 11: steps 9-10 and 10-11 are not stance pairs
    skate, slip = stance_steps(pos, corners, stance)
    assert len(skate) == len(slip) == (n - 1 - 2) + (n - 1)
    assert np.all(skate == 0.0)
    r = np.hypot(size[0], size[1]) / 2
    assert np.allclose(slip[: n - 3], 2 * r * np.sin(np.radians(0.5)))
    assert np.all(slip[n - 3:] == 0.0)
    assert np.all(sole_tilt_deg(rots) < 1e-6)


def test_after_lead_leaves_out_each_stances_first_frames_but_not_one_begun_at_frame_0():
    stance = np.array([[1, 1, 1, 0, 1, 1, 1, 1, 0, 1], [0, 1, 1, 1, 1, 0, 0, 0, 0, 0]], bool)
    assert after_lead(stance, 2).astype(int).tolist() == [[1, 1, 1, 0, 0, 0, 1, 1, 0, 0],
                                                          [0, 0, 0, 1, 1, 0, 0, 0, 0, 0]]
    assert np.array_equal(after_lead(stance, 0), stance)
    tilt = np.where(stance, 1.0, 0.0)
    tilt[0, 4] = 50.0  # a tilted first frame of a touchdown
    out = stance_tilt(tilt, stance, 2)["left"]
    assert out["max"] == 50.0 and out["max_after_lead"] == 1.0
    assert out["frames"] == 8 and out["frames_after_lead"] == 5 and out["lead_frames"] == 2


def test_g1_breakdance_window_reports_the_soles_own_tilt_and_slip(tmp_path):
    """Frames 4130-4210 of the breakdance on G1 at time scale 93.4 (both soles held in a stance wider than the legs
    reach: where they flipped over at 8d9fc6f): the report's figures are the output soles' own, whatever the
    retarget does there. Tilt from the trajectory's kinematics bounds the stance figures; the corners move at least
    as much as the centre (their mean)."""
    traj = _retarget("cmu_85_12_breakdance_sequence.c3d", "g1", 4130, 4210, time_scale=93.4)
    rep = traj.report
    robot = load_robot("g1")
    qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
    tilt = rep["stance_tilt_deg"]
    for side in ("left", "right"):
        frame = robot.keypoint_frame(f"{side}_foot")
        own = sole_tilt_deg(np.stack([robot.frame_placement(frame, q)[1] for q in qs])[None])[0]
        assert tilt[side]["frames"] > tilt[side]["frames_after_lead"] > 0  # G1's 0.1 s lead left out beside
        assert tilt[side]["lead_frames"] == round(RileyConfig().touchdown_time * 120)  # the clip's 120 Hz
        assert own.min() - 1e-6 <= tilt[side]["p99"] <= tilt[side]["max"] <= own.max() + 1e-6
        assert tilt[side]["max_after_lead"] <= tilt[side]["max"]
    assert rep["penetration_max_mm"] <= 2.0
    assert rep["corner_slip_mean_mm"] >= rep["foot_skate_mean_mm"] >= 0
    assert rep["corner_slip_max_mm"] >= rep["foot_skate_max_mm"] >= 0
    assert rep["corner_slip_max_mm"] >= rep["corner_slip_p99_mm"] >= 0
    t = np.arange(traj.n_frames)
    out = plot_report(tmp_path / "q.png", rate=traj.rate, fit_error=traj.fit_error, report=rep,
                      sole_pos=np.zeros((2, len(t), 3)), stance=np.zeros((2, len(t)), bool), title="g1")
    assert out.exists()


def test_hoap2_walk_soles_stay_flat_and_corners_slip_as_little_as_centres():
    rep = _retarget("btk_pig_fullbody_walk.c3d", "hoap2").report
    for side in ("left", "right"):
        assert rep["stance_tilt_deg"][side]["frames"] > 100
        assert rep["stance_tilt_deg"][side]["max"] < 1.0  # measured < 0.01°
    assert rep["foot_skate_mean_mm"] <= rep["corner_slip_mean_mm"] < 0.5  # measured 0.032 and 0.042
