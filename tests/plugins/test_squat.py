"""The squat executor on HOAP-2 in MuJoCo: feature-space squat (Fig. 5.4) against the minimum-norm one (Fig. 5.3)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from pipeline.artifacts import Policy
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.store import Provenance, save_artifact
from pipeline.testing import check_artifact_roundtrip, check_deterministic, check_plugin_class
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.squat._compare import com_height_above_soles, depth_profile, pattern_correlation

from .test_select_manipulability import DISSERTATION_M, retargeted_squat, select


@pytest.fixture(scope="module")
def space():
    # the threshold rule's W_M (M = 17) as the dissertation runs it, without the completion (which would add the
    # 4 leg directions it lacks: M = 21, the minimum-norm squat); the default rule takes all 21 features
    return select(rule="threshold", complete=False)


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("squat") / "02_retarget"
    save_artifact(retargeted_squat(), folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
    return folder


def squat(item, demo: Path | None = None, extras: Path | None = None, **cfg):
    config = SquatExecutorConfig(**{"plot": False, "demonstration": str(demo or ""), **cfg})
    return SquatExecutor(config).execute(item, StageContext(extras_dir=extras))


@pytest.fixture(scope="module")
def feature(space, demo_folder, tmp_path_factory):
    return squat(space, demo_folder, extras=tmp_path_factory.mktemp("extras"), plot=True, xi_gain=5.0)  # the pull


@pytest.fixture(scope="module")
def joint(space, demo_folder):
    return squat(space, demo_folder, mode="joint")


def test_squat_executor_conforms():
    check_plugin_class(SquatExecutor)
    assert SquatExecutor.accepts == ("feature_space",)


@pytest.mark.parametrize("which", ["feature", "joint"])
def test_the_squat_goes_down_and_up_balanced_with_the_feet_still(request, which):
    rollout = request.getfixturevalue(which)
    s = rollout.summary_stats
    print(f"\n{which} squat (M = {s['dims']}): CoM lowered {s['com_lowering_m'] * 1000:.1f} mm = "
          f"{s['com_lowering_pct']:.1f} % of {s['com_height_standing_m'] * 1000:.1f} mm, back within "
          f"{s['com_return_error_mm']:.2f} mm, feet moved {s['feet_moved_mm']:.3f} mm, min ZMP margin "
          f"{s['min_zmp_margin_mm']:.1f} mm, fell {s['fell']}")
    assert s["com_lowering_pct"] >= 25.0 and s["returned_to_start"] and s["com_return_error_mm"] < 5.0
    assert not rollout.fell and not s["fell"] and rollout.time[-1] == pytest.approx(5.5)
    assert s["feet_moved_mm"] < 2.0 and np.all(rollout.contacts)
    assert np.all(np.isfinite(rollout.support_margin)) and np.all(rollout.support_margin > 0)
    assert s["min_zmp_margin_mm"] == pytest.approx(1000 * rollout.support_margin.min())
    assert s["plan_com_error_max_mm"] < 1.0 and s["plan_sole_angle_error_max_rad"] < 1e-3


def test_the_null_space_pull_brings_the_feature_space_squat_closer_to_the_demonstration(feature, joint, space,
                                                                                       demo_folder):
    f, j = feature.summary_stats, joint.summary_stats
    pure = squat(space, demo_folder).summary_stats  # the default: feature space, no null-space term (xi = 0)
    print(f"\ncorrelation with the demonstration's joint pattern: feature space (M = {space.dims}, dissertation "
          f"{DISSERTATION_M}) {f['demonstration_correlation']:.3f} (upper body "
          f"{f['demonstration_correlation_upper_body']:.3f}), without the null-space term "
          f"{pure['demonstration_correlation']:.3f} ({pure['demonstration_correlation_upper_body']:.3f}), "
          f"minimum norm {j['demonstration_correlation']:.3f} ({j['demonstration_correlation_upper_body']:.3f})")
    # measured on the demonstration as retargeted since riley's touchdown blend and bound release (d4864eb; threshold
    # rule M = 17): 0.936 (upper body 0.915) with the pull (xi_gain 5 towards the demonstration's posture at
    # the same depth; towards its mean posture, xi_target = "mean": 0.872, 0.772), 0.714 (0.351) without it, minimum
    # norm 0.686 (0.294); from the marker sets' format 2 (e3c06b9) to d4864eb 0.724 (0.244), 0.654 (-0.104), 0.702
    # (0.326); before #19: M = 16, 0.814 vs 0.698. Which of "without the pull" and "minimum norm" is the likelier has
    # flipped with the retarget (by 0.03-0.05 either way), so the test asserts what held on every retarget: the pull
    # makes the difference, the feature space alone is within 0.1 of the minimum norm.
    # Per joint group: tests/plugins/test_squat_groups.py
    assert f["demonstration_correlation"] > pure["demonstration_correlation"]
    assert f["demonstration_correlation_upper_body"] > pure["demonstration_correlation_upper_body"] + 0.2
    assert abs(pure["demonstration_correlation"] - j["demonstration_correlation"]) < 0.1
    assert f["demonstration_correlation"] > j["demonstration_correlation"] + 0.1
    assert f["first_feature_correlation"] > j["first_feature_correlation"]
    assert f["mode"] == "feature" and f["dims"] == space.dims and j["mode"] == "joint" and j["dims"] == 21
    # the feature-space squat bends the elbows as the human does (Fig. 5.4), the minimum-norm one not (Fig. 5.3);
    # measured: feature (1.82, 0.62) rad with the pull ((0.02, 0.31) towards the mean posture, since the marker
    # sets' format 2, e3c06b9), unevenly (the human bends both by ~1.7 rad), minimum norm < 0.1 rad
    elbows = [feature.joint_names.index(n) for n in ("l_elbow", "r_elbow")]
    feature_swing, joint_swing = (np.ptp(r.joint_pos[:, elbows], axis=0) for r in (feature, joint))
    print(f"elbow swing [rad]: feature space {feature_swing.round(3)}, minimum norm {joint_swing.round(3)}")
    assert feature_swing.max() > 0.25 and feature_swing.sum() > 5 * joint_swing.sum() and np.all(joint_swing < 0.1)


def test_the_correlation_is_pearsons_r_of_the_depth_profiles(feature):
    robot = load_robot("hoap2")
    qs = np.array([robot.q(p, o, j) for p, o, j in zip(feature.base_pos, feature.base_quat, feature.joint_pos,
                                                         strict=True)])
    table = depth_profile(feature.joint_pos, com_height_above_soles(robot, qs))
    assert table.shape == (10, 21) and np.all(table[0] == 0)
    assert pattern_correlation(table, table) == pytest.approx(1.0)
    assert pattern_correlation(table, -table) == pytest.approx(-1.0)


def test_plot_and_round_trip(feature, tmp_path):
    check_artifact_roundtrip(feature, tmp_path / "rollout")


def test_plot_is_written(space, tmp_path):
    squat(space, extras=tmp_path, plot=True, duration=1.0, depth=0.1, hold_start=0.1, hold_end=0.1)
    assert (tmp_path / "squat.png").stat().st_size > 10_000


def test_without_a_demonstration_the_correlation_is_absent(space):
    s = squat(space, duration=1.0, depth=0.1, hold_start=0.1, hold_end=0.1).summary_stats
    assert s["demonstration_correlation"] is None and 0.0 <= s["first_feature_correlation"] <= 1.0


def test_the_squat_is_deterministic(space):
    check_deterministic(lambda: squat(space, duration=1.0, depth=0.1, hold_start=0.1, hold_end=0.1))


def test_joint_mode_runs_without_a_feature_space():
    rollout = squat(None, mode="joint", duration=1.0, depth=0.1, hold_start=0.1, hold_end=0.1)
    assert rollout.summary_stats["mode"] == "joint" and not rollout.fell


def test_bad_inputs(space, tmp_path):
    with pytest.raises(InputError, match=r"the squat in feature space needs a FeatureSpace .* set mode = \"joint\""):
        squat(None)
    policy = Policy(task="punch", algorithm="pg", robot="hoap2", theta=np.zeros(2), learning_curve=np.zeros(1), seed=0)
    with pytest.raises(InputError, match="the squat executor runs a FeatureSpace, got a Policy"):
        squat(policy)
    with pytest.raises(InputError, match="selected for task 'reach'; the squat executor needs one selected for task"):
        squat(dataclasses.replace(space, task="reach"))
    with pytest.raises(InputError, match=r"is not an artifact folder \(no meta.json\); give the retarget stage's"):
        squat(space, tmp_path / "missing")
    with pytest.raises(InputError, match=r"squat needs 0 < depth < 0.6"):
        squat(space, depth=0.8)
    with pytest.raises(InputError, match=r"limit_gain = 300(\.0)?: use limit_gain < control_rate \(200 Hz\)"):
        squat(space, limit_gain=300.0)


def test_the_squat_rollout_s_com_and_zmp_agree_with_an_independent_computation(feature):
    """Issue #7: CoM from Pinocchio on the logged states; contact ZMP against the cart-table ZMP of the CoM (which
    ignores the angular momentum of the bending torso: measured 4.2 mm at the 95th percentile)."""
    from pipeline.robot import load_robot
    from pipeline.testing import rollout_com_zmp_disagreement

    com_err, zmp_p95 = rollout_com_zmp_disagreement(load_robot("hoap2"), feature, keep=feature.time > 0.3)
    print(f"\nsquat rollout: CoM {com_err:.1e} m, contact vs cart-table ZMP p95 {zmp_p95 * 1000:.2f} mm")
    assert com_err < 1e-9
    assert zmp_p95 < 0.006
