"""``synergy batch`` on the Unitree G1 (issue #25): ``[run] robot = "g1"`` in the batch config is all it takes.

Two short clips of two formats (the first 100 frames of the CMU walk BVH and of the Plug-in Gait walk C3D) through
the command, one worker: both clips retarget on G1 (29 joints, within their ranges), and the dataset features are
fitted over G1's joints.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from pipeline.artifacts import FeatureBasis, RobotTrajectory
from pipeline.batch.cli import add_commands
from pipeline.robot import load_robot
from pipeline.store import load_artifact

from ..conftest import clip
from .conftest import cheap_config

CLIPS = ("cmu_12_01_walk.bvh", "btk_pig_fullbody_walk.c3d")
FRAMES = 100


def test_synergy_batch_runs_two_short_clips_on_g1(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    config = cheap_config()
    config["run"] = {"robot": "g1", "seed": 0}
    (tmp_path / "batch.toml").write_text(tomli_w.dumps(config))
    clips = tmp_path / "clips"
    clips.mkdir()
    for name in CLIPS:
        (clips / name).symlink_to(clip(name))
    parser = argparse.ArgumentParser(prog="synergy")
    add_commands(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "out"
    args = parser.parse_args(["batch", str(clips), "--config", str(tmp_path / "batch.toml"), "--out", str(out),
                              "--workers", "1", "--max-frames", str(FRAMES), "--json"])
    assert args.func(args) == 0
    payload = json.loads(capsys.readouterr().out)
    assert payload["ok"] is True and payload["counts"] == {"ok": 2, "failed": 0, "not run": 0}
    robot = load_robot("g1")
    for row in payload["rows"]:
        assert row["status"] == "ok" and row["frames"] <= FRAMES
        traj = load_artifact(Path(row["run_dir"]) / "02_retarget", RobotTrajectory)
        assert isinstance(traj, RobotTrajectory)
        assert traj.robot == "g1" and traj.joint_names == robot.joint_names and traj.joint_pos.shape[1] == 29
        assert np.all(traj.joint_pos >= robot.lower - 1e-9) and np.all(traj.joint_pos <= robot.upper + 1e-9)
        assert row["keypoint_rms_m"] < 0.0455  # the G1 robot.toml target (one IK iteration per frame here)
    basis = load_artifact(out / "dataset" / "03_features", FeatureBasis)
    assert isinstance(basis, FeatureBasis) and basis.joint_names == robot.joint_names
