"""The run folder is the only place a run writes, and bad artifacts or a bad disk are one line (issue #16).

Every test goes through the real entry point (``python -m pipeline.cli``) or the real Runner, on real files.
"""

from __future__ import annotations

import json
import os
import re
import resource
import signal
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pipeline.config import parse_config
from pipeline.errors import RunBusyError, RunExistsError
from pipeline.locks import folder_lock
from pipeline.plugins import get_registry
from pipeline.runner import Runner
from pipeline.store import Provenance, save_artifact

from .conftest import REPO, sample_artifacts
from .test_store import BAD_META, _break_meta, _npy, write_zip_bomb


def write_config(tmp_path: Path, name: str = "r") -> Path:
    cfg = tmp_path / "c.toml"
    cfg.write_text(f'[run]\nname = "{name}"\noutput = "{tmp_path / "runs"}"\n'
                   '[execute]\nplugin = "mujoco"\nduration = 1.0\nplot = false\n')
    return cfg


def synergy(*args: str, **kwargs) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pipeline.cli", *args], capture_output=True, text=True,
                          cwd=REPO, **kwargs)


def error_lines(stderr: str) -> list[str]:
    """stderr without the plugin loader's warnings (a broken third-party plugin is warned about, not fatal)."""
    return [line for line in stderr.splitlines() if not line.startswith("synergy: warning: ")]


def one_line_error(proc: subprocess.CompletedProcess[str]) -> str:
    """The one ``synergy: error:`` line of a run that exited 2 without a traceback."""
    assert proc.returncode == 2, proc.stderr
    lines = error_lines(proc.stderr)
    assert len(lines) == 1 and lines[0].startswith("synergy: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_second_run_on_a_locked_folder_gets_one_line_and_changes_nothing(tmp_path):
    cfg = write_config(tmp_path)
    assert synergy("run", str(cfg)).returncode == 0
    run_dir = tmp_path / "runs" / "r"
    before = snapshot(run_dir)
    with folder_lock(run_dir / ".lock", wait=False, what="run folder"):
        line = one_line_error(synergy("run", str(cfg), "--force"))
        assert f"run folder {run_dir} is being written by another synergy process (pid {os.getpid()})" in line
        raw = {"run": {"name": "r", "output": str(tmp_path / "runs")},
               "execute": {"plugin": "mujoco", "duration": 1.0, "plot": False}}
        with pytest.raises(RunBusyError):
            Runner(parse_config(raw, get_registry()), resume=True).run()
    assert snapshot(run_dir) == before
    assert synergy("run", str(cfg), "--resume").returncode == 0  # released: the next run goes ahead


def test_resume_removes_what_killed_writers_left(tmp_path):
    cfg = write_config(tmp_path)
    assert synergy("run", str(cfg)).returncode == 0
    run_dir = tmp_path / "runs" / "r"
    (run_dir / ".06_execute.tmp-k1ll3d").mkdir()
    (run_dir / ".06_execute.tmp-k1ll3d" / "arrays.npz").write_bytes(b"half")
    (run_dir / ".02_retarget.old-0ld").mkdir()
    (run_dir / ".run.json.tmp-x").write_text("{")
    assert synergy("run", str(cfg), "--resume").returncode == 0
    assert sorted(p.name for p in run_dir.iterdir()) == ["06_execute", "config.toml", "run.json"]


def test_force_never_takes_over_a_folder_that_is_not_a_run(tmp_path):
    data = tmp_path / "runs" / "r"
    data.mkdir(parents=True)
    (data / "notes.txt").write_text("mine")
    line = one_line_error(synergy("run", str(write_config(tmp_path)), "--force"))
    assert f"{data} exists and is not a synergy run folder" in line
    assert snapshot(data) == {"notes.txt": b"mine"}


def test_force_deletes_only_stage_folders_this_run_wrote(tmp_path):
    cfg = write_config(tmp_path)
    assert synergy("run", str(cfg)).returncode == 0
    run_dir = tmp_path / "runs" / "r"
    save_artifact(sample_artifacts()[1], run_dir / "02_retarget",
                  Provenance(stage="retarget", plugin="riley", plugin_version="1"))
    (run_dir / "04_select").mkdir()
    (run_dir / "04_select" / "mine.txt").write_text("not an artifact")
    assert synergy("run", str(cfg), "--force").returncode == 0
    assert not (run_dir / "02_retarget").exists()  # the run's own earlier artifact: replaced by this config
    assert (run_dir / "04_select" / "mine.txt").read_text() == "not an artifact"


def test_an_edited_artifact_is_not_unchanged_on_resume(tmp_path):
    cfg = write_config(tmp_path)
    assert synergy("run", str(cfg)).returncode == 0
    stage = tmp_path / "runs" / "r" / "06_execute"
    with np.load(stage / "arrays.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["joint_pos"] = arrays["joint_pos"] * 1.01
    np.savez(stage / "arrays.npz", **arrays)
    line = one_line_error(synergy("run", str(cfg), "--resume"))
    assert f"{stage}: was modified after it was written" in line
    assert "rerun the stage that wrote it with --force" in line
    assert synergy("run", str(cfg), "--force").returncode == 0
    assert synergy("run", str(cfg), "--resume").returncode == 0


def _fsize_limit(limit: int):
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit then fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_full_disk_is_one_line_naming_the_path_and_keeps_earlier_results(tmp_path):
    cfg = write_config(tmp_path)
    assert synergy("run", str(cfg)).returncode == 0
    run_dir = tmp_path / "runs" / "r"
    before = snapshot(run_dir)
    assert len(before["06_execute/arrays.npz"]) > 10_000
    line = one_line_error(synergy("run", str(cfg), "--force", preexec_fn=_fsize_limit(10_000)))
    assert line.startswith(f"synergy: error: cannot write {run_dir / '06_execute'}") and "File too large" in line
    assert snapshot(run_dir) == before
    assert not [p for p in run_dir.iterdir() if p.name.startswith(".")]


def test_an_unwritable_output_is_one_line_naming_the_path(tmp_path):
    blocker = tmp_path / "runs"
    blocker.write_text("a file where the output folder should be")
    line = one_line_error(synergy("run", str(write_config(tmp_path))))
    assert f"cannot create {blocker}" in line or f"cannot write {blocker}" in line


def _motion_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "motion"
    save_artifact(sample_artifacts()[0], folder, Provenance(stage="ingest", plugin="c3d", plugin_version="1"))
    return folder


@pytest.mark.parametrize("case", ["missing fields", "string rate", "a list", "deep nesting"])
def test_cli_malformed_meta_is_one_line_naming_the_file(tmp_path, case):
    folder = _motion_folder(tmp_path)
    _break_meta(folder, case)
    line = one_line_error(synergy("retarget", str(folder), "--plugin", "riley", "--out", str(tmp_path / "o")))
    assert str(folder / "meta.json") in line
    assert re.search(BAD_META[case][1], line), line
    assert not (tmp_path / "o").exists()


# Peak memory of the child itself: VmHWM belongs to the process's own address space (new at exec), whereas
# getrusage's ru_maxrss keeps the high-water mark of the pytest process it was forked from.
MEASURE = ("import re, sys\nfrom pipeline.cli import main\nrc = main(sys.argv[1:])\n"
           "hwm = re.search(r'VmHWM:\\s+(\\d+) kB', open('/proc/self/status').read()).group(1)\n"
           "print('maxrss_kb', hwm, file=sys.stderr)\nsys.exit(rc)\n")


@pytest.mark.parametrize("case", ["zip bomb", "lying header"])
def test_cli_hostile_npz_is_one_line_in_bounded_memory(tmp_path, case):
    folder = _motion_folder(tmp_path)
    if case == "zip bomb":
        write_zip_bomb(folder / "arrays.npz")
    else:
        with zipfile.ZipFile(folder / "arrays.npz", "w") as zf:
            zf.writestr("markers.npy", _npy((10**12,), bytes(64)))  # 8 TB by its header
    proc = subprocess.run([sys.executable, "-c", MEASURE, "retarget", str(folder), "--plugin", "riley", "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 2, proc.stderr
    error, rss = error_lines(proc.stderr)
    assert error.startswith(f"synergy: error: {folder / 'arrays.npz'}") and "Traceback" not in proc.stderr
    maxrss_mb = int(rss.split()[1]) / 1024
    assert maxrss_mb < 800, f"{maxrss_mb:.0f} MB: the loader read the hostile array"  # the arrays: 1.1 GB / 8 TB
    print(json.dumps({"case": case, "maxrss_mb": round(maxrss_mb)}))


def test_a_run_folder_planted_as_a_link_is_refused(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "config.toml").write_text("")  # looks like a run, but lies outside the output folder
    (tmp_path / "runs").mkdir()
    (tmp_path / "runs" / "r").symlink_to(elsewhere, target_is_directory=True)
    raw = {"run": {"name": "r", "output": str(tmp_path / "runs")},
           "execute": {"plugin": "mujoco", "duration": 0.1, "plot": False}}
    with pytest.raises(RunExistsError, match=r"runs/r is a link; a run writes only into a real folder"):
        Runner(parse_config(raw, get_registry()), force=True).run()
    assert sorted(p.name for p in elsewhere.iterdir()) == ["config.toml"]
