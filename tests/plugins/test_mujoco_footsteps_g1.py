"""balance = "footsteps" on the Unitree G1 (issue #25): the shared walks retargeted by riley with its defaults.

The default ``com_drop`` scales with the robot (a fraction of the stand pose's CoM height), so G1's plan is exact
where HOAP-2's fixed 30 mm left its knees at their straight limit. At the footstep defaults (``"auto"``, decided from
the robot and the plan: pipeline/planning/footstep_auto.py, pipeline/planning/leg_stiffness.py) G1 walks both walks:
its leg servos, softer than 3 times its single-support pendulum, are made 8 times as stiff (every 1 ms), its upper
body keeps a quarter of the demonstration's motion on the BVH walk and holds the stand pose on the PiG walk (more
makes the plan's multibody ZMP leave the stance sole), and the PiG walk's soles are turned along the walk (its
demonstration toes out 18-26 degrees) and its steps shortened to 0.3.
models/g1/README.md ("Footstep walking") has the figures and the margins.
"""

from __future__ import annotations

import itertools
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
    assert old.stats["ik_sole_error_max"] > 1e-3  # measured 6.8 mm (1.8 m, 47 frames at a limit, before d4864eb's IK)
    sens = plan.com_sensitivity
    assert sens.shape == (plan.trajectory.n_frames, g1.n, 2) and np.all(np.isfinite(sens))


def _walk(traj: RobotTrajectory, **footsteps: Any) -> Mapping[str, Any]:
    """The executor's defaults but for the ``[execute.footsteps]`` options given (lead-in 0.5 s)."""
    rollout = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="footsteps",
                                                  footsteps=FootstepConfig(**footsteps))).execute(
        traj, StageContext(robot_name="g1", show_progress=False))
    return rollout.summary_stats


def test_g1_walks_the_bvh_walk_at_the_defaults(walk: RobotTrajectory) -> None:
    stats = _walk(walk)
    plan = stats["balance_plan"]
    assert (stats["upper_body"], stats["upper_body_scale"], stats["step_scale"]) == ("demo", 0.25, 0.5)
    tried = plan["auto_tried"]
    assert [t[:2] for t in tried] == [[1.0, 0.5], [0.75, 0.5], [0.5, 0.5], [0.25, 0.5]]
    assert all(t[2] < 0.9 for t in tried[:-1])  # measured 0.55, 0.68, 0.80: the demonstration's arms move too fast
    assert plan["plan_zmp_inside_fraction"] == pytest.approx(tried[-1][2], abs=1e-4) and tried[-1][2] >= 0.9  # 0.92
    assert plan["leg_stiffness_boosted_joints"] == len(load_robot("g1").joint_group("legs"))  # all of G1's
    assert stats["leg_stiffness_gain_max"] > 1  # measured 9.7 (the hip yaw: 150 N·m/rad against 8 x 201)
    assert not stats["fell"], stats
    assert stats["touchdowns"] == plan["steps"] == 6
    planned = 0.5 * np.linalg.norm(stats["reference_travel_m"])
    assert np.linalg.norm(stats["travel_m"]) > 0.8 * planned  # measured 1.33 of 1.48 m
    assert stats["foot_slip_max_mm"] < 15  # measured 6.0 mm (3.3 with the upper body held)
    assert stats["zmp_inside_fraction"] > 0.93  # measured 0.968
    assert stats["feedback_com_error_rms_m"] < 0.01  # measured 4.6 mm


def test_without_the_leg_stiffness_g1_falls_in_the_first_single_support(walk: RobotTrajectory) -> None:
    """The stiffness is what makes it walk: the other defaults alone fall (the first touch-down)."""
    stats = _walk(walk, leg_stiffness=0.0)
    assert stats["fell"] and stats["fall_time_s"] < 3.0 and "leg_stiffness_gain_max" not in stats


def test_g1_walks_the_pig_walk_at_the_defaults() -> None:
    """The PiG walk's steps are 25 cm apart, fast and toed out 18-26 degrees on G1: with its toe-out no upper body
    scale makes its plan feasible (held), no step_scale either, the closest is the smallest tried (0.3); there, with
    the soles turned along the walk (toe_out 0: pipeline/planning/footstep_auto.py), the plan is feasible, and it
    walks (with its toe-out, before: slip 7.1 mm, ZMP inside 0.969)."""
    motion = C3dIngester(C3dIngester.Config(plot=False)).read(clip("btk_pig_fullbody_walk.c3d"), StageContext())
    pig = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1", show_progress=False))
    stats = _walk(pig)
    tried = stats["balance_plan"]["auto_tried"]
    assert [t[:2] for t in tried] == [[b, 0.5] for b in (1.0, 0.75, 0.5, 0.25)] + [[0.0, s] for s in
                                                                                 (0.5, 0.45, 0.4, 0.35, 0.3)]
    shares = [t[2] for t in tried[4:]]
    assert all(a < b < 0.9 for a, b in itertools.pairwise(shares))  # measured 0.47 ... 0.78
    straight = stats["balance_plan"]["auto_tried_toe_out_0"]
    assert [t[:2] for t in straight] == [[b, 0.3] for b in (1.0, 0.75, 0.5, 0.25, 0.0)]
    assert straight[-1][2] >= 0.9 > tried[-1][2]  # measured 1.00 along the walk, 0.77 with the toe-out
    assert stats["upper_body"] == "hold" and stats["step_scale"] == 0.3 and stats["balance_plan"]["toe_out"] == 0.0
    assert not stats["fell"], stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"] == 5
    planned = 0.3 * np.linalg.norm(stats["reference_travel_m"])
    assert np.linalg.norm(stats["travel_m"]) > 0.7 * planned  # measured 0.66 of 0.83 m
    assert stats["foot_slip_max_mm"] < 15  # measured 5.3 mm (7.1 with its toe-out)
    assert stats["zmp_inside_fraction"] > 0.93  # measured 0.973 (0.969 with its toe-out)


def test_a_faster_bvh_walk_gets_shorter_steps_and_still_walks(walk: RobotTrajectory) -> None:
    """Played 25 % faster (time_scale 0.8) the plan at step_scale 0.5 and 0.45 is not feasible on G1 (its multibody
    ZMP leaves the stance sole), so "auto" shortens the steps to 0.4, and the walk stands."""
    rollout = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="footsteps", time_scale=0.8)).execute(
        walk, StageContext(robot_name="g1", show_progress=False))
    stats = rollout.summary_stats
    assert stats["step_scale"] == 0.4 and stats["upper_body"] == "hold"
    assert [t[:2] for t in stats["balance_plan"]["auto_tried"][4:]] == [[0.0, 0.5], [0.0, 0.45], [0.0, 0.4]]
    assert not stats["fell"], stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"] == 6
    assert stats["foot_slip_max_mm"] < 15  # measured 7.1 mm
    assert stats["zmp_inside_fraction"] > 0.93  # measured 0.975
