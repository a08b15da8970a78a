"""Shared fixtures: paths to the repository and its data, and the guard against reading outside it."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis, FeatureSpace, Motion, Policy, RobotTrajectory, Rollout

from ._path_guard import install

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"  # bundled sample clips (users run these too): data/README.md
TEST_DATA = REPO / "tests" / "data"  # third-party files only the tests read: tests/data/README.md

os.environ.setdefault("SYNERGY_NO_PROGRESS", "1")


def pytest_configure(config: pytest.Config) -> None:
    """With CI=true or SYNERGY_STRICT_PATHS=1, fail the run if a test opens a path outside the checkout
    (tests/_path_guard.py)."""
    install(config, REPO)


def clip(name: str) -> Path:
    """The in-repository path of the data file ``name`` (e.g. "cmu_12_01_walk.bvh"): ``data/`` first, then
    ``tests/data/``. The one place tests resolve real data; a name in neither raises FileNotFoundError
    naming both folders."""
    for folder in (DATA, TEST_DATA):
        if (folder / name).exists():
            return folder / name
    raise FileNotFoundError(f"data file {name!r} is in neither {DATA} nor {TEST_DATA}; add it there with its "
                            "provenance (tests/data/README.md)")


def sample_artifacts() -> list:
    """One small, valid instance of every artifact kind."""
    rng = np.random.default_rng(0)
    markers = rng.normal(size=(5, 3, 3))
    valid = np.ones((5, 3), bool)
    valid[2, 1] = False
    markers[2, 1] = np.nan
    quat = np.tile([1.0, 0, 0, 0], (5, 1))
    return [
        Motion(markers=markers, valid=valid, labels=("A", "B", "C"), rate=120.0, first_frame=7,
               source={"file": "x.c3d", "units": "mm"}),
        RobotTrajectory(robot="hoap2", joint_names=("j1", "j2"), rate=100.0, base_pos=rng.normal(size=(5, 3)),
                        base_quat=quat, joint_pos=rng.normal(size=(5, 2)), fit_error=np.abs(rng.normal(size=5)),
                        report={"worst": "hand"}),
        FeatureBasis(method="pca", joint_names=("j1", "j2", "j3"), components=rng.normal(size=(3, 2)),
                     offset=rng.normal(size=3), recon_error=np.array([0.2, 0.0])),
        FeatureSpace(method="pca", task="squat", joint_names=("j1", "j2", "j3"), task_labels=("x", "y"),
                     dims=2, components=rng.normal(size=(3, 2)), offset=np.zeros(3),
                     candidate_dims=np.array([1, 2]), manipulability=np.ones((2, 2)),
                     recon_error=np.array([0.1, 0.0]), rule="smallest M with error < 0.05"),
        Policy(task="punch", algorithm="actor_critic", robot="hoap2", theta=rng.normal(size=4),
               learning_curve=np.arange(3.0), seed=3, config={"alpha": 0.1}),
        Rollout(robot="hoap2", backend="mujoco", joint_names=("j1",), time=np.arange(4) / 10,
                joint_pos=np.zeros((4, 1)), joint_target=np.zeros((4, 1)), base_pos=np.zeros((4, 3)),
                base_quat=np.tile([1.0, 0, 0, 0], (4, 1)), com=np.zeros((4, 3)),
                zmp=np.array([[0, 0], [np.nan, np.nan], [0, 0], [0, 0.0]]),
                contacts=np.array([[1, 1], [0, 0], [1, 0], [1, 1]], bool),
                support_margin=np.array([0.01, np.nan, 0.0, 0.02]), reward=np.zeros(4), fell=False,
                summary_stats={"fell": False}),
    ]
