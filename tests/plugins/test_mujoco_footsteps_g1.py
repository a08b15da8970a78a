"""balance = "footsteps" on the Unitree G1 (issue #25): the walk BVH retargeted by riley with its defaults.

The default ``com_drop`` scales with the robot (a fraction of the stand pose's CoM height), so G1's plan is exact
where HOAP-2's fixed 30 mm left its knees at their straight limit. The rollout still falls in the first single
support with the CoM feedback (pipeline/planning/com_feedback.py) at its defaults: models/g1/README.md
("Footstep walking") has the figures; the strict xfail below turns into a failure the day it walks.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.planning.footstep_plan import COM_DROP_FRACTION, plan_footsteps
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig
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


@pytest.mark.xfail(strict=True, reason="G1 falls in the first single support (2.3 s, feedback on; 2.1 s open loop): "
                   "models/g1/README.md, Footstep walking")
def test_g1_walks_the_bvh_walk_from_its_footsteps(walk: RobotTrajectory) -> None:
    rollout = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="footsteps", lead_in=1.0)).execute(
        walk, StageContext(robot_name="g1", show_progress=False))
    stats = rollout.summary_stats
    assert stats["feedback_gain"] > 0 and stats["feedback_com_error_rms_m"] is not None
    assert not rollout.fell, stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"]
