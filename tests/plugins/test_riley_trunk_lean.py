"""The trunk lean's weights (plugins/riley/trunk_lean.py) on the real HOAP-2 model, and riley with and without it."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from plugins.riley import RileyConfig, robot_option
from plugins.riley.reach import chains
from plugins.riley.trunk_lean import TrunkLean, chest_targets

KPS = ["pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle", "chest"]


def _lean(grounded: list[list[bool]], share: float = 0.5) -> tuple[TrunkLean, Robot]:
    robot = load_robot("hoap2")
    legs = chains(robot, KPS)["pelvis"].support
    return TrunkLean(robot, legs, np.array(grounded, bool), share, pelvis=2), robot


def test_weight_moves_only_where_a_grounded_leg_is_at_a_limit() -> None:
    lean, robot = _lean([[True, False], [False, True], [True, True]], share=0.25)
    legs = chains(robot, KPS)["pelvis"].support
    weights = np.array([20.0, 20.0, 0.05, 0.0])
    stand = np.array(robot.pose_q("stand"), dtype=float)
    assert lean.weights(0, stand, weights) is weights  # nothing at a limit: the pelvis keeps it all
    at_limit = stand.copy()
    joint = legs[0][1]
    at_limit[7 + joint] = robot.lower[joint]  # a left-leg joint at its lower bound
    moved = lean.weights(0, at_limit, weights)  # frame 0: the left sole grounded
    np.testing.assert_allclose(moved, [20.0, 20.0, 0.05 * 0.75, 0.05 * 0.25])
    np.testing.assert_array_equal(weights, [20.0, 20.0, 0.05, 0.0])  # the frame's array is not written
    assert lean.weights(1, at_limit, weights) is weights  # frame 1: only the right sole grounded
    at_upper = stand.copy()
    right = legs[1][0]
    at_upper[7 + right] = robot.upper[right]
    np.testing.assert_allclose(lean.weights(2, at_upper, weights)[2:], [0.025 * 1.5, 0.0125])
    assert lean.report() == {"share": 0.25, "frames": 2}


def test_chest_targets_agree_with_the_pelvis_at_the_stand_pose() -> None:
    robot = load_robot("hoap2")
    stand = np.array(robot.pose_q("stand"), dtype=float)
    pelvis, chest = robot.keypoint_frame("pelvis"), robot.keypoint_frame("chest")
    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # the base turned 90° about z
    pelvis_rot = np.stack([robot.frame_placement(pelvis, stand)[1], turn @ robot.frame_placement(pelvis, stand)[1]])
    out = chest_targets(robot, pelvis, chest, stand, pelvis_rot)
    np.testing.assert_allclose(out[0], robot.frame_placement(chest, stand)[1], atol=1e-12)
    np.testing.assert_allclose(out[1], turn @ robot.frame_placement(chest, stand)[1], atol=1e-12)


def test_share_option_range() -> None:
    assert RileyConfig(trunk_lean_share=0.0).trunk_lean_share == 0.0
    for bad in (-0.1, 1.5, "half"):
        with pytest.raises(ConfigError, match="trunk_lean_share"):
            RileyConfig(trunk_lean_share=bad)


def test_auto_share_comes_from_robot_toml() -> None:
    """"auto" (the default) reads robot.toml [retarget] trunk_lean_share: 0.5 on HOAP-2, 0 (absent) on G1."""
    assert RileyConfig().trunk_lean_share == "auto"
    assert robot_option(load_robot("hoap2"), "trunk_lean_share", "auto") == 0.5
    assert robot_option(load_robot("g1"), "trunk_lean_share", "auto") == 0.0
    assert robot_option(load_robot("hoap2"), "trunk_lean_share", 0.0) == 0.0


def test_hoap2_defaults_lean_in_the_jump_twist_landing_and_share_0_sets_up_no_chest_task() -> None:
    """The jump twist's landing (frames 540-700, time scale 9.1, where the stance hip reaches its flexion limit,
    docs/results/reach_jumptwist_cause_da8429a.md): HOAP-2's default ("auto", robot.toml's 0.5) moves the weight in
    some frames; share 0 gives no ``trunk_lean`` entry (no chest task) and another output."""
    import dataclasses

    from ..conftest import clip
    from .test_riley_retarget import ingest, retarget

    motion = ingest(clip("cmu_85_02_jumptwist.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[540:700], valid=motion.valid[540:700])
    lean = retarget(motion, time_scale=9.1)
    plain = retarget(motion, time_scale=9.1, trunk_lean_share=0.0)
    assert lean.report["trunk_lean"]["share"] == 0.5 and lean.report["trunk_lean"]["frames"] > 0
    assert "trunk_lean" not in plain.report
    assert float(np.abs(lean.joint_pos - plain.joint_pos).max()) > 1e-3
