"""The manipulability selector on a real retargeted squat: Fig. 5.5's quantity, the stated rule, bad input."""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.control.tasks import TASKS, TaskDefinition, get_task
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from pipeline.testing import check_artifact_roundtrip, check_deterministic, check_plugin_class
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.select_manipulability import (
    ManipulabilitySelector,
    ManipulabilitySelectorConfig,
    feature_manipulability,
    sample_configurations,
)
from plugins.trc_ingest import TrcIngester

from ..conftest import clip

SQUAT_TRC = clip("addbiomech_subject4_squats1.trc")
DISSERTATION_M = 18


@functools.lru_cache(maxsize=1)
def retargeted_squat() -> RobotTrajectory:
    """The AddBiomechanics squat (subject 4) retargeted to HOAP-2 (shared with tests/plugins/test_squat.py)."""
    motion = TrcIngester(TrcIngester.Config(plot=False)).read(SQUAT_TRC, StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext())


@functools.lru_cache(maxsize=1)
def pca_basis() -> FeatureBasis:
    """PCA of the retargeted joint angles with numpy: W = right singular vectors of the centred data."""
    traj = retargeted_squat()
    offset = traj.joint_pos.mean(axis=0)
    centred = traj.joint_pos - offset
    w = np.linalg.svd(centred, full_matrices=False)[2].T
    recon = [np.sqrt(np.mean((centred - centred @ w[:, :m] @ w[:, :m].T) ** 2)) for m in range(1, w.shape[1] + 1)]
    return FeatureBasis(method="pca", joint_names=traj.joint_names, components=w, offset=offset,
                        recon_error=np.array(recon))


def select(basis: FeatureBasis | None = None, trajectories: list[RobotTrajectory] | None = None, **cfg):
    config = ManipulabilitySelectorConfig(**{"plot": False, **cfg})
    return ManipulabilitySelector(config).select(pca_basis() if basis is None else basis,
                                                 [retargeted_squat()] if trajectories is None else trajectories,
                                                 StageContext())


@pytest.fixture(scope="module")
def space():
    return select(rule="threshold", complete=False)  # the rule's W_M alone (completion: test_select_completion.py)


@pytest.fixture(scope="module")
def frames():
    robot = load_robot("hoap2")
    qs = sample_configurations([retargeted_squat()], robot, 50)
    per, ranks = feature_manipulability(robot, TASKS["squat"], pca_basis().components, qs, range(1, robot.n + 1))
    return qs, per, ranks


def test_selector_conforms():
    check_plugin_class(ManipulabilitySelector)


def test_manipulability_grows_with_m_on_every_frame(frames, space):
    _, per, ranks = frames
    assert per.shape == (50, 21, 12) and ranks.shape == (50, 21)
    assert np.all(np.diff(per, axis=1) >= -1e-12)  # adding a feature never removes reachable velocity
    assert np.allclose(space.manipulability, per.mean(axis=0))
    assert np.all(ranks[:, 11:] == 12) and np.all(ranks[:, :11] < 12)  # full rank needs M >= 12 = task size


def _brute_force(jf: np.ndarray, samples: int, rng: np.random.Generator) -> np.ndarray:
    y = rng.normal(size=(samples, jf.shape[1]))
    y /= np.linalg.norm(y, axis=1, keepdims=True)
    return np.abs(y @ jf.T).max(axis=0)


@pytest.mark.parametrize(("dims", "rtol"), [(2, 1e-5), (4, 1e-2)])
def test_manipulability_matches_a_brute_force_maximisation(frames, dims, rtol):
    qs, per, _ = frames
    robot = load_robot("hoap2")
    jf = TASKS["squat"].function(robot, qs[17]).joint_jacobian @ pca_basis().components[:, :dims]
    brute = _brute_force(jf, 400_000, np.random.default_rng(dims))
    assert np.all(brute <= per[17, dims - 1] * (1 + 1e-12))
    assert np.allclose(brute, per[17, dims - 1], rtol=rtol)


def test_the_chosen_m_and_its_rule_are_reported(space):
    print(f"\nmanipulability selector: M = {space.dims} (dissertation: {DISSERTATION_M})\nrule: {space.rule}")
    assert 12 <= space.dims <= 21
    assert space.rule.startswith("threshold rule: smallest M in 1..21 with reconstruction error <= 0.01 rad")
    assert ">= 0.65 x its value at M = 21" in space.rule and f"chosen M = {space.dims} (" in space.rule
    assert f"M = {space.dims - 1} fails on" in space.rule
    assert f"the dissertation chose M = {DISSERTATION_M} for this task" in space.rule
    assert space.components.shape == (21, space.dims) and list(space.candidate_dims) == list(range(1, 22))
    mean = space.manipulability
    com = [i for i, lab in enumerate(space.task_labels) if lab.startswith("com_")]
    ratio = mean[:, com] / mean[-1, com]
    assert np.all(ratio[space.dims - 1] >= 0.65) and np.any(ratio[space.dims - 2] < 0.65)


def test_reconstruction_at_the_chosen_m_is_within_the_promised_error(space):
    q = retargeted_squat().joint_pos
    w = space.components
    rebuilt = space.offset + (q - space.offset) @ w @ w.T
    rms = float(np.sqrt(np.mean((q - rebuilt) ** 2)))
    assert rms <= 0.01 and rms == pytest.approx(space.recon_error[space.dims - 1], rel=1e-9)


def test_stricter_thresholds_choose_more_features(space):
    assert select(rule="threshold", manipulability_fraction=0.9, complete=False).dims >= space.dims
    strict = select(rule="threshold", recon_tolerance=1e-3, complete=False)
    first_below = int(np.argmax(pca_basis().recon_error <= 1e-3)) + 1  # where the error first drops below 1e-3 rad
    assert strict.dims >= max(space.dims, first_below)
    every = select(rule="threshold", directions=(), complete=False)
    assert every.dims >= space.dims and "'left_foot_roll'" in every.rule


def test_no_candidate_meeting_the_rule_takes_m_max():
    space = select(rule="threshold", max_dims=8, complete=False)
    assert space.dims == 8 and "no candidate meets the rule; took M_max" in space.rule


def test_plot_and_round_trip(space, tmp_path: Path):
    config = ManipulabilitySelectorConfig(plot=True)
    ManipulabilitySelector(config).select(pca_basis(), [retargeted_squat()], StageContext(extras_dir=tmp_path))
    assert (tmp_path / "manipulability.png").stat().st_size > 10_000
    check_artifact_roundtrip(space, tmp_path / "space")


def test_selection_is_deterministic():
    check_deterministic(lambda: select(frames=10))


def test_more_features_than_joints_is_an_error():
    basis = pca_basis()
    wide = dataclasses.replace(basis, components=np.hstack([basis.components, basis.components[:, :1]]),
                               recon_error=np.r_[basis.recon_error, 0.0])
    with pytest.raises(InputError, match=r"the basis has M = 22 features but only n = 21 joints"):
        select(wide)
    with pytest.raises(InputError, match=r"max_dims = 25 but the basis has 21 features \(n = 21 joints\); use 1..21"):
        select(max_dims=25)


def test_unknown_task_lists_the_tasks():
    with pytest.raises(InputError, match=r"unknown task 'reach'; tasks: punch, squat"):
        select(task="reach")


def test_a_task_needing_frames_the_robot_lacks(monkeypatch):
    monkeypatch.setitem(TASKS, "wave", TaskDefinition(TASKS["squat"].function, ("right_hand", "right_wrist_camera")))
    with pytest.raises(InputError, match=r"task 'wave' needs the keypoint frames \['right_hand', "
                                         r"'right_wrist_camera'\] but robot 'hoap2' lacks \['right_wrist_camera'\]; "
                                         r"add them to robot.toml"):
        get_task("wave", load_robot("hoap2"))


def test_empty_trajectory_list():
    with pytest.raises(InputError, match="no demonstration trajectories: the manipulability is evaluated along"):
        select(trajectories=[])


def test_directions_matching_nothing():
    with pytest.raises(InputError, match=r"directions \['hand_\*'\] match none of the task variables"):
        select(directions=("hand_*",))


def test_a_basis_of_other_joints():
    basis = pca_basis()
    renamed = dataclasses.replace(basis, joint_names=("neck", *basis.joint_names[1:]))
    with pytest.raises(InputError, match=r"missing \['l_hip_yaw'\], unknown \['neck'\]"):
        select(renamed)
