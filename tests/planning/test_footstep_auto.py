"""pipeline.planning.footstep_auto: the footstep walk's "auto" upper body and step scale, decided from the plan.

HOAP-2's plan with the demonstration's upper body at step_scale 0.5 is feasible (its multibody ZMP inside the stance
sole in 0.99 of the BVH walk's single-support frames), so "auto" is exactly the former fixed defaults; G1's is not
and keeps a quarter of the demonstration's upper-body motion (the G1 walks at the defaults are in
tests/plugins/test_mujoco_footsteps_g1.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.planning.footstep_auto import FEASIBLE, STEP_SCALES, plan_walk, scale_upper_body, zmp_inside
from pipeline.planning.footstep_plan import plan_footsteps
from pipeline.robot import load_robot
from pipeline.robot.simulation import Simulation
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip


def _walk(robot: str) -> RobotTrajectory:
    motion = BvhIngester(BvhIngester.Config(plot=False)).read(clip("cmu_12_01_walk.bvh"), StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name=robot,
                                                                                   show_progress=False))


@pytest.fixture(scope="module")
def hoap2_walk() -> RobotTrajectory:
    return _walk("hoap2")


def test_auto_keeps_hoap2s_former_defaults_exactly(hoap2_walk: RobotTrajectory) -> None:
    robot = load_robot("hoap2")
    kp = Simulation(robot).servo_gains()[0]
    auto = plan_walk(robot, hoap2_walk, kp, lead_in=1.0)
    fixed = plan_footsteps(robot, hoap2_walk, kp, lead_in=1.0, step_scale=0.5, upper_body="demo")
    assert auto.stats["auto_tried"] == [[1.0, STEP_SCALES[0], pytest.approx(auto.stats["plan_zmp_inside_fraction"],
                                                                            abs=1e-4)]]
    assert (auto.stats["upper_body"], auto.stats["upper_body_scale"], auto.stats["step_scale"]) == ("demo", 1.0, 0.5)
    assert auto.stats["plan_zmp_inside_fraction"] >= FEASIBLE  # measured 0.992
    np.testing.assert_array_equal(auto.trajectory.joint_pos, fixed.trajectory.joint_pos)
    np.testing.assert_array_equal(auto.servo_offsets, fixed.servo_offsets)


def test_given_options_are_planned_as_they_are(hoap2_walk: RobotTrajectory) -> None:
    robot = load_robot("hoap2")
    plan = plan_walk(robot, hoap2_walk, None, lead_in=0.5, step_scale=0.4, upper_body="hold")
    assert "auto_tried" not in plan.stats
    assert (plan.stats["step_scale"], plan.stats["upper_body"], plan.stats["upper_body_scale"]) == (0.4, "hold", 0)
    assert plan.stats["plan_zmp_inside_fraction"] == zmp_inside(robot, plan) == 1.0  # arms still: always inside


def test_g1_keeps_as_much_of_the_demonstrations_upper_body_as_its_plan_allows() -> None:
    robot = load_robot("g1")
    walk = _walk("g1")
    demo = plan_footsteps(robot, walk, lead_in=1.0, upper_body="demo")
    assert zmp_inside(robot, demo) < 0.7  # measured 0.55: the demonstration's arms and waist on G1's heavier limbs
    plan = plan_walk(robot, walk, None, lead_in=1.0, step_scale=0.5)
    assert [t[:2] for t in plan.stats["auto_tried"]] == [[1.0, 0.5], [0.75, 0.5], [0.5, 0.5], [0.25, 0.5]]
    assert plan.stats["upper_body_scale"] == 0.25 and plan.stats["plan_zmp_inside_fraction"] >= FEASIBLE
    stand = robot.split_q(robot.pose_q("stand"))[2]
    others = np.array([n not in robot.joint_group("legs") for n in robot.joint_names])
    np.testing.assert_allclose(plan.trajectory.joint_pos[-1, others] - stand[others],
                               0.25 * (walk.joint_pos[-1, others] - stand[others]), atol=1e-12)  # its last frame held
    scaled = scale_upper_body(robot, walk, 0.25)
    np.testing.assert_array_equal(scaled.joint_pos[:, ~others], walk.joint_pos[:, ~others])  # the legs untouched
    np.testing.assert_array_equal(scale_upper_body(robot, walk, 0.0).joint_pos[:, others],
                                  np.tile(stand[others], (walk.n_frames, 1)))
