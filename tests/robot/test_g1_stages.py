"""The Unitree G1 (models/g1, issue #25) through the stages from its robot.toml alone: riley retargets the shared clips.

Short slices (the first 2 s) of two clips of different kinds, the CMU karate C3D and the CMU walk BVH, retargeted
by riley on G1 with its default settings: no joint outside its range, no sole corner below the floor (checked here
from the trajectory by forward kinematics, not from the report), joint speeds within robot.toml's limit, and the
keypoint RMS under the G1 target, which robot.toml [retarget.targets] scales from HOAP-2's by the leg length.
The footstep plan of the walk (balance = "footsteps") is exact on G1 with ``[execute.footsteps] com_drop = 0.05``;
the rollout of it falls (open-loop playback; models/g1/README.md has the figures), which is not tested here.
``synergy demo --robot g1`` puts every demo run on G1 (the whole demo takes 1.5 min: run by hand, figures in
models/g1/README.md), and an unknown robot is one line, exit code 2.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline.artifacts import Motion, RobotTrajectory
from pipeline.control.double_support import sole_frames
from pipeline.control.support import sole_corners
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.c3d_ingest import C3dIngester
from plugins.riley import RileyConfig, RileyRetargeter, robot_targets
from plugins.riley.quality import TARGETS

from ..conftest import clip

SECONDS = 2.0
CLIPS = {"karate": (C3dIngester, "cmu_135_02_karate_empi.c3d"), "bvh_walk": (BvhIngester, "cmu_12_01_walk.bvh")}
HOAP2_LEG = 0.20  # m, hip -> knee -> ankle of HOAP-2, whose keypoint RMS target is TARGETS["keypoint_rms_m"]


def first_seconds(motion: Motion, seconds: float) -> Motion:
    n = round(seconds * motion.rate)
    return dataclasses.replace(motion, markers=motion.markers[:n], valid=motion.valid[:n])


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("g1")


@pytest.fixture(scope="module")
def retargeted() -> dict[str, RobotTrajectory]:
    out = {}
    for name, (cls, file) in CLIPS.items():
        motion = first_seconds(cls(cls.Config(plot=False)).read(clip(file), StageContext()), SECONDS)
        out[name] = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1"))
    return out


def leg_length(robot: Robot) -> float:
    q = robot.pose_q("stand")
    hip, knee, ankle = (robot.frame_placement(robot.keypoint_frame(f"left_{k}"), q)[0] for k in ("hip", "knee",
                                                                                                   "ankle"))
    return float(np.linalg.norm(knee - hip) + np.linalg.norm(ankle - knee))


def test_the_g1_rms_target_is_hoap2s_scaled_by_the_leg_length(robot: Robot) -> None:
    leg = leg_length(robot)
    assert leg == pytest.approx(0.606, abs=0.002)  # models/g1/README.md: thigh 0.306 m + shank 0.300 m
    target = robot_targets(robot)["keypoint_rms_m"]
    assert target == pytest.approx(TARGETS["keypoint_rms_m"] * leg / HOAP2_LEG, abs=1e-4)


@pytest.mark.parametrize("name", list(CLIPS))
def test_a_short_slice_retargets_on_g1_within_limits_above_the_floor_and_under_the_rms_target(
        retargeted: dict[str, RobotTrajectory], robot: Robot, name: str) -> None:
    traj = retargeted[name]
    report = traj.report
    assert traj.robot == "g1" and traj.joint_names == robot.joint_names and len(robot.joint_names) == 29
    assert report["frames"] == traj.n_frames == round(SECONDS * 120) - report["dropped_leading_frames"]
    assert np.all(np.isfinite(traj.joint_pos))
    assert np.all(traj.joint_pos >= robot.lower - 1e-9) and np.all(traj.joint_pos <= robot.upper + 1e-9)
    assert report["joint_limit_violations"] == 0
    speed = np.abs(np.diff(traj.joint_pos, axis=0)) * traj.rate
    assert speed.max() <= robot.description.velocity_limit + 1e-6
    lowest = np.inf
    for t in range(traj.n_frames):
        q = robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t])
        for frame in sole_frames(robot).values():
            pos, rot = robot.frame_placement(frame, q)
            lowest = min(lowest, float(sole_corners(pos, rot, robot.description.feet.sole_size)[:, 2].min()))
    assert lowest >= -1e-6  # no sole corner below the floor (measured 0 on both)
    assert report["penetration_max_mm"] <= robot_targets(robot)["penetration_max_mm"]
    # measured 0.83 cm (karate), 1.32 cm (walk) against the G1 target 4.55 cm; HOAP-2's 1.5 cm holds too
    assert report["keypoint_rms_m"] < robot_targets(robot)["keypoint_rms_m"]
    assert report["keypoint_rms_m"] < TARGETS["keypoint_rms_m"]
    assert report["targets"]["keypoint_rms_m"]["target"] == robot_targets(robot)["keypoint_rms_m"]


@pytest.mark.parametrize("name", list(CLIPS))
def test_the_g1_report_has_every_quality_figure(retargeted: dict[str, RobotTrajectory], robot: Robot,
                                                 name: str) -> None:
    report = retargeted[name].report
    assert set(report["keypoint_rms_by_name_m"]) >= {"left_hand", "right_hand", "left_ankle", "right_ankle"}
    assert 0.0 <= report["foot_skate_mean_mm"] < 5.0  # measured 0 on both slices
    assert 0.0 <= report["frames_at_a_limit_share"] <= 1.0
    assert set(report["joint_limit_share"]) <= set(robot.joint_names)
    assert report["time_scale_needed"] > 0 and set(report["time_scale_needed_by"]) == {"velocity", "torque"}
    # the root moves with G1's leg over the human's: a G1 leg is about 0.7 of an adult's
    assert 0.65 < report["root_ratio"] < 0.8  # measured 0.685 (karate), 0.771 (walk)


# -- footstep plan ---------------------------------------------------------------------------------------
def test_the_footstep_plan_of_the_walk_is_exact_on_g1(robot: Robot) -> None:
    from pipeline.planning.footstep_plan import plan_footsteps
    from pipeline.planning.footsteps import sole_poses

    motion = BvhIngester(BvhIngester.Config(plot=False)).read(clip("cmu_12_01_walk.bvh"), StageContext())
    walk = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1"))
    plan = plan_footsteps(robot, walk, lead_in=1.0, com_drop=0.05)
    stats = plan.stats
    assert stats["steps"] == 6 and stats["step_sides"] == [0, 1, 0, 1, 0, 1]
    assert stats["ik_sole_error_max"] < 1e-8 and stats["ik_com_error_max_m"] < 1e-8  # measured 1e-10
    assert stats["ik_frames_at_leg_limit"] == 0
    assert stats["joint_velocity_peak_rad_s"] <= robot.description.velocity_limit  # measured 15.0 rad/s
    traj = plan.trajectory
    com = np.array([robot.com(robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t]))
                    for t in range(traj.n_frames)])
    np.testing.assert_allclose(com, plan.com, atol=1e-8)
    assert np.ptp(com[:, 2]) < 1e-8
    pos, _ = sole_poses(robot, traj)
    assert np.all(np.abs(pos[..., 2][plan.gait.contacts]) < 1e-8)
    assert pos[..., 2].max() == pytest.approx(0.025, abs=1e-4)  # the swing soles rise to the clearance


# -- synergy demo --robot ---------------------------------------------------------------------------------
def test_demo_configs_put_every_run_on_the_chosen_robot(tmp_path: Path) -> None:
    from pipeline.cli import demo_configs
    from pipeline.resources import DEFAULT_ROBOT

    assert {raw["run"]["robot"] for raw in demo_configs(tmp_path).values()} == {DEFAULT_ROBOT}
    runs = demo_configs(tmp_path, "g1")
    assert set(runs) == {"clip", "squat", "punch"}
    assert {raw["run"]["robot"] for raw in runs.values()} == {"g1"}


def test_demo_on_an_unknown_robot_is_one_line_exit_2_and_writes_nothing(tmp_path: Path,
                                                                         capsys: pytest.CaptureFixture[str]) -> None:
    from pipeline.cli import main

    assert main(["demo", "--robot", "g2", "--out", str(tmp_path / "runs")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "unknown robot 'g2'" in err and "g1" in err, err
    assert not (tmp_path / "runs").exists()
