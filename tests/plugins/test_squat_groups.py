"""The claim of dissertation sec. 5.4 measured per joint group (issue #22 part 4 at xi = 0; issue #25 the pull).

"The squatting motion [minimum norm] was achieved without using the arms ... the motion operated in the feature
space does use arms and other joints as in the human's demonstration." Each squat is the executor's full default
squat in MuJoCo; the range of motion of each group (legs, waist, arms) is compared with the retargeted shared
squat's. Measured (printed by the tests; docs/feature-selection.md): the minimum-norm squat moves the arms through
under a tenth of the human's range; the feature-space squat at the dissertation's M = 18 (and at the threshold
rule's M) moves them through several times as much (0.29 and 0.56 of the human's range, 3.6x and 7x the minimum
norm's) -- and its joint pattern is about as like the human's as the minimum norm's: the whole-body likeness is within
0.1 of it (0.725 and 0.714 vs 0.686 on today's retarget; 0.611 and 0.546 vs 0.697 before riley's d4864eb: the order
flips with the retarget, the closeness does not). At the default selection (all 21 features) the feature-space squat
at xi = 0 (the default) is the minimum-norm one. The arms are in the squat task's null space, so the executor's pull
(an option: ``xi_gain = 5``, ``xi_target = "auto"``: towards the demonstration's posture at the same depth, given
a demonstration) is what moves them as the human's: measured 0.69 of the human's arm range (legs 1.10, upper-body
likeness 0.98), the human's own arm motion that follows its depth being 0.69 of its range.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.store import Provenance, save_artifact
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.squat._groups import group_ranges, joint_groups, joint_ranges

from .test_select_manipulability import DISSERTATION_M, retargeted_squat, select

GROUPS = ("legs", "waist", "arms")


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("squat_groups") / "02_retarget"
    save_artifact(retargeted_squat(), folder, Provenance(stage="retarget", plugin="riley", plugin_version="0.1.0"))
    return folder


def squat_stats(space, demo: Path, **cfg):
    rollout = SquatExecutor(SquatExecutorConfig(plot=False, demonstration=str(demo), **cfg)).execute(
        space, StageContext())
    return rollout, rollout.summary_stats


@pytest.fixture(scope="module")
def runs(demo_folder):
    """{name: (rollout, stats)}: minimum norm, the feature space of each rule at xi = 0 (the executor's default), and
    the default selection with the pull towards the demonstration's posture (``xi_gain = 5``)."""
    spaces = {"default": select(), "dissertation": select(rule="fixed", fixed_dims=DISSERTATION_M, complete=False),
              "threshold": select(rule="threshold", complete=False)}  # the rules' W_M, as the dissertation runs them
    out = {"minimum_norm": squat_stats(spaces["default"], demo_folder, mode="joint")}
    out |= {name: squat_stats(space, demo_folder) for name, space in spaces.items()}
    out["pull"] = squat_stats(spaces["default"], demo_folder, xi_gain=5.0)
    for name, (_, s) in out.items():
        print(f"\n{name} (M = {s['dims']}): " + ", ".join(f"{g} {s[f'rom_{g}_ratio']:.3f}" for g in GROUPS)
              + f" of the human's range; likeness {s['demonstration_correlation']:.3f} (upper body "
                f"{s['demonstration_correlation_upper_body']:.3f})")
    return out


@pytest.mark.parametrize(("name", "sizes"), [("hoap2", [12, 1, 8]), ("kid", [12, 2, 6])])
def test_the_groups_are_robot_toml_s(name, sizes):
    robot = load_robot(name)
    groups = joint_groups(robot)
    names = {g: [robot.joint_names[j] for j in idx] for g, idx in groups.items()}
    assert [len(names[g]) for g in GROUPS] == sizes and list(names) == list(GROUPS)  # no hands, no "other"
    for g in GROUPS:
        assert tuple(names[g]) == robot.joint_group(g)


def test_group_ranges_sum_the_percentile_ranges():
    t = np.linspace(0, 1, 101)[:, None]
    robot, demo = np.hstack([t, 2 * t, 0 * t]), np.hstack([2 * t, 2 * t, 0 * t])
    assert joint_ranges(robot) == pytest.approx([0.98, 1.96, 0.0])
    out = group_ranges(robot, demo, {"a": [0, 1], "still": [2]})
    assert out["rom_a_rad"] == pytest.approx(2.94) and out["rom_a_demo_rad"] == pytest.approx(3.92)
    assert out["rom_a_ratio"] == pytest.approx(0.75) and out["rom_still_ratio"] is None


def test_the_minimum_norm_squat_keeps_the_arms_still_and_the_feature_space_squat_moves_them(runs):
    _, mn = runs["minimum_norm"]
    assert mn["rom_arms_ratio"] < 0.15 and mn["rom_legs_ratio"] > 0.8  # legs as the human's, arms near still
    for name in ("dissertation", "threshold"):
        _, fs = runs[name]
        assert fs["dims"] < 21 and fs["null_space"] == "none (xi = 0)"
        assert fs["rom_arms_ratio"] > 0.25 and fs["rom_arms_ratio"] > 3 * mn["rom_arms_ratio"]
        assert fs["rom_legs_ratio"] > 0.8 and not fs["fell"]


def test_but_the_pattern_is_about_as_like_the_humans_as_the_minimum_norms(runs):
    """The arms move, yet the whole-body joint pattern is no likelier to the human's than the minimum norm's by more
    than 0.1 (the pull of xi_gain, not the feature space, makes a large difference: tests/plugins/test_squat.py)."""
    _, mn = runs["minimum_norm"]
    for name in ("dissertation", "threshold"):
        _, fs = runs[name]
        assert abs(fs["demonstration_correlation"] - mn["demonstration_correlation"]) < 0.1


def test_with_every_feature_the_feature_space_squat_is_the_minimum_norm_squat(runs):
    (default, ds), (joint, _) = runs["default"], runs["minimum_norm"]
    assert ds["dims"] == 21 and ds["mode"] == "feature"
    assert np.allclose(default.joint_pos, joint.joint_pos, atol=1e-6)  # W (J W)+ = J+ for orthonormal square W
    assert ds["rom_arms_ratio"] == pytest.approx(runs["minimum_norm"][1]["rom_arms_ratio"], abs=1e-6)


def test_the_pull_moves_the_arms_as_the_human_does(runs):
    """The squat with the pull (all 21 features, ``xi_gain = 5`` towards the demonstration's posture at the same
    depth) moves the arms through about as much of the human's range as the human's own depth-following arm motion
    (0.69 of it), its legs as the human's, and its joint pattern is the human's far more than at xi = 0."""
    (rollout, s), (_, mn), (_, pure) = runs["pull"], runs["minimum_norm"], runs["default"]
    assert s["null_space"].startswith("xi = 5.0 * (W+ (q_demo(phase) - offset) - y)") and s["dims"] == 21
    assert s["rom_arms_ratio"] > 0.5 and s["rom_arms_ratio"] > 5 * mn["rom_arms_ratio"]  # measured 0.69 and 0.08
    assert s["rom_legs_ratio"] > 0.8 and s["rom_waist_ratio"] < 1.5  # measured 1.10 and 0.87
    assert s["demonstration_correlation_upper_body"] > pure["demonstration_correlation_upper_body"] + 0.3
    assert s["demonstration_correlation"] > 0.9  # measured 0.964 (xi = 0: 0.686)
    assert s["com_lowering_pct"] >= 25.0 and not rollout.fell and s["feet_moved_mm"] < 2.0
    assert s["posture_return_rms_rad"] < 0.01  # the pull brings the posture back (xi = 0: 0.23 rad of drift)


def test_the_mean_posture_pull_is_an_option(demo_folder):
    space = select(rule="fixed", fixed_dims=DISSERTATION_M, complete=False)
    _, s = squat_stats(space, demo_folder, xi_target="mean", xi_gain=5.0, duration=1.0, depth=0.1, hold_start=0.1,
                       hold_end=0.1)
    assert s["null_space"].startswith("xi = 5.0 * ((1 - phase) * y_start - y)")
    cfg = SquatExecutorConfig()
    assert cfg.xi_gain == "auto" and cfg.xi_target == "auto" and all(f"rom_{g}_ratio" in s for g in GROUPS)


def test_without_a_demonstration_there_is_no_pull_and_asking_for_it_says_so():
    space = select()
    s = SquatExecutor(SquatExecutorConfig(plot=False, xi_gain=5.0, duration=1.0, depth=0.1, hold_start=0.1,
                                          hold_end=0.1)).execute(space, StageContext()).summary_stats
    assert s["null_space"] == "none (xi = 0)"
    with pytest.raises(ConfigError, match=r"xi_target = .?demonstration.?: the pull towards the demonstration's "
                                         r"posture needs demonstration = "):
        SquatExecutorConfig(xi_target="demonstration")
