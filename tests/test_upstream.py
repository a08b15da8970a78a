"""Finding the retarget folders a feature basis was fitted on (pipeline.upstream), through real saved folders."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.errors import ConfigError
from pipeline.store import Provenance, content_hash, save_artifact
from pipeline.upstream import fitted_on


def trajectory(seed: int) -> RobotTrajectory:
    rng = np.random.default_rng(seed)
    return RobotTrajectory(robot="hoap2", joint_names=("j1", "j2", "j3"), rate=100.0, base_pos=rng.normal(size=(4, 3)),
                           base_quat=np.tile([1.0, 0, 0, 0], (4, 1)), joint_pos=rng.normal(size=(4, 3)))


def save_trajectory(folder: Path, seed: int) -> str:
    traj = trajectory(seed)
    save_artifact(traj, folder, Provenance(stage="retarget", plugin="joints", plugin_version="1"))
    return content_hash(traj)


def save_basis(folder: Path, hashes: dict[str, str], inputs: list[Path] | None = None) -> Path:
    basis = FeatureBasis(method="pca", joint_names=("j1", "j2", "j3"), components=np.eye(3)[:, :2],
                         offset=np.zeros(3), recon_error=np.array([0.2, 0.0]))
    extra = {"inputs": [str(p) for p in inputs]} if inputs is not None else {}
    save_artifact(basis, folder, Provenance(stage="features", plugin="pca", plugin_version="1",
                                            input_hashes=hashes, extra=extra))
    return folder


def test_a_basis_fed_by_its_own_run_finds_that_runs_retarget_folder(tmp_path: Path) -> None:
    run = tmp_path / "runs" / "demo"
    digest = save_trajectory(run / "02_retarget", seed=0)
    features = save_basis(run / "03_features", {"trajectory_0": digest})
    assert fitted_on(features) == [run / "02_retarget"]


def test_recorded_input_folders_come_back_in_input_order(tmp_path: Path) -> None:
    folders = [tmp_path / f"clip{i}" / "02_retarget" for i in range(11)]
    hashes = {f"trajectory_{i}": save_trajectory(folder, seed=i) for i, folder in enumerate(folders)}
    shuffled = dict(sorted(hashes.items()))  # trajectory_0, _1, _10, _2, ...: text order is not input order
    features = save_basis(tmp_path / "features", shuffled, inputs=folders)
    assert fitted_on(features) == folders


def test_a_folder_that_is_not_a_feature_basis_gives_nothing(tmp_path: Path) -> None:
    save_trajectory(tmp_path / "02_retarget", seed=0)
    assert fitted_on(tmp_path / "02_retarget") == []


def test_a_moved_retarget_folder_is_named_with_the_fix(tmp_path: Path) -> None:
    run = tmp_path / "run"
    digest = save_trajectory(run / "02_retarget", seed=0)
    features = save_basis(run / "03_features", {"trajectory_0": digest})
    shutil.move(run / "02_retarget", tmp_path / "elsewhere")
    with pytest.raises(ConfigError) as info:
        fitted_on(features)
    message = str(info.value)
    assert message.startswith(f"{features} was fitted on {run / '02_retarget'}, which is not there (moved or deleted)")
    assert f"`synergy select {features} RETARGET_FOLDER...`" in message and "\n" not in message


def test_a_retarget_rerun_since_is_an_error(tmp_path: Path) -> None:
    run = tmp_path / "run"
    digest = save_trajectory(run / "02_retarget", seed=0)
    features = save_basis(run / "03_features", {"trajectory_0": digest})
    save_trajectory(run / "02_retarget", seed=1)  # replaced by a different trajectory
    with pytest.raises(ConfigError, match=r"which has changed since .*rerun the features stage"):
        fitted_on(features)


def test_a_count_mismatch_between_hashes_and_folders_is_an_error(tmp_path: Path) -> None:
    a = tmp_path / "a"
    features = save_basis(tmp_path / "features", {"trajectory_0": save_trajectory(a, 0), "trajectory_1": "f" * 64},
                          inputs=[a])
    with pytest.raises(ConfigError, match="records 2 input trajectories but 1 input folders"):
        fitted_on(features)


def test_input_hashes_other_than_trajectories_are_ignored(tmp_path: Path) -> None:
    """Only ``trajectory_<i>`` keys name fitted-on folders (a hand-edited meta.json with more keys is no crash)."""
    run = tmp_path / "run"
    digest = save_trajectory(run / "02_retarget", seed=0)
    features = save_basis(run / "03_features", {"trajectory_0": digest, "source": "0" * 64, "trajectory_x": "1"})
    assert fitted_on(features) == [run / "02_retarget"]
