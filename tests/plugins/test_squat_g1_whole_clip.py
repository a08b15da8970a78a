"""The feature-space squat on G1 from the whole shared squat clip (what ``synergy demo --robot g1`` selects).

The whole clip's feature space (M = 21 of 29) misses two leg directions the squat's sole rows need; undamped, the
plan reached them through waist and arm features at up to 351 rad/s with 12 joints at their limits and the robot
fell at 2.3 s. The plan now damps every step to robot.toml [limits] velocity, and the robot stays up.
"""

from __future__ import annotations

import pytest

from pipeline.artifacts import Rollout
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.features.extractors import PcaConfig, PcaExtractor
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.trc_ingest import TrcIngester

from ..conftest import clip


@pytest.fixture(scope="module")
def squat() -> Rollout:
    ctx = StageContext(robot_name="g1", show_progress=False)
    motion = TrcIngester(TrcIngester.Config(plot=False)).read(clip("addbiomech_subject4_squats1.trc"), ctx)
    demo = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, ctx)
    basis = PcaExtractor(PcaConfig(plot=False)).extract([demo], ctx)
    space = ManipulabilitySelector(ManipulabilitySelectorConfig(plot=False)).select(basis, [demo], ctx)
    return SquatExecutor(SquatExecutorConfig(plot=False)).execute(space, ctx)


def test_g1_squats_in_the_whole_clips_feature_space_without_falling(squat: Rollout) -> None:
    s = squat.summary_stats
    print(f"\nG1 whole-clip feature squat (M = {s['dims']}): fell {squat.fell}, CoM lowered "
          f"{s['com_lowering_pct']:.1f} %, plan CoM error {s['plan_com_error_max_mm']:.1f} mm, "
          f"{s['plan_joints_at_limit_max']} joints at limits, peak rate {s['plan_joint_rate_max_rad_s']:.1f} rad/s, "
          f"feet moved {s['feet_moved_mm']:.1f} mm, min ZMP margin {s['min_zmp_margin_mm']:.2f} mm")
    assert s["mode"] == "feature" and s["dims"] < len(load_robot("g1").joint_names)
    assert s["plan_joint_rate_max_rad_s"] <= load_robot("g1").description.velocity_limit * (1 + 1e-9)
    assert not squat.fell and s["com_lowering_pct"] >= 25.0 and s["com_return_error_mm"] < 5.0
