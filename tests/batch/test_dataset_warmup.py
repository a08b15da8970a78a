"""The dataset step's warm-up (issue #24): it starts as the clips are handed over (on a made-up trajectory, or on the
first clip back where a plugin refuses that), writes nothing into the batch, and the dataset's basis is
bit-identical to the one a fresh process fits without it, whatever order the clips came in."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis
from pipeline.batch import BatchResult
from pipeline.batch.dataset import (
    REHEARSAL_FRAMES,
    DatasetWarmup,
    dataset_features,
    rehearsal_trajectory,
    rehearse_plot,
    retarget_folders,
    synthetic_trajectory,
)
from pipeline.store import content_hash, load_artifact

from .conftest import HUMAN_CLIPS, cheap_config

REPO = Path(__file__).resolve().parents[2]

_FRESH = """
import json, sys
from pathlib import Path
from pipeline.batch.dataset import dataset_features
rows, config, out = json.loads(sys.argv[1])
print(json.dumps(dataset_features(rows, config, Path(out))))
"""


def tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def basis(folder: str | Path) -> FeatureBasis:
    artifact = load_artifact(Path(folder), FeatureBasis)
    assert isinstance(artifact, FeatureBasis)
    return artifact


def test_the_batch_basis_is_bit_identical_to_a_fresh_fit_in_any_order(local_batch: BatchResult,
                                                                       tmp_path: Path) -> None:
    # the warm-up started as the clips were handed over; how far it got depends on the machine
    assert local_batch.warmup["started"] and local_batch.warmup["rehearsal"] == "synthetic"
    assert "error" not in local_batch.warmup
    assert local_batch.warmup["parts"] in ([], ["fit"], ["fit", "plot"])
    assert local_batch.dataset["status"] == "ok" and local_batch.dataset["inputs"] == HUMAN_CLIPS
    ours = basis(local_batch.dataset["folder"])
    rows = list(reversed(local_batch.rows))  # another completion order
    args = json.dumps([rows, cheap_config(), str(tmp_path / "fresh")])
    done = subprocess.run([sys.executable, "-c", _FRESH, args], capture_output=True, text=True, cwd=REPO,
                          check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    fresh = json.loads(done.stdout.strip().splitlines()[-1])
    assert fresh["status"] == "ok" and fresh["inputs"] == HUMAN_CLIPS
    theirs = basis(fresh["folder"])
    for name in ("components", "offset", "recon_error"):
        assert np.array_equal(getattr(ours, name), getattr(theirs, name)), name
    assert ours.joint_names == theirs.joint_names
    assert content_hash(ours) == content_hash(theirs)
    plots = sorted(p.name for p in Path(fresh["folder"]).glob("*.png"))
    assert plots == sorted(p.name for p in Path(local_batch.dataset["folder"]).glob("*.png"))
    assert plots == ["recon_error.png"] or cheap_config()["features"]["plugin"] != "pca"
    for name in plots:  # the warm-up's plot left the real one as it is
        assert (Path(fresh["folder"]) / name).read_bytes() == (Path(local_batch.dataset["folder"]) / name).read_bytes()


def test_rows_carry_cpu_seconds_and_phases_their_cpu_time(local_batch: BatchResult) -> None:
    ok = [r for r in local_batch.rows if r["status"] == "ok"]
    assert len(ok) == HUMAN_CLIPS and all(r["cpu_seconds"] > 0 for r in ok)
    assert list(local_batch.phases_cpu) == list(local_batch.phases)
    assert all(v >= 0 for v in local_batch.phases_cpu.values())
    payload = json.loads((local_batch.out_dir / "batch.json").read_text())
    assert payload["phases_cpu_s"].keys() == payload["phases_s"].keys()
    assert payload["dataset_warmup"]["started"] is local_batch.warmup["started"]


def _ok_row(batch: BatchResult) -> dict[str, Any]:
    return next(r for r in sorted(batch.rows, key=lambda r: r["clip"]) if r["status"] == "ok")


def test_a_warmup_does_every_part_and_writes_nothing_into_the_batch(local_batch: BatchResult) -> None:
    before = tree(local_batch.out_dir)
    warmup = DatasetWarmup(cheap_config(), local_batch.out_dir)
    warmup.offer({"clip": "corrupt", "status": "failed"})  # not on a clip that failed
    assert warmup.report == {"started": False}
    warmup.offer(_ok_row(local_batch))
    later = next(r for r in sorted(local_batch.rows, key=lambda r: r["clip"], reverse=True) if r["status"] == "ok")
    warmup.offer(later)  # only the first clip back counts
    report = warmup.wait()
    assert report["started"] and report["rehearsal"] == _ok_row(local_batch)["clip"]
    plots = cheap_config()["features"]["plugin"] == "pca"  # the toy PCA (no pca installed) has no plot option
    assert report["parts"] == (["fit", "plot"] if plots else ["fit"])
    assert "error" not in report and not report["stopped"] and report["cpu_s"] >= 0
    assert list(report["parts_cpu_s"]) == report["parts"]  # each part with its CPU time, within the thread's
    assert all(v >= 0 for v in report["parts_cpu_s"].values())
    assert sum(report["parts_cpu_s"].values()) <= report["cpu_s"] + 1e-3
    assert warmup.finish() == report
    assert tree(local_batch.out_dir) == before


BACKEND_KEYS = ("backend", "backend_fallback")


def test_the_plot_rehearsal_draws_into_memory_and_writes_nothing(tmp_path: Path, monkeypatch) -> None:
    """The warm-up's plot part draws a small figure and saves it into memory: no file anywhere (the working folder
    and the temporary folder stay as they were), no figure left open, no Matplotlib setting changed but the back
    end (Agg)."""
    import tempfile

    import matplotlib
    import matplotlib.pyplot as plt

    work, temp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    temp.mkdir()
    monkeypatch.chdir(work)
    # selecting Agg sets both (matplotlib.use turns the fallback off); the features plot selects it the same way
    monkeypatch.setenv("TMPDIR", str(temp))
    monkeypatch.setattr(tempfile, "tempdir", str(temp))  # this test's own temporary folder, not the machine's
    settings = {k: v for k, v in matplotlib.rcParams.items() if k not in BACKEND_KEYS}
    rehearse_plot()
    assert list(work.iterdir()) == [] and list(temp.iterdir()) == [] and plt.get_fignums() == []
    assert matplotlib.get_backend().lower() == "agg"
    assert {k: v for k, v in matplotlib.rcParams.items() if k not in BACKEND_KEYS} == settings


def test_a_failing_warmup_is_recorded_and_the_step_reports_the_error(local_batch: BatchResult,
                                                                    tmp_path: Path) -> None:
    config = cheap_config()
    config["features"] = {**config["features"], "plugin": "no_such_features"}
    warmup = DatasetWarmup(config, local_batch.out_dir)
    warmup.offer(_ok_row(local_batch))
    report = warmup.finish()
    assert report["started"] and report["parts"] == [] and "no_such_features" in report["error"]
    step = dataset_features(local_batch.rows, config, tmp_path)
    assert step["status"] == "failed" and "no_such_features" in step["error"]


def test_an_early_warmup_rehearses_a_made_up_trajectory_and_writes_nothing(local_batch: BatchResult) -> None:
    before = tree(local_batch.out_dir)
    warmup = DatasetWarmup(cheap_config(), local_batch.out_dir)
    warmup.start_early()
    report = warmup.wait()
    warmup.offer(_ok_row(local_batch))  # it did not fail: a clip back starts nothing more
    assert warmup.finish() == report and report["rehearsal"] == "synthetic" and "error" not in report
    plots = cheap_config()["features"]["plugin"] == "pca"
    assert report["parts"] == (["fit", "plot"] if plots else ["fit"])
    assert tree(local_batch.out_dir) == before


def test_a_plugin_that_refuses_the_made_up_trajectory_warms_up_on_the_first_clip(local_batch: BatchResult) -> None:
    config = cheap_config()
    config["features"] = {"plugin": "toy_robot_pca"}  # only the robot's own joints
    warmup = DatasetWarmup(config, local_batch.out_dir)
    warmup.start_early()
    early = warmup.wait()
    assert early["rehearsal"] == "synthetic" and "has no joints" in early["error"] and early["parts"] == []
    warmup.offer(_ok_row(local_batch))
    report = warmup.wait()
    assert warmup.finish() == report
    assert report["rehearsal"] == _ok_row(local_batch)["clip"] and report["parts"] == ["fit"]
    assert "error" not in report and report["synthetic_error"] == early["error"]


def test_the_made_up_trajectory_is_seeded_and_valid() -> None:
    one, two = synthetic_trajectory("kid"), synthetic_trajectory("kid")
    assert np.array_equal(one.joint_pos, two.joint_pos) and one.n_frames == REHEARSAL_FRAMES
    assert one.robot == "kid" and len(one.joint_names) == one.joint_pos.shape[1]
    one.validate()


def test_a_warmup_never_started_finishes_at_once(tmp_path: Path) -> None:
    warmup = DatasetWarmup(cheap_config(), tmp_path)
    warmup.offer({"clip": "a", "status": "failed", "run_dir": str(tmp_path / "a")})
    assert warmup.finish() == {"started": False} and warmup.wait() == {"started": False}


def test_the_rehearsal_trajectory_is_the_first_frames(local_batch: BatchResult) -> None:
    folder = retarget_folders([_ok_row(local_batch)])[0]
    cut, whole = rehearsal_trajectory(folder, 7), rehearsal_trajectory(folder, 10**6)
    assert cut.n_frames == 7 and whole.n_frames > 7
    assert np.array_equal(cut.joint_pos, whole.joint_pos[:7]) and np.array_equal(cut.base_pos, whole.base_pos[:7])
    assert rehearsal_trajectory(folder).n_frames == min(REHEARSAL_FRAMES, whole.n_frames)


@pytest.mark.parametrize("status", ["failed", "not run"])
def test_only_clips_that_succeeded_feed_the_step(status: str, tmp_path: Path) -> None:
    rows = [{"clip": "b", "status": "ok", "run_dir": str(tmp_path / "b")},
            {"clip": "c", "status": status, "run_dir": str(tmp_path / "c")},
            {"clip": "a", "status": "ok", "run_dir": str(tmp_path / "a")}]
    assert retarget_folders(rows) == [str(tmp_path / "a" / "02_retarget"), str(tmp_path / "b" / "02_retarget")]
