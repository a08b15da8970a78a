"""Riley-style retargeting of every human clip in the repository to HOAP-2, checked against the issue's targets."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.plugins import get_registry
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.testing import check_deterministic
from plugins.mujoco_execute._kinematic_replay import replay_kinematic
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip

CLIPS = {
    "basketball": clip("cmu_basketball_dribble_shoot.c3d"),
    "pig_walk": clip("btk_pig_fullbody_walk.c3d"),
    "bvh_walk": clip("cmu_12_01_walk.bvh"),
    "squat": clip("addbiomech_subject4_squats1.trc"),
    "karate": clip("cmu_135_02_karate_empi.c3d"),
    "jumptwist": clip("cmu_85_02_jumptwist.c3d"),
    "breakdance": clip("cmu_85_12_breakdance_sequence.c3d"),
}
# Clips with fast motion (kicks, jumps, floor work) that HOAP-2's 5 rad/s joints cannot follow: the bounds
# hold, and the report says which targets are missed and why.
SHORT_OF_TARGETS = {"karate", "jumptwist", "breakdance"}


def ingest(path: Path):
    registry = get_registry()
    for name in registry.names("ingest"):
        cls = registry.get("ingest", name).cls
        if path.suffix in getattr(cls, "suffixes", ()):
            return cls(cls.Config(plot=False)).read(path, StageContext())
    raise AssertionError(path)


def retarget(motion, **cfg):
    return RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(motion, StageContext())


@pytest.fixture(scope="module")
def results():
    return {name: retarget(ingest(path)) for name, path in CLIPS.items()}


@pytest.mark.parametrize("clip", list(CLIPS))
def test_every_clip_retargets_within_joint_limits(results, clip):
    traj = results[clip]
    robot = load_robot("hoap2")
    assert traj.report["joint_limit_violations"] == 0
    assert np.all(traj.joint_pos >= robot.lower - 1e-9) and np.all(traj.joint_pos <= robot.upper + 1e-9)
    assert traj.report["joint_velocity_peak_rad_s"] <= robot.description.velocity_limit + 1e-6
    assert traj.report["foot_skate_mean_mm"] <= 5.0
    report_targets = traj.report["targets"]
    assert set(report_targets) == {"keypoint_rms_m", "reachable_keypoint_rms_m", "foot_skate_mean_mm",
                                   "penetration_max_mm", "joint_limit_violations"}
    if clip not in SHORT_OF_TARGETS:
        assert all(t["met"] for k, t in report_targets.items() if "keypoint_rms" not in k), report_targets


@pytest.mark.parametrize("clip", ["pig_walk", "bvh_walk", "basketball", "squat"])
def test_keypoint_rms_on_hoap2(results, clip):
    assert results[clip].report["keypoint_rms_m"] <= 0.015
    assert results[clip].report["worst_keypoint"] in results[clip].report["keypoint_rms_by_name_m"]


def test_ratios_are_reported_and_plausible(results):
    report = results["pig_walk"].report
    assert 0.15 < report["root_ratio"] < 0.35
    assert 0.15 < report["segment_ratios"]["left_hip->left_knee"] < 0.35
    assert report["marker_set"] == "plugin_gait"


@pytest.mark.parametrize("clip", ["pig_walk", "bvh_walk", "squat"])
def test_kinematic_replay_in_mujoco_keeps_the_feet_on_the_ground(results, clip):
    rollout = replay_kinematic(results[clip], load_robot("hoap2"))
    stats = rollout.summary_stats
    assert stats["feet_on_ground_fraction"] >= 0.98
    assert stats["penetration_max_mm"] <= 2.0
    stance = np.array(results[clip].report["stance_fraction"])
    assert np.all(rollout.contacts.mean(axis=0) >= stance - 0.05)


def test_reports_say_which_targets_a_clip_misses_and_why(results):
    karate = results["karate"].report
    assert karate["targets"]["penetration_max_mm"]["met"] is True  # hard sole corners (#19): no sinking
    assert any("velocity bound" in note for note in karate["notes"])
    assert results["pig_walk"].report["notes"] == []


def test_bvh_reference_frame_is_dropped_and_reported(results):
    assert results["bvh_walk"].report["dropped_leading_frames"] == 1


def test_deterministic():
    motion = ingest(CLIPS["basketball"])
    short = dataclasses.replace(motion, markers=motion.markers[:120], valid=motion.valid[:120])
    check_deterministic(lambda: retarget(short))


def test_missing_markers_name_them_and_the_file_to_edit():
    motion = ingest(CLIPS["basketball"])
    keep = [k for k, lab in enumerate(motion.labels) if lab not in ("LKNE", "RANK")]
    cut = dataclasses.replace(motion, markers=motion.markers[:, keep], valid=motion.valid[:, keep],
                              labels=tuple(motion.labels[k] for k in keep))
    with pytest.raises(DataError, match=r"markers \['LKNE', 'RANK'\] of marker set 'cmu41' are missing; "
                                        r"edit .*markersets/cmu41.toml"):
        retarget(cut, marker_set="cmu41")
    with pytest.raises(DataError, match=r"no marker set matches its labels; closest is 'cmu41', which misses"):
        retarget(cut)
    with pytest.raises(DataError, match=r"unknown marker set 'vicon99'; available: addbiomech, bvh_cmu, cmu41"):
        retarget(motion, marker_set="vicon99")
