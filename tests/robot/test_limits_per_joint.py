"""robot.toml ``[limits.velocity_per_joint]`` / ``[limits.effort_per_joint]`` (issue #25): per-joint velocity and
torque limits beside the scalar defaults, validated when the robot loads, and the one per-joint source that
feasibility, the hardware preflight and riley's report read."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.bridge.preflight import Limits, preflight
from pipeline.errors import InputError, RobotError
from pipeline.robot import feasibility, load_robot
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip
from ._edited import edited_robot_folder

RETARGET = "\n[retarget]"  # the kid robot.toml table after [limits]: the per-joint tables go before it


def kid_with(tmp_path: Path, tables: str) -> Robot:
    """models/kid with ``tables`` (TOML text) added after its [limits] table."""
    return load_robot(edited_robot_folder(tmp_path, "kid", RETARGET, f"\n{tables}\n{RETARGET}"))


def stand_trajectory(robot: Robot, frames: int, rate: float) -> RobotTrajectory:
    """``frames`` frames of the stand pose at ``rate`` (joint angles to be edited by the caller)."""
    pose = robot.description.poses["stand"]
    joints = np.array([pose.joints.get(j, 0.0) for j in robot.joint_names])
    return RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(pose.base_pos, (frames, 1)), base_quat=np.tile(pose.base_quat, (frames, 1)),
                           joint_pos=np.tile(joints, (frames, 1)))


@pytest.mark.parametrize("name", ["hoap2", "kid"])
def test_robots_with_scalars_only_have_the_scalar_for_every_joint(name: str) -> None:
    robot = load_robot(name)
    assert not robot.description.velocity_per_joint and not robot.description.effort_per_joint
    assert np.array_equal(robot.velocity_limits, np.full(robot.n, robot.description.velocity_limit))
    assert np.array_equal(robot.effort_limits, np.full(robot.n, robot.description.effort_limit))


def test_the_listed_joints_take_their_value_and_the_others_keep_the_scalar(tmp_path: Path) -> None:
    kid = load_robot("kid")
    first, last = kid.joint_names[0], kid.joint_names[-1]
    robot = kid_with(tmp_path, f"[limits.velocity_per_joint]\n{first} = 3.5\n\n[limits.effort_per_joint]\n"
                               f"{last} = 12\n{first} = 60.0\n")
    assert robot.velocity_limits[0] == 3.5 and np.all(robot.velocity_limits[1:] == kid.description.velocity_limit)
    assert robot.effort_limits[-1] == 12.0 and robot.effort_limits[0] == 60.0
    assert np.all(robot.effort_limits[1:-1] == kid.description.effort_limit)


@pytest.mark.parametrize(("table", "value", "key"), [
    ("velocity_per_joint", "0.0", "limits.velocity_per_joint.{j}"),
    ("velocity_per_joint", "-2.0", "limits.velocity_per_joint.{j}"),
    ("effort_per_joint", "nan", "limits.effort_per_joint.{j}"),
    ("effort_per_joint", "inf", "limits.effort_per_joint.{j}"),
    ("effort_per_joint", '"fast"', "limits.effort_per_joint.{j}"),
    ("velocity_per_joint", "true", "limits.velocity_per_joint.{j}"),
])
def test_a_bad_per_joint_value_is_refused_naming_robot_toml_and_the_key(tmp_path: Path, table: str, value: str,
                                                                     key: str) -> None:
    joint = load_robot("kid").joint_names[2]
    with pytest.raises(RobotError) as info:
        kid_with(tmp_path, f"[limits.{table}]\n{joint} = {value}\n")
    message = str(info.value)
    assert "robot.toml" in message and key.format(j=joint) in message and "finite number > 0" in message
    assert "\n" not in message and info.value.evidence["key"] == key.format(j=joint)
    assert info.value.exit_code == 2


def test_an_unknown_joint_is_refused_naming_robot_toml_the_table_and_the_joints(tmp_path: Path) -> None:
    kid = load_robot("kid")
    with pytest.raises(RobotError) as info:
        kid_with(tmp_path, "[limits.effort_per_joint]\nno_such_joint = 10.0\n")
    message = str(info.value)
    assert "robot.toml" in message and "[limits.effort_per_joint] names ['no_such_joint']" in message
    assert kid.joint_names[0] in message and info.value.evidence["key"] == "limits.effort_per_joint"


def test_a_per_joint_table_that_is_not_a_table_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RobotError, match=r"robot\.toml: \[limits\.velocity_per_joint\] must be a table"):
        load_robot(edited_robot_folder(tmp_path, "kid", "velocity = 8.0", "velocity = 8.0\nvelocity_per_joint = 3"))


def test_a_non_positive_scalar_default_is_refused(tmp_path: Path) -> None:
    with pytest.raises(RobotError, match=r"robot\.toml: limits\.effort = -40\.0 is not a valid limit"):
        load_robot(edited_robot_folder(tmp_path, "kid", "effort = 40.0", "effort = -40.0"))


def test_feasibility_checks_each_joint_against_its_own_limit(tmp_path: Path) -> None:
    """Joint a at 3 rad/s (its own limit 2), joint b at -6 rad/s (the scalar 8): only the per-joint limits refuse it,
    naming a, and the time scale is a's 3 / 2."""
    kid = load_robot("kid")
    a, b = kid.joint_group_indices("right_arm")[:2]
    robot = kid_with(tmp_path, f"[limits.velocity_per_joint]\n{kid.joint_names[a]} = 2.0\n")
    rate, frames = 100.0, 6
    q = np.zeros((frames, robot.n))
    q[:, a] = np.arange(frames) * 3.0 / rate
    q[:, b] = -np.arange(frames) * 6.0 / rate  # away from its upper limit
    names = robot.joint_names
    assert feasibility.check_velocity(q, rate, robot.description.velocity_limit, names) is None
    bad = feasibility.check_velocity(q, rate, robot.velocity_limits, names)
    assert bad is not None and bad.joint == names[a] and bad.limit == 2.0 and bad.value == pytest.approx(3.0)
    traj = stand_trajectory(robot, frames, rate)
    traj = dataclasses.replace(traj, joint_pos=traj.joint_pos + q)
    qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
    need = feasibility.time_scale_needed(robot, qs, rate, robot.velocity_limits, robot.effort_limits)
    assert need["velocity"] == pytest.approx(1.5)
    velocity, effort = feasibility.robot_limits(robot)
    with pytest.raises(InputError, match=rf"joint {names[a]} moves at 3\.000 rad/s .* over the velocity limit 2\.000"):
        preflight(traj, robot, Limits(velocity=velocity, effort=effort, check_zmp=False))


def test_a_configured_cap_tightens_each_joint_and_never_loosens_one(tmp_path: Path) -> None:
    kid = load_robot("kid")
    robot = kid_with(tmp_path, f"[limits.effort_per_joint]\n{kid.joint_names[0]} = 10.0\n")
    velocity, effort = feasibility.robot_limits(robot, velocity=0.0, effort=20.0)
    assert np.array_equal(velocity, robot.velocity_limits)
    assert effort[0] == 10.0 and np.all(effort[1:] == 20.0)


def test_a_preflight_limit_array_must_be_finite_and_positive() -> None:
    with pytest.raises(InputError, match=r"preflight effort limit .* must be a finite number > 0"):
        Limits(velocity=np.full(3, 5.0), effort=np.array([9.0, 0.0, 9.0]))


@pytest.fixture(scope="module")
def g1() -> Robot:
    return load_robot("g1")


def test_g1_efforts_are_the_mjcf_actuatorfrcrange_of_each_joint_in_both_libraries(g1: Robot) -> None:
    model = mujoco.MjModel.from_xml_path(str(g1.description.mjcf))
    mjcf = np.array([model.jnt_actfrcrange[model.joint(j).id][1] for j in g1.joint_names])
    assert np.array_equal(g1.effort_limits, mjcf)
    assert np.array_equal(g1.effort_limits, np.asarray(g1.model.effortLimit[6:]))
    assert len(set(g1.effort_limits)) > 1  # the joints differ: a scalar would not do


def test_g1_velocities_are_per_joint_and_the_scalar_is_the_lowest(g1: Robot) -> None:
    assert set(g1.description.velocity_per_joint) == set(g1.joint_names)
    assert g1.description.velocity_limit == g1.velocity_limits.min() < g1.velocity_limits.max()
    left, right = g1.joint_group_indices("left_leg"), g1.joint_group_indices("right_leg")
    assert np.array_equal(g1.velocity_limits[list(left)], g1.velocity_limits[list(right)])  # symmetric legs


def test_riley_reports_the_g1_time_scale_against_the_per_joint_limits(g1: Robot) -> None:
    motion = C3dIngester(C3dIngester.Config(plot=False)).read(clip("cmu_135_02_karate_empi.c3d"), StageContext())
    n = round(1.0 * motion.rate)
    motion = dataclasses.replace(motion, markers=motion.markers[:n], valid=motion.valid[:n])
    traj = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1"))
    qs = feasibility.configurations(g1, traj.base_pos, traj.base_quat, traj.joint_pos)
    per_joint = feasibility.time_scale_needed(g1, qs, traj.rate, g1.velocity_limits, g1.effort_limits)
    scalar = feasibility.time_scale_needed(g1, qs, traj.rate, g1.description.velocity_limit,
                                           g1.description.effort_limit)
    assert traj.report["time_scale_needed"] == pytest.approx(per_joint["time_scale"], rel=1e-12)
    assert per_joint["time_scale"] != pytest.approx(scalar["time_scale"], rel=1e-3)
