"""balance = "footsteps" at the defaults on models/kid, the made-up test robot: the "auto" options decide for a third
robot as they do for HOAP-2 and G1, from its servos and its plan alone (pipeline/planning/footstep_auto.py)."""

from __future__ import annotations

import numpy as np

from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip


def test_kid_walks_the_bvh_walk_at_the_defaults_with_only_its_soft_hip_yaws_boosted() -> None:
    motion = BvhIngester(BvhIngester.Config(plot=False)).read(clip("cmu_12_01_walk.bvh"), StageContext())
    walk = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="kid",
                                                                                  show_progress=False))
    stats = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="footsteps")).execute(
        walk, StageContext(robot_name="kid", show_progress=False)).summary_stats
    kid = load_robot("kid")
    # its hip yaw servos are 1.6 times its single-support pendulum, the other leg servos 3.2-4.3 times
    assert stats["balance_plan"]["leg_stiffness_boosted_joints"] == 2 == sum("hip_yaw" in j for j in kid.joint_names)
    assert (stats["upper_body"], stats["upper_body_scale"], stats["step_scale"]) == ("demo", 1.0, 0.5)
    assert stats["balance_plan"]["plan_zmp_inside_fraction"] >= 0.9
    assert not stats["fell"], stats
    assert stats["touchdowns"] == stats["balance_plan"]["steps"] == 6
    assert np.linalg.norm(stats["travel_m"]) > 0.8 * 0.5 * np.linalg.norm(stats["reference_travel_m"])
    assert stats["foot_slip_max_mm"] < 15  # measured 6.9 mm
    assert stats["zmp_inside_fraction"] > 0.9  # measured 0.948
