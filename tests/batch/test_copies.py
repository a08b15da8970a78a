"""The batch benchmark's larger dataset (``copies=K``, issue #24): K byte-identical copies of each clip are K distinct
inputs that the batch processes in full (it neither dedupes nor caches across clips by content)."""

from __future__ import annotations

import filecmp
from pathlib import Path

import numpy as np
import pytest

from benchmarks.batch import copied_clips, dataset_label
from pipeline.artifacts import RobotTrajectory
from pipeline.batch import BatchOptions, run_batch
from pipeline.batch.clips import find_clips
from pipeline.batch.worker import registry_for
from pipeline.runner import STAGE_DIRS
from pipeline.store import load_artifact

from ..conftest import clip
from .conftest import cheap_config

NAMES = ("cmu_12_01_walk.bvh", "btk_pig_fullbody_walk.c3d")


def test_copies_are_byte_identical_files_that_the_batch_names_apart(tmp_path: Path) -> None:
    paths = [str(clip(n)) for n in NAMES]
    assert copied_clips(paths, 1, tmp_path / "one") == paths  # K = 1: the shared clips themselves
    assert not (tmp_path / "one").exists()
    sources = copied_clips(paths, 3, tmp_path / "three")
    assert sources == [str(tmp_path / "three")]
    clips = find_clips(sources, registry_for(cheap_config()))
    assert sorted(c.id for c in clips) == sorted(f"copy{i}-{Path(n).stem}" for i in (1, 2, 3) for n in NAMES)
    for c in clips:
        assert filecmp.cmp(c.path, clip(c.path.name), shallow=False)
    with pytest.raises(ValueError, match="at least 1"):
        copied_clips(paths, 0, tmp_path / "none")
    assert "headline" in dataset_label(1, 7) and "21 inputs" in dataset_label(3, 7)


def test_the_batch_processes_every_copy_in_full(tmp_path: Path) -> None:
    sources = copied_clips([str(clip(NAMES[0]))], 2, tmp_path / "data")
    config = {**cheap_config(), "batch": {**cheap_config()["batch"], "max_frames": 30}}
    result = run_batch(sources, config, tmp_path / "out", BatchOptions(workers=2, progress=False))
    rows = sorted(result.rows, key=lambda r: r["clip"])
    assert [r["clip"] for r in rows] == ["copy1-cmu_12_01_walk", "copy2-cmu_12_01_walk"]
    assert all(r["status"] == "ok" and not r.get("reused") for r in rows)  # both ran, neither was reused
    assert rows[0]["frames"] == rows[1]["frames"] > 0
    trajs = [load_artifact(Path(r["run_dir"]) / STAGE_DIRS["retarget"], RobotTrajectory) for r in rows]
    assert isinstance(trajs[0], RobotTrajectory) and isinstance(trajs[1], RobotTrajectory)
    assert trajs[0].n_frames == rows[0]["frames"] and np.array_equal(trajs[0].joint_pos, trajs[1].joint_pos)
    assert result.dataset["status"] == "ok" and result.dataset["inputs"] == 2
