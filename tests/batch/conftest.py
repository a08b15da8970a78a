"""A cheap batch config (1 IK iteration, 60 frames per clip) and the 7 human clips plus a corrupt one."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from pipeline.batch import BatchOptions, BatchResult, run_batch
from pipeline.plugins import get_registry

from ..conftest import clip

HUMAN = {"c3d": ["btk_pig_fullbody_walk.c3d", "cmu_135_02_karate_empi.c3d", "cmu_85_02_jumptwist.c3d",
                 "cmu_85_12_breakdance_sequence.c3d", "cmu_basketball_dribble_shoot.c3d"],
         "trc": ["addbiomech_subject4_squats1.trc"], "bvh": ["cmu_12_01_walk.bvh"]}
HUMAN_CLIPS = 7


def cheap_config() -> dict[str, Any]:
    """Riley with one IK iteration on the first 60 frames; the dataset features by ``pca`` when installed,
    else by the small numpy PCA of ``tests.batch._toy_features``."""
    features = "pca" if "pca" in get_registry().names("features") else "toy_pca"
    return {"run": {"robot": "hoap2", "seed": 0}, "ingest": {"plugin": "c3d"},
            "retarget": {"plugin": "riley", "iterations": 1, "plot": False},
            "features": {"plugin": features},
            "batch": {"max_frames": 60, "plugin_modules": ["tests.batch._toy_features"], "clip_features": False}}


@pytest.fixture(scope="session")
def human_dirs(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """The c3d, trc and bvh folders of the dataset: links to the clips of data/ and tests/data/ (once per
    session), so that the batch finds clips by walking folders as a user's dataset would be read."""
    root = tmp_path_factory.mktemp("mocap")
    for kind, names in HUMAN.items():
        (root / kind).mkdir()
        for name in names:
            (root / kind / name).symlink_to(clip(name))
    return [root / kind for kind in HUMAN]


@pytest.fixture(scope="session")
def corrupt_clip(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("bad") / "corrupt.c3d"
    path.write_bytes(b"this is not a C3D file\x00\x01" * 64)
    return path


@pytest.fixture(scope="session")
def local_batch(tmp_path_factory: pytest.TempPathFactory, human_dirs: list[Path], corrupt_clip: Path) -> BatchResult:
    """The whole dataset through the local pool (2 workers), once per session."""
    out = tmp_path_factory.mktemp("local") / "batch"
    return run_batch([*human_dirs, corrupt_clip], cheap_config(), out, BatchOptions(workers=2, progress=False))
