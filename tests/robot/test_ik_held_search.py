"""The held line search (pipeline/robot/ik/held_search.py, issues #19, #25): its violations are Pinocchio's
distances and rotation angles, one per hard task; on HOAP-2 with both soles hard and far soft targets (steps whose
pose drifts off the linearised hard rows by cm) no step leaves the soles further from their targets than the step
before (or the tolerance) while the soft targets are still approached; off, the same steps let the soles go; on a
real clip riley with ``held_line_search`` keeps the held soles the passes let go; bad options are one clear error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import ConfigError, InputError
from pipeline.robot import load_robot
from pipeline.robot.ik import (
    Damping,
    FrameOrientation,
    FramePosition,
    IKConfig,
    IKProblem,
    JointBounds,
    Kinematics,
    held_search,
)
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip

SOLES = ("l_sole", "r_sole")


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("hoap2")


def test_the_violations_are_pinocchios_distances_and_angles(robot: Robot) -> None:
    """Random poses against random targets: each point's distance and each rotation angle (small and large) are
    numpy's and ``pinocchio.log3``'s."""
    kin = Kinematics(robot)
    rng = np.random.default_rng(7)
    frames = [robot.frame_id(s) for s in SOLES]
    for scale in (1e-6, 1e-3, 0.5, 2.5):
        q = pin.randomConfiguration(robot.model, -np.ones(robot.nq), np.ones(robot.nq))
        pin.framesForwardKinematics(kin.model, kin.data, q)
        points = [FramePosition(f, kin.translation(f) + rng.normal(scale=scale, size=3), hard=True) for f in frames]
        rotations = [FrameOrientation(f, kin.rotation(f) @ pin.exp3(rng.normal(size=3) * scale / np.sqrt(3)),
                                      hard=True) for f in frames]
        search = held_search.HeldSearch(kin)
        assert search.start([*points, *rotations])
        out = np.full(5, np.nan)
        search._violations(q, out)
        distances = [np.linalg.norm(t.target - kin.translation(t.frame)) for t in points]
        angles = [np.linalg.norm(pin.log3(kin.rotation(t.frame).T @ t.target)) for t in rotations]
        np.testing.assert_allclose(out[:4], [*distances, *angles], rtol=1e-9, atol=1e-15)
        assert out[4] == 0.0
    assert not held_search.HeldSearch(kin).start([])


def _soles_off(robot: Robot, q: np.ndarray, stand: np.ndarray) -> float:
    return max(float(np.linalg.norm(robot.frame_placement(s, q)[0] - robot.frame_placement(s, stand)[0]))
               for s in SOLES)


@pytest.mark.parametrize("active_set", ["exact", "passes"])
def test_no_step_lets_the_hard_soles_go_further_and_the_soft_targets_are_still_approached(
        robot: Robot, active_set: str) -> None:
    """HOAP-2 standing, both soles' positions hard, the hands and pelvis pulled far away (one step at a time): off,
    the pose a step reaches leaves a sole more than 5 mm off (the linearised rows hold, the pose does not); on,
    after every step each sole is within max(its distance before, the tolerance) of its target, and the hands are
    nearer their targets than at the start."""
    kin = Kinematics(robot)
    stand = robot.pose_q("stand")
    reach = (("left_hand", [0.5, 0.4, 0.6]), ("right_hand", [-0.5, -0.4, -0.2]), ("pelvis", [0.2, 0.2, 0.1]))

    def steps(halvings: int) -> tuple[list[float], float, IKProblem]:
        hard = [FramePosition(robot.frame_id(s), robot.frame_placement(s, stand)[0], hard=True) for s in SOLES]
        far = [FramePosition(robot.frame_id(robot.keypoint_frame(k)), t, weight=10.0) for k, t in reach]
        problem = IKProblem(kin, [*hard, *far, Damping(robot, 1e-6)], [JointBounds(robot)])
        config = IKConfig(iterations=1, active_set=active_set, release_bounds=True, held_line_search=halvings)
        q, offs = stand.copy(), []
        for _ in range(12):
            q = problem.solve(q, config).q
            offs.append(_soles_off(robot, q, stand))
        miss = sum(float(np.linalg.norm(robot.frame_placement(robot.keypoint_frame(k), q)[0] - t)) for k, t in reach)
        return offs, miss, problem

    off, _, plain = steps(0)
    assert max(off) > 5e-3 and not plain.held_stats.any()
    on, miss, searched = steps(5)
    before = 0.0
    for now in on:
        assert now <= max(before, held_search.TOLERANCE) + 1e-12
        before = now
    start = sum(float(np.linalg.norm(robot.frame_placement(robot.keypoint_frame(k), stand)[0] - t)) for k, t in reach)
    assert miss < start - 0.1  # the hands and pelvis still moved 10 cm and more towards their targets
    stats = searched.held_stats
    assert stats[held_search.SEARCHED] == 12 and stats[held_search.CORRECTED] > 0


def test_riley_with_the_held_line_search_keeps_the_held_soles_the_passes_let_go() -> None:
    """G1's karate, frames 3150-3600 (a wide stance no pose within the joint limits holds on both soles) at time scale
    90.9 (the passes' found scale on the whole clip): with the passes the frame's steps flip and the held soles leave
    their pins by cm in most frames; with the line search they are off in a tenth of the frames, by a third as much,
    the report counts the frames it shrank a step in and those it refused one in (few), and the floor and joint
    limits are kept."""
    motion = C3dIngester(C3dIngesterConfig(plot=False)).read(clip("cmu_135_02_karate_empi.c3d"),
                                                             StageContext(show_progress=False))
    motion = dataclasses.replace(motion, markers=motion.markers[3150:3600], valid=motion.valid[3150:3600])
    reports = [RileyRetargeter(RileyConfig(plot=False, time_scale=90.9, held_line_search=h)).retarget(
        motion, StageContext(robot_name="g1", show_progress=False)).report for h in (0, 5)]
    off, on = reports[0]["held_soles"], reports[1]["held_soles"]
    assert off["frames_off"] > 100 and off["max_off_mm"] > 50.0
    assert on["frames_off"] < off["frames_off"] / 10 and on["max_off_mm"] < off["max_off_mm"] / 3
    counts = reports[1]["active_set"]
    assert counts["line_search_shrunk_frames"] > 0 and reports[0]["active_set"]["line_search_shrunk_frames"] == 0
    assert counts["line_search_refused_frames"] < 50
    for rep in reports:
        assert rep["penetration_max_mm"] <= 2.0 and rep["joint_limit_violations"] == 0


def test_bad_line_search_options_are_one_clear_error() -> None:
    with pytest.raises(InputError, match="held_line_search"):
        IKConfig(held_line_search=-1)
    with pytest.raises(InputError, match="held_tolerance"):
        IKConfig(held_tolerance=float("nan"))
    with pytest.raises(ConfigError, match="held_line_search"):
        RileyConfig(held_line_search=-2)
