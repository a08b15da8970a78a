"""The squat on the second humanoid, ``kid``, from its robot.toml alone; the squat's joints come from robot.toml."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.errors import RobotError
from pipeline.robot import load_robot
from pipeline.robot.description import load_description
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.squat._plot import plot_joints

from ..robot._edited import edited_robot_folder


def test_kid_squats_in_mujoco_with_its_feet_still(tmp_path):
    ctx = StageContext(robot_name="kid", extras_dir=tmp_path, show_progress=False)
    rollout = SquatExecutor(SquatExecutorConfig(mode="joint")).execute(None, ctx)
    stats = rollout.summary_stats
    assert rollout.robot == "kid" and not rollout.fell and stats["returned_to_start"]
    assert stats["com_lowering_pct"] == pytest.approx(stats["com_lowering_commanded_pct"], abs=3.0)
    assert stats["feet_moved_mm"] < 1.0 and stats["both_feet_in_contact_fraction"] == 1.0
    assert stats["min_zmp_margin_mm"] > 20.0
    assert (tmp_path / "squat.png").stat().st_size > 0  # the plot of kid's [tasks.squat] plot_joints


def kid_with(tmp_path: Path, old: str, new: str) -> Robot:
    return Robot(load_description(edited_robot_folder(tmp_path, "kid", old, new)))


PLOTTED = 'plot_joints = ["r_hip_pitch", "r_knee", "r_ankle_pitch", "waist_pitch", "r_shoulder_pitch", "r_elbow"]'


def test_the_plotted_joints_are_robot_toml_s(tmp_path):
    kid = load_robot("kid")
    assert plot_joints(kid) == ("r_hip_pitch", "r_knee", "r_ankle_pitch", "waist_pitch", "r_shoulder_pitch", "r_elbow")
    # without [tasks.squat] plot_joints: the right leg, the waist and the right arm
    bare = kid_with(tmp_path / "bare", PLOTTED, "")
    groups = ("right_leg", "waist", "right_arm")
    assert plot_joints(bare) == tuple(j for g in groups for j in kid.joint_group(g))
    bad = kid_with(tmp_path / "bad", PLOTTED, 'plot_joints = ["r_wrist"]')
    with pytest.raises(RobotError, match=r"robot.toml: \[tasks.squat\] plot_joints must list joints of the robot"):
        plot_joints(bad)
