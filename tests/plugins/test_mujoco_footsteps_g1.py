"""balance = "footsteps" on the Unitree G1 (issue #25): the shared walks retargeted by riley with its defaults.

The default ``com_drop`` scales with the robot (a fraction of the stand pose's CoM height), so G1's plan is exact
where HOAP-2's fixed 30 mm left its knees at their straight limit. At the footstep defaults G1 falls in the first
single support; with the upper body held at the stand pose and the leg stiffness feedback
(pipeline/planning/leg_stiffness.py, ``leg_stiffness = 5``) it walks both walks (the PiG walk with shorter steps):
models/g1/README.md ("Footstep walking") has the figures.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.planning.footstep_plan import COM_DROP_FRACTION, plan_footsteps
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.c3d_ingest import C3dIngester
from plugins.mujoco_execute import FootstepConfig, MujocoExecutor, MujocoExecutorConfig
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip


@pytest.fixture(scope="module")
def g1() -> Robot:
    return load_robot("g1")


@pytest.fixture(scope="module")
def walk() -> RobotTrajectory:
    motion = BvhIngester(BvhIngester.Config(plot=False)).read(clip("cmu_12_01_walk.bvh"), StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1", show_progress=False))


def test_the_default_com_drop_scales_with_the_robot_and_keeps_g1s_walk_ik_exact(g1: Robot,
                                                                                walk: RobotTrajectory) -> None:
    plan = plan_footsteps(g1, walk, lead_in=1.0)
    stand_height = g1.com(g1.pose_q("stand"))[2]
    assert plan.stats["com_drop_m"] == pytest.approx(COM_DROP_FRACTION * stand_height)  # 74.5 mm of 690 mm
    assert plan.stats["ik_sole_error_max"] < 1e-8 and plan.stats["ik_frames_at_leg_limit"] == 0  # measured 9e-11
    assert plan.stats["steps"] == 6
    hoap2 = load_robot("hoap2")
    assert COM_DROP_FRACTION * hoap2.com(hoap2.pose_q("stand"))[2] == pytest.approx(0.03, abs=5e-4)  # its old 30 mm
    old = plan_footsteps(g1, walk, lead_in=1.0, com_drop=0.03)  # the former fixed default, a HOAP-2 number
    assert old.stats["ik_frames_at_leg_limit"] > 10 and old.stats["ik_sole_error_max"] > 0.1  # measured 47, 1.8 m
    sens = plan.com_sensitivity
    assert sens.shape == (plan.trajectory.n_frames, g1.n, 2) and np.all(np.isfinite(sens))


def _walk(traj: RobotTrajectory, **footsteps: Any) -> Mapping[str, Any]:
    rollout = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="footsteps", lead_in=1.0,
                                                  footsteps=FootstepConfig(**footsteps))).execute(
        traj, StageContext(robot_name="g1", show_progress=False))
    return rollout.summary_stats


def test_g1_walks_the_bvh_walk_from_its_footsteps_with_stiff_legs_and_the_upper_body_held(walk: RobotTrajectory
                                                                                        ) -> None:
    stats = _walk(walk, upper_body="hold", leg_stiffness=5.0)
    assert stats["feedback_gain"] > 0 and stats["feedback_com_error_rms_m"] < 0.02  # measured 8.7 mm
    assert stats["leg_stiffness_gain_max"] > 1  # G1's servos are softer than 5 x its pendulum: measured 5.7
    assert not stats["fell"], stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"] == 6
    planned = 0.5 * np.linalg.norm(stats["reference_travel_m"])  # the default step_scale 0.5
    assert np.linalg.norm(stats["travel_m"]) > 0.85 * planned  # measured 1.35 of 1.48 m
    assert stats["foot_slip_max_mm"] < 15  # measured 7.0 mm
    assert stats["zmp_inside_fraction"] > 0.95  # measured 0.969


def test_without_the_leg_stiffness_g1_falls_in_the_first_single_support(walk: RobotTrajectory) -> None:
    """The stiffness is what makes it walk: the upper body held alone falls (2.49 s, the first touch-down)."""
    stats = _walk(walk, upper_body="hold")
    assert stats["fell"] and stats["fall_time_s"] < 3.0 and "leg_stiffness_gain_max" not in stats


def test_g1_walks_the_pig_walk_with_shorter_steps() -> None:
    """The PiG walk's steps are 25 cm apart on G1 (its swing ankle roll at the limit); at step_scale 0.4 it walks."""
    motion = C3dIngester(C3dIngester.Config(plot=False)).read(clip("btk_pig_fullbody_walk.c3d"), StageContext())
    pig = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1", show_progress=False))
    stats = _walk(pig, upper_body="hold", leg_stiffness=5.0, step_scale=0.4)
    assert not stats["fell"], stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"] == 5
    planned = 0.4 * np.linalg.norm(stats["reference_travel_m"])
    assert np.linalg.norm(stats["travel_m"]) > 0.7 * planned  # measured 0.82 of 1.09 m
    assert stats["foot_slip_max_mm"] < 30  # measured 17.7 mm
    assert stats["zmp_inside_fraction"] > 0.9  # measured 0.930
