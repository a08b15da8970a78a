"""The batch over the human clips of data/ and tests/data/: failures reported, resume, Dask identity, lost workers."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pipeline.batch import BatchOptions, BatchResult, find_clips, run_batch
from pipeline.batch.worker import MANIFEST
from pipeline.errors import ConfigError

from . import _helpers
from .conftest import HUMAN_CLIPS, cheap_config


def npz_bytes(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("arrays.npz"))}


def test_batch_reports_the_corrupt_clip_and_writes_dataset_synergies(local_batch: BatchResult,
                                                                     corrupt_clip: Path) -> None:
    rows = {r["clip"]: r for r in local_batch.rows}
    assert len(rows) == HUMAN_CLIPS + 1
    bad = rows["corrupt"]
    assert bad["status"] == "failed"
    assert str(corrupt_clip) in bad["error"] and "not a readable C3D file" in bad["error"]
    assert "\n" not in bad["error"]
    good = [r for r in rows.values() if r["clip"] != "corrupt"]
    assert all(r["status"] == "ok" for r in good), [r.get("error") for r in good]
    assert all(50 <= r["frames"] <= 60 and r["frames_source"] > 60 for r in good)
    assert all(r["keypoint_rms_m"] < 0.05 for r in good)
    assert local_batch.dataset["status"] == "ok" and local_batch.dataset["inputs"] == HUMAN_CLIPS
    assert (local_batch.out_dir / "dataset" / "03_features" / "arrays.npz").is_file()
    manifest = json.loads((local_batch.out_dir / "clips" / "cmu_12_01_walk" / MANIFEST).read_text())
    assert manifest["status"] == "ok" and manifest["max_frames"] == 60 and len(manifest["source_sha256"]) == 64
    motion_meta = json.loads((local_batch.out_dir / "clips" / "cmu_12_01_walk" / "01_ingest" / "meta.json").read_text())
    assert motion_meta["fields"]["repairs"]["max_frames"] == {"kept": 60, "of": 524,
                                                              "by": "synergy batch (first frames kept)"}


def test_summary_table_csv_and_parquet_agree(local_batch: BatchResult) -> None:
    with (local_batch.out_dir / "summary.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    table = pq.read_table(local_batch.out_dir / "summary.parquet").to_pylist()
    assert [r["clip"] for r in rows] == [r["clip"] for r in table] == sorted(r["clip"] for r in rows)
    for col in ("clip", "format", "frames", "duration_s", "keypoint_rms_m", "worst_keypoint", "foot_skate_mean_mm",
                "penetration_max_mm", "joint_limit_violations", "status", "error", "seconds"):
        assert col in rows[0] and col in table[0]
    bad = next(r for r in table if r["clip"] == "corrupt")
    assert bad["status"] == "failed" and bad["frames"] is None and bad["error"]


def test_killed_batch_rerun_finishes_the_rest_without_redoing(human_dirs: list[Path], tmp_path: Path,
                                                              corrupt_clip: Path) -> None:
    out, config = tmp_path / "batch", cheap_config()
    sources = [*human_dirs, corrupt_clip]
    first = run_batch(sources, config, out, BatchOptions(workers=2, limit=3, progress=False))
    ran = [r for r in first.rows if r["status"] != "not run"]
    assert len(ran) == 3 and len(first.rows) == HUMAN_CLIPS + 1
    done = [r["clip"] for r in ran if r["status"] == "ok"]
    assert done
    assert first.dataset["status"] == "skipped"
    stamps = {c: (out / "clips" / c / MANIFEST).stat().st_mtime_ns for c in done}
    arrays = {c: (out / "clips" / c / "02_retarget" / "arrays.npz").stat().st_mtime_ns for c in done}
    second = run_batch(sources, config, out, BatchOptions(workers=2, progress=False))
    rows = {r["clip"]: r for r in second.rows}
    assert all(rows[c]["reused"] and rows[c]["status"] == "ok" for c in done)
    assert {c: (out / "clips" / c / MANIFEST).stat().st_mtime_ns for c in done} == stamps
    assert {c: (out / "clips" / c / "02_retarget" / "arrays.npz").stat().st_mtime_ns for c in done} == arrays
    assert sum(r["status"] == "ok" and not r["reused"] for r in second.rows) == HUMAN_CLIPS - len(done)
    assert rows["corrupt"]["status"] == "failed"  # failures are retried, and still fail
    assert second.dataset["status"] == "ok"


def test_dask_gives_bit_identical_artifacts(human_dirs: list[Path], local_batch: BatchResult, tmp_path: Path,
                                            corrupt_clip: Path) -> None:
    out = tmp_path / "dask"
    result = run_batch([*human_dirs, corrupt_clip], cheap_config(), out,
                       BatchOptions(executor="dask", workers=2, progress=False))
    assert len({r["worker_pid"] for r in result.rows}) == 2  # both workers took clips
    local, remote = npz_bytes(local_batch.out_dir), npz_bytes(out)
    assert len(local) == 2 * HUMAN_CLIPS + 1  # ingest + retarget per clip, dataset features
    assert local.keys() == remote.keys()
    assert [k for k in local if local[k] != remote[k]] == []


def test_dask_worker_killed_mid_clip_loses_nothing(human_dirs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "batch"
    result = run_batch([human_dirs[0]], cheap_config(), out, BatchOptions(executor="dask", workers=2, progress=False),
                       fn=_helpers.killed_once)
    killed = (out / "killed-clip").read_text()
    assert killed in {r["clip"] for r in result.rows}
    assert all(r["status"] == "ok" for r in result.rows), [r.get("error") for r in result.rows]


def test_dask_retries_a_task_that_fails_once(human_dirs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "batch"
    result = run_batch([human_dirs[1], human_dirs[2]], cheap_config(), out,
                       BatchOptions(executor="dask", workers=2, progress=False), fn=_helpers.raises_once)
    assert (out / "raised").exists()
    assert [r["status"] for r in result.rows] == ["ok", "ok"]


def test_local_pool_restarts_after_a_worker_dies(human_dirs: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "batch"
    result = run_batch([human_dirs[1], human_dirs[2]], cheap_config(), out, BatchOptions(workers=2, progress=False),
                       fn=_helpers.killed_once)
    assert (out / "killed-clip").exists()
    assert [r["status"] for r in result.rows] == ["ok", "ok"], [r.get("error") for r in result.rows]


def test_clip_ids_and_plugin_by_suffix(human_dirs: list[Path], corrupt_clip: Path) -> None:
    from pipeline.batch.worker import clip_run_config, registry_for

    config = cheap_config()
    clips = find_clips([*human_dirs, corrupt_clip], registry_for(config))
    assert sorted(c.id for c in clips) == ["addbiomech_subject4_squats1", "btk_pig_fullbody_walk", "cmu_12_01_walk",
                                           "cmu_135_02_karate_empi", "cmu_85_02_jumptwist",
                                           "cmu_85_12_breakdance_sequence", "cmu_basketball_dribble_shoot", "corrupt"]
    plugins = {c.suffix: clip_run_config(c, config, Path("/tmp/x"), registry_for(config)).stages["ingest"].plugin.name
               for c in clips}
    assert plugins == {".c3d": "c3d", ".trc": "trc", ".bvh": "bvh"}


def test_bad_batch_config_fails_before_running(human_dirs: list[Path], tmp_path: Path) -> None:
    config = {**cheap_config(), "batch": {"max_frame": 10}}
    with pytest.raises(ConfigError, match=r"\[batch\] unknown key 'max_frame'; allowed keys: max_frames"):
        run_batch(human_dirs, config, tmp_path / "b")
    config = {**cheap_config(), "retarget": {"plugin": "riley", "iteration": 1}}
    with pytest.raises(ConfigError, match="unknown key 'iteration'"):
        run_batch(human_dirs, config, tmp_path / "b")
    assert not (tmp_path / "b").exists()
    with pytest.raises(ConfigError, match="no clips found"):
        run_batch([tmp_path], cheap_config(), tmp_path / "c")


def test_batch_cli(human_dirs: list[Path], tmp_path: Path, corrupt_clip: Path,
                   capsys: pytest.CaptureFixture[str]) -> None:
    import argparse

    import tomli_w

    from pipeline.batch.cli import add_commands

    config = tmp_path / "batch.toml"
    config.write_text(tomli_w.dumps(cheap_config()))
    parser = argparse.ArgumentParser(prog="synergy")
    add_commands(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "out"
    args = parser.parse_args(["batch", str(human_dirs[2]), str(corrupt_clip), "--config", str(config), "--out",
                              str(out), "--workers", "1", "--max-frames", "30", "--json"])
    assert args.func(args) == 1  # one clip failed
    payload = json.loads(capsys.readouterr().out)
    assert payload["counts"] == {"ok": 1, "failed": 1, "not run": 0} and payload["ok"] is False
    assert next(r for r in payload["rows"] if r["clip"] == "cmu_12_01_walk")["frames"] <= 30
    assert (out / "summary.parquet").is_file() and (out / "dataset" / "03_features").is_dir()
    phases = payload["phases_s"]  # where the batch's time went (issue #24), each phase once
    assert list(phases) == ["main_startup", "schedule", "clips", "dataset", "summary"]
    assert all(v >= 0 for v in phases.values()) and sum(phases.values()) <= payload["seconds"] + 0.01
