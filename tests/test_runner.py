from __future__ import annotations

import json
import tomllib

import pytest

from pipeline.config import parse_config
from pipeline.errors import ConfigError, RobotError, RunExistsError
from pipeline.plugins import get_registry
from pipeline.runner import Runner

from .conftest import clip

CLIP = str(clip("cmu_basketball_dribble_shoot.c3d"))


def config(tmp_path, name="r", **execute):
    raw = {"run": {"name": name, "output": str(tmp_path / "runs")},
           "ingest": {"plugin": "c3d", "source": CLIP, "plot": False}}
    if execute:
        raw["execute"] = {"plugin": "mujoco", "plot": False, **execute}
    return parse_config(raw, get_registry())


def test_run_writes_config_stage_folders_and_summary(tmp_path):
    result = Runner(config(tmp_path, duration=0.5)).run()
    run_dir = tmp_path / "runs" / "r"
    assert sorted(p.name for p in run_dir.iterdir()) == ["01_ingest", "06_execute", "config.toml", "run.json"]
    resolved = tomllib.loads((run_dir / "config.toml").read_text())
    assert resolved["execute"]["duration"] == 0.5 and resolved["execute"]["hold_pose"] == "stand"
    assert resolved["ingest"]["up_axis"] == "auto"
    summary = json.loads((run_dir / "run.json").read_text())
    assert [s["stage"] for s in summary["stages"]] == ["ingest", "execute"]
    assert result.artifact("execute").fell is False


def test_existing_run_is_never_overwritten_unless_asked(tmp_path):
    Runner(config(tmp_path)).run()
    before = (tmp_path / "runs" / "r" / "01_ingest" / "meta.json").read_text()
    with pytest.raises(RunExistsError, match=r"run folder .*runs/r exists; pass --resume .* --force"):
        Runner(config(tmp_path)).run()
    assert (tmp_path / "runs" / "r" / "01_ingest" / "meta.json").read_text() == before
    with pytest.raises(ConfigError, match="exclude each other"):
        Runner(config(tmp_path), force=True, resume=True)


def test_resume_skips_unchanged_stages_and_reruns_changed_ones(tmp_path):
    Runner(config(tmp_path, duration=0.3)).run()
    again = Runner(config(tmp_path, duration=0.3), resume=True).run()
    assert [s.skipped for s in again.stages] == [True, True]
    changed = Runner(config(tmp_path, duration=0.4), resume=True).run()
    assert [s.skipped for s in changed.stages] == [True, False]
    assert changed.artifact("execute").time[-1] == pytest.approx(0.4)


def test_force_reruns_and_replaces(tmp_path):
    Runner(config(tmp_path, duration=0.3)).run()
    forced = Runner(config(tmp_path), force=True).run()
    assert [s.skipped for s in forced.stages] == [False]
    assert not (tmp_path / "runs" / "r" / "06_execute").exists()


def test_failing_stage_keeps_earlier_results(tmp_path):
    Runner(config(tmp_path, duration=0.3)).run()
    stage_dir = tmp_path / "runs" / "r" / "06_execute"
    before = (stage_dir / "arrays.npz").read_bytes()
    with pytest.raises(RobotError, match=r"unknown pose 'sit'"):
        Runner(config(tmp_path, hold_pose="sit"), resume=True).run()
    assert (stage_dir / "arrays.npz").read_bytes() == before
    assert (tmp_path / "runs" / "r" / "01_ingest" / "meta.json").is_file()
    assert not [p for p in (tmp_path / "runs" / "r").iterdir() if p.name.startswith(".")]


def test_same_config_and_seed_give_identical_artifacts(tmp_path):
    a = Runner(config(tmp_path, name="a", duration=0.5)).run()
    b = Runner(config(tmp_path, name="b", duration=0.5)).run()
    for sa, sb in zip(a.stages, b.stages, strict=True):
        assert (sa.folder / "arrays.npz").read_bytes() == (sb.folder / "arrays.npz").read_bytes()
        assert sa.content_hash == sb.content_hash


def test_stage_fed_from_an_earlier_run(tmp_path):
    Runner(config(tmp_path)).run()
    raw = {"run": {"name": "later", "output": str(tmp_path / "runs")},
           "execute": {"plugin": "mujoco", "input": str(tmp_path / "runs" / "r" / "01_ingest")}}
    from pipeline.errors import ArtifactError

    with pytest.raises(ArtifactError, match=r"holds a motion; this stage needs a robot_trajectory or policy"):
        Runner(parse_config(raw, get_registry())).run()


def test_meta_records_input_hashes_chain(tmp_path):
    Runner(config(tmp_path, duration=0.2)).run()
    ingest = json.loads((tmp_path / "runs" / "r" / "01_ingest" / "meta.json").read_text())
    assert ingest["input_hashes"]["source"] == "22530ab74b816ac195436bb4e70de30f2af2c598c32b801b05b009f8f9411ab1"
    assert ingest["extra"]["source"] == CLIP
