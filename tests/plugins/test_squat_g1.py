"""The feature-space squat on the Unitree G1 from its robot.toml alone (issue #25).

The first 2 s of the shared squat clip (the subject goes down and comes back once) are retargeted to G1 by riley,
their PCA features selected by the manipulability selector (its default rule) and the squat executor runs in that
feature space (``mode = "feature"``, its defaults) in MuJoCo. The joint groups whose range of motion is compared
with the human's are G1's robot.toml ``[groups]``.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.artifacts import FeatureSpace, RobotTrajectory, Rollout
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.store import Provenance, save_artifact
from plugins.features.extractors import PcaConfig, PcaExtractor
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.trc_ingest import TrcIngester

from ..conftest import clip

SECONDS = 2.0


@pytest.fixture(scope="module")
def demo() -> RobotTrajectory:
    ctx = StageContext(robot_name="g1", show_progress=False)
    motion = TrcIngester(TrcIngester.Config(plot=False)).read(clip("addbiomech_subject4_squats1.trc"), ctx)
    n = round(SECONDS * motion.rate)
    motion = dataclasses.replace(motion, markers=motion.markers[:n], valid=motion.valid[:n])
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, ctx)


@pytest.fixture(scope="module")
def space(demo) -> FeatureSpace:
    ctx = StageContext(robot_name="g1", show_progress=False)
    basis = PcaExtractor(PcaConfig(plot=False)).extract([demo], ctx)
    return ManipulabilitySelector(ManipulabilitySelectorConfig(plot=False)).select(basis, [demo], ctx)


@pytest.fixture(scope="module")
def squat(demo, space, tmp_path_factory) -> Rollout:
    folder = tmp_path_factory.mktemp("g1_squat") / "02_retarget"
    save_artifact(demo, folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
    config = SquatExecutorConfig(plot=False, demonstration=str(folder))
    return SquatExecutor(config).execute(space, StageContext(robot_name="g1", show_progress=False))


def test_the_clip_is_retargeted_to_g1_and_squats(demo):
    g1 = load_robot("g1")
    assert demo.robot == "g1" and tuple(demo.joint_names) == g1.joint_names and demo.n_frames == 200
    legs = list(g1.joint_group_indices("legs"))
    assert np.ptp(demo.joint_pos[:, legs], axis=0).max() > 1.0  # [rad] the human squats within the slice


def test_g1_squats_in_its_feature_space_without_falling(squat, space):
    s = squat.summary_stats
    print(f"\nG1 feature-space squat (M = {s['dims']} of {len(space.joint_names)}): CoM lowered "
          f"{s['com_lowering_pct']:.1f} % of {1000 * s['com_height_standing_m']:.0f} mm, back within "
          f"{s['com_return_error_mm']:.2f} mm, feet moved {s['feet_moved_mm']:.1f} mm, min ZMP margin "
          f"{s['min_zmp_margin_mm']:.1f} mm; range of motion "
          "over the human's: " + ", ".join(f"{g} {s[f'rom_{g}_ratio']:.2f}" for g in ("legs", "waist", "arms")))
    assert squat.robot == "g1" and s["mode"] == "feature" and s["dims"] == space.dims < len(space.joint_names)
    assert s["com_lowering_pct"] >= 25.0 and s["returned_to_start"] and not squat.fell
    assert s["both_feet_in_contact_fraction"] == 1.0 and s["min_zmp_margin_mm"] > 0.0
    assert s["plan_com_error_max_mm"] < 2.0


def test_g1_moves_its_arms_in_the_feature_space_more_than_in_the_minimum_norm_squat(squat):
    """The arm range is measured and bounded; it is not evidence of human-like coordination: the selected space
    lacks two leg directions the sole rows need and reaches them through waist and arm features (models/g1/README.md,
    "Why")."""
    s = squat.summary_stats
    assert {"rom_legs_ratio", "rom_waist_ratio", "rom_arms_ratio"} <= set(s)  # G1's [groups]: legs, waist, arms
    assert 0.5 < s["rom_arms_ratio"] < 2.0  # the same order of motion as the human's arms
    joint = SquatExecutor(SquatExecutorConfig(plot=False, mode="joint", demonstration=s["demonstration"])).execute(
        None, StageContext(robot_name="g1", show_progress=False)).summary_stats
    print(f"\nG1 arms' range over the human's: feature space {s['rom_arms_ratio']:.2f}, minimum norm "
          f"{joint['rom_arms_ratio']:.2f}")
    assert s["rom_arms_ratio"] > joint["rom_arms_ratio"]  # more than the minimum-norm squat's
