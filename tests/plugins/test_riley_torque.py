"""Riley's torque relief (plugins/riley/torque.py, issue #19): a pose too heavy to hold still is solved again with the
static-torque task, so a clip that needed an infinite time scale gets a finite one that the hardware preflight
accepts; a clip with no such pose is retargeted exactly as without it. Real clips from the repository."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from pipeline.artifacts import Motion, RobotTrajectory
from pipeline.bridge.preflight import Limits, preflight
from pipeline.errors import InputError
from pipeline.robot import feasibility, load_robot
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.torque import SLACK

from ..conftest import clip
from .test_riley_retarget import ingest

G1 = load_robot("g1")
HOAP2 = load_robot("hoap2")
Pair = tuple[RobotTrajectory, RobotTrajectory]


def _walk(frames: int) -> Motion:
    motion = ingest(clip("cmu_12_01_walk.bvh"))
    return dataclasses.replace(motion, markers=motion.markers[:frames], valid=motion.valid[:frames])


def _retarget(motion: Motion, robot: str, **cfg: Any) -> RobotTrajectory:
    ctx = StageContext(robot_name=robot, show_progress=False)
    return RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(motion, ctx)


def _static(robot: Robot, traj: RobotTrajectory) -> np.ndarray:
    qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
    return np.asarray(feasibility.torques(robot, qs, traj.rate)[1])


@pytest.fixture(scope="module")
def g1_walk() -> Pair:
    """The walk BVH's first 130 frames on G1, without and with the relief: two single-support stretches whose
    stance ankle pitch, held still, needs more than its 50 N·m."""
    motion = _walk(130)
    return _retarget(motion, "g1", torque_relief="off"), _retarget(motion, "g1", torque_relief="on")


def test_a_pose_too_heavy_to_hold_still_is_relieved_to_the_margin(g1_walk: Pair) -> None:
    plain, relieved = g1_walk
    assert plain.report["time_scale_needed"] == float("inf")
    assert (np.abs(_static(G1, plain)) > G1.effort_limits).any()
    assert "torque_relief" not in plain.report
    still = np.abs(_static(G1, relieved))
    assert (still <= feasibility.planning_torque(G1.effort_limits) + SLACK * G1.effort_limits).all()
    relief = relieved.report["torque_relief"]
    assert relief["frames"] > 0 and relief["still_over_frames"] == 0
    assert 1.0 < relieved.report["time_scale_needed"] < float("inf")
    assert relieved.report["joint_limit_violations"] == 0
    assert relieved.report["penetration_max_mm"] <= plain.report["penetration_max_mm"] + 1e-6


def test_the_relieved_output_passes_the_preflight_at_the_time_scale_it_reports(g1_walk: Pair) -> None:
    _, relieved = g1_walk
    need = relieved.report["time_scale_needed"]
    limits = Limits(velocity=G1.velocity_limits, effort=G1.effort_limits, check_zmp=False)
    checked = preflight(dataclasses.replace(relieved, rate=relieved.rate / (need * 1.001)), G1, limits)
    assert checked.max_torque <= G1.effort_limits.max()
    with pytest.raises(InputError, match="torque"):
        preflight(dataclasses.replace(relieved, rate=relieved.rate / (need * 0.9)), G1, limits)


def test_a_clip_with_no_pose_over_is_retargeted_as_without_the_relief() -> None:
    motion = _walk(120)
    plain, relieved = _retarget(motion, "hoap2", torque_relief="off"), _retarget(motion, "hoap2", torque_relief="on")
    assert relieved.report["torque_relief"]["frames"] == 0
    assert np.array_equal(plain.joint_pos, relieved.joint_pos) and np.array_equal(plain.base_pos, relieved.base_pos)
    assert plain.report["time_scale_needed"] == relieved.report["time_scale_needed"]


def test_breakdance_floor_work_becomes_feasible_at_the_time_scale_it_reports() -> None:
    """The stretch of tests/plugins/test_riley_quality.py's too-heavy-to-hold test (infinite without the relief):
    relieved, time_scale = 0 finds a time scale whose output passes the hardware preflight, and is refused at the
    clip's own speed."""
    motion = ingest(clip("cmu_85_12_breakdance_sequence.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[2940:3090], valid=motion.valid[2940:3090])
    found = _retarget(motion, "hoap2", time_scale=0.0)
    report = found.report
    assert report["feasible"] is True and report["time_scale_needed"] <= report["time_scale"]
    assert report["torque_relief"]["frames"] > 0 and report["torque_relief"]["still_over_frames"] == 0
    limits = Limits(velocity=HOAP2.velocity_limits, effort=HOAP2.effort_limits, check_zmp=False)
    preflight(found, HOAP2, limits)
    assert (np.abs(_static(HOAP2, found)) <= HOAP2.effort_limits).all()
    assert report["penetration_max_mm"] <= 2.0 and report["joint_limit_violations"] == 0
    with pytest.raises(InputError):
        preflight(dataclasses.replace(found, rate=motion.rate), HOAP2, limits)


def test_the_relief_is_on_in_a_search_and_off_at_a_given_time_scale() -> None:
    """torque_relief = "search" (the default): a retarget at a given time scale is the plain one (no report entry,
    the note says how to turn it on), a time_scale = 0 search relieves; a bad value is one ConfigError."""
    from pipeline.errors import ConfigError

    motion = _walk(130)
    plain, searched = _retarget(motion, "g1"), _retarget(motion, "g1", time_scale=0.0)
    assert "torque_relief" not in plain.report and plain.report["time_scale_needed"] == float("inf")
    assert any('torque_relief = "on"' in n for n in plain.report["notes"])
    assert searched.report["torque_relief"]["frames"] > 0
    assert searched.report["time_scale_search"][0]["time_scale_needed"] < float("inf")
    with pytest.raises(ConfigError, match='torque_relief = "yes": must be one of search, on, off'):
        RileyConfig(torque_relief="yes")


def test_under_the_exact_step_the_reliefs_re_solve_widens_the_velocity_box_before_dropping_it() -> None:
    """The breakdance stretch above under ``active_set = "exact"`` with the relief on at the clip's own speed: the
    poses the bounded relief leaves over are solved again in the velocity box widened 2, 4, 8 times (the exact step's
    order) before none; each is counted, and an arm (which moves no held sole, so no step widens its box) never runs
    faster than the widest box. Without the box the re-solve moved an arm at 58 rad/s here (411 on the whole clip)."""
    from pipeline.robot.ik.compiled_active_set import WIDEN

    motion = ingest(clip("cmu_85_12_breakdance_sequence.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[2940:3090], valid=motion.valid[2940:3090])
    traj = _retarget(motion, "hoap2", active_set="exact", torque_relief="on")
    relief = traj.report["torque_relief"]
    widened = relief["widened"]
    assert set(widened) == {*(f"{f:g}" for f in WIDEN), "inf"}
    cured = sum(widened.values()) + relief["pins_weighted"]
    assert cured + relief["still_over_frames"] == relief["over_velocity_frames"] > 0
    assert widened["inf"] == 0
    arms = [HOAP2.joint_names.index(j) for j in HOAP2.description.groups["arms"]]
    speed = np.abs(np.diff(traj.joint_pos[:, arms], axis=0)) * traj.rate
    vmax = feasibility.planning_velocity(HOAP2.description.velocity_limit)
    assert speed.max() <= WIDEN[-1] * vmax * (1 + 1e-9)
    assert traj.report["joint_limit_violations"] == 0 and traj.report["penetration_max_mm"] <= 2.0
    passes = _retarget(motion, "hoap2", active_set="passes", torque_relief="on").report["torque_relief"]
    assert "widened" not in passes  # the passes' re-solve drops the box as before
