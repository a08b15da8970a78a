"""The run summary's figures (pipeline.summary_figures): the right keys per artifact kind, JSON-ready values
(NumPy scalars become Python numbers), and the one line the CLI prints under a stage."""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from pipeline.artifacts import FeatureBasis, FeatureSpace, Motion, Policy, RobotTrajectory, Rollout
from pipeline.summary_figures import ROLLOUT_KEYS, figures, figures_line
from plugins.select_manipulability._completion import Completion, completion_text

from .conftest import sample_artifacts


def sample(kind: type) -> object:
    return next(a for a in sample_artifacts() if isinstance(a, kind))


def test_every_kind_gives_json_ready_figures_and_a_line_or_nothing() -> None:
    for artifact in sample_artifacts():
        figs = figures(artifact)
        json.dumps(figs, allow_nan=False)  # plain numbers, strings, lists
        line = figures_line(artifact.KIND, figs)
        assert "\n" not in line


def test_motion_figures() -> None:
    motion = sample(Motion)
    assert isinstance(motion, Motion)
    figs = figures(motion)
    assert (figs["points"], figs["frames"], figs["rate_hz"]) == (3, 5, 120.0)
    assert figs["duration_s"] > 0


def retarget_report() -> dict[str, object]:
    return {"keypoint_rms_m": np.float64(0.0123), "worst_keypoint": "r_hand", "joint_limit_violations": np.int64(2),
            "foot_skate_mean_mm": np.float32(0.5), "penetration_max_mm": 1.25,
            "targets": {"rms": {"met": True}, "skate": {"met": False}, "limits": {"met": False}}}


def test_retarget_figures_convert_numpy_scalars_and_list_missed_targets() -> None:
    traj = dataclasses.replace(sample(RobotTrajectory), report=retarget_report())  # type: ignore[type-var]
    figs = figures(traj)
    assert figs["keypoint_rms_m"] == 0.0123 and type(figs["keypoint_rms_m"]) is float
    assert figs["joint_limit_violations"] == 2 and type(figs["joint_limit_violations"]) is int
    assert figs["targets_missed"] == ["skate", "limits"]
    assert figures_line("robot_trajectory", figs) == (
        "keypoint RMS 1.23 cm (worst r_hand), limit violations 2, skate 0.50 mm/frame, penetration 1.25 mm; "
        "targets missed: skate, limits")


def test_a_retarget_meeting_every_target_says_so() -> None:
    report = retarget_report()
    report["targets"] = {"rms": {"met": True}}
    figs = figures(dataclasses.replace(sample(RobotTrajectory), report=report))  # type: ignore[type-var]
    assert figs["targets_missed"] == [] and figures_line("robot_trajectory", figs).endswith("; all targets met")


def test_a_trajectory_without_a_fit_report_gives_frames_and_rate() -> None:
    assert figures(sample(RobotTrajectory)) == {"frames": 5, "rate_hz": 100.0}
    assert figures_line("robot_trajectory", {"frames": 5, "rate_hz": 100.0}) == ""


def test_rollout_figures_keep_the_listed_keys_in_order() -> None:
    stats = {"jumped": False, "fell": np.bool_(True), "duration_s": np.float64(2.5), "unlisted": 7,
             "mode": "replay", "ball_momentum_kg_m_s": 0.123456}
    rollout = dataclasses.replace(sample(Rollout), summary_stats=stats)  # type: ignore[type-var]
    figs = figures(rollout)
    assert list(figs) == [k for k in ROLLOUT_KEYS if k in stats]
    assert figs["fell"] is True and "unlisted" not in figs
    assert figures_line("rollout", figs) == ("mode replay, fell True, duration_s 2.5, ball_momentum_kg_m_s 0.1235, "
                                             "jumped False")


def test_policy_figures_with_the_ball_momentum_and_the_kept_evaluation() -> None:
    base = sample(Policy)
    assert figures_line("policy", figures(base)) == "punch by actor_critic: 3 episodes, seed 3"
    policy = dataclasses.replace(base, config={"learned_momentum": np.float64(0.046),  # type: ignore[type-var]
                                               "baseline_momentum": 0.02, "kept_evaluation_at_episode": 1200})
    figs = figures(policy)
    assert figs["ball_momentum_kg_m_s"] == 0.046 and figs["kept_evaluation_at_episode"] == 1200
    assert figures_line("policy", figs) == (
        "punch by actor_critic: 3 episodes, seed 3; ball momentum 0.0460 kg·m/s vs 0.0200 with the CoM held still "
        "(×2.30); the mean policy evaluated after episode 1200 (the best)")


def test_feature_figures() -> None:
    space = figures(sample(FeatureSpace))
    assert figures_line("feature_space", space) == "chosen M = 2 of 3 (pca, task squat)"
    basis = figures(sample(FeatureBasis))
    assert basis["features"] == 2 and figures_line("feature_basis", basis) == (
        f"pca: 2 features, recon error at M=1: {basis['recon_error_at_1_rad']:.4f} rad")


def _completed(space: FeatureSpace, m: int, k: int) -> FeatureSpace:
    """``space`` whose rule ends with the completion clause select_manipulability writes, W_M's m plus k added."""
    n, d = len(space.joint_names), len(space.task_labels)
    directions = np.eye(n)[:, m:m + k]
    reach = np.linspace(0.2, 1.0, n - m + 1)[:, None] * np.ones((1, d))
    completion = Completion(directions=directions, candidates=np.eye(n)[:, m:], weights=np.ones(n - m),
                            held_reach=reach)
    text = completion_text(completion, space.task_labels, space.joint_names, m, 0.05)
    return dataclasses.replace(space, rule=f"plateau rule: chosen M = {m}{text}")


def test_a_completed_space_says_how_many_task_directions_it_added() -> None:
    space = sample(FeatureSpace)
    assert isinstance(space, FeatureSpace) and space.dims == 2
    completed = _completed(space, 1, 1)
    assert completed.rule.endswith("M = 1 + 1 = 2")  # the plugin's own wording
    figs = figures(completed)
    assert figs["chosen_dims"] == 2 and figs["rule_dims"] == 1 and figs["task_directions_added"] == 1
    assert figures_line("feature_space", figs) == "chosen M = 1 + 1 task direction = 2 of 3 (pca, task squat)"
    figs = {**figs, "rule_dims": 21, "task_directions_added": 2, "chosen_dims": 23, "joints": 29}
    assert figures_line("feature_space", figs) == "chosen M = 21 + 2 task directions = 23 of 29 (pca, task squat)"


def test_a_space_without_added_directions_gives_the_plain_m() -> None:
    space = sample(FeatureSpace)
    assert isinstance(space, FeatureSpace)
    nothing = _completed(space, 2, 0)  # "nothing added, M = 2"
    assert "nothing added" in nothing.rule
    for plain in (nothing, space, dataclasses.replace(space, rule=f"{_completed(space, 1, 1).rule[:-1]}3")):
        figs = figures(plain)  # the last one's numbers do not add up to dims: not trusted
        assert figs["task_directions_added"] == 0 and figs["rule_dims"] == 2
        assert figures_line("feature_space", figs) == "chosen M = 2 of 3 (pca, task squat)"


def test_an_unknown_kind_has_no_figures() -> None:
    assert figures(object()) == {} and figures_line("mystery", {}) == ""
