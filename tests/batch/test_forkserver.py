"""``synergy batch`` starts the local pool's forkserver first thing (issue #24, :mod:`pipeline.batch.forkserver`):
as soon as it has read the config and before it imports the batch's own modules, so that those imports run beside
the forkserver's warm-up; the module it does so with imports only the standard library, and the batch's environment
is as it was afterwards. Bad input still gives one line and exit 2. Checked in fresh interpreters, never timed (the
times are benchmarks/batch.py's)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomli_w

from pipeline.batch.forkserver import forks_warm_workers

from ..conftest import REPO, clip

CONFIG = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "c3d"},
          "retarget": {"plugin": "riley", "iterations": 1, "plot": False}, "batch": {"max_frames": 20}}

_LIGHT = """
import json, sys
import pipeline.batch.forkserver
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in ("numpy", "pipeline", "plugins", "scipy"))))
"""

_CLI = """
import json, os, sys
from multiprocessing import forkserver
from pipeline.cli import main

seen = []
ensure_running = forkserver.ensure_running
def spy():  # the real start, with what this process had imported by then
    seen.append({"driver": "pipeline.batch.driver" in sys.modules, "numpy": "numpy" in sys.modules,
                 "env": {k: os.environ.get(k) for k in ("SYNERGY_BATCH_ZYGOTE", "OMP_NUM_THREADS")}})
    ensure_running()
    seen[-1]["pid"] = forkserver._forkserver._forkserver_pid
forkserver.ensure_running = spy
code = main(sys.argv[1:])
print(json.dumps({"code": code, "seen": seen, "pid": forkserver._forkserver._forkserver_pid,
                  "env_after": {k: os.environ.get(k) for k in ("SYNERGY_BATCH_ZYGOTE", "OMP_NUM_THREADS")}}))
sys.exit(code)
"""


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("OMP_NUM_THREADS", "SYNERGY_BATCH_ZYGOTE")}


def test_the_module_that_starts_it_imports_no_numpy() -> None:
    done = subprocess.run([sys.executable, "-c", _LIGHT], capture_output=True, text=True, cwd=REPO, check=False,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    loaded = json.loads(done.stdout)
    assert not [m for m in loaded if m.split(".")[0] in ("numpy", "scipy", "plugins")], loaded
    assert [m for m in loaded if m.startswith("pipeline.batch")] == ["pipeline.batch", "pipeline.batch.forkserver"]


@pytest.mark.skipif(not forks_warm_workers(), reason="the platform has no forkserver: the workers spawn")
def test_synergy_batch_starts_the_forkserver_before_it_imports_the_batch(tmp_path: Path) -> None:
    config = tmp_path / "batch.toml"
    config.write_text(tomli_w.dumps(CONFIG))
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-c", _CLI, "batch", str(clip("cmu_basketball_dribble_shoot.c3d")),
                           "--config", str(config), "--out", str(out), "--workers", "1", "--json"],
                          capture_output=True, text=True, cwd=REPO, check=False, timeout=300, env=_env())
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    first = report["seen"][0]
    assert first["driver"] is False and first["numpy"] is False  # first thing, before the batch's modules
    assert first["env"]["OMP_NUM_THREADS"] == "1"  # the forkserver's environment: one BLAS thread
    assert json.loads(first["env"]["SYNERGY_BATCH_ZYGOTE"])["config"]["batch"] == {"max_frames": 20}
    assert report["env_after"] == {"SYNERGY_BATCH_ZYGOTE": None, "OMP_NUM_THREADS": None}  # restored
    # the batch ended its forkserver once the clips were back (BatchOptions.end_forkserver) and reaped it
    assert first["pid"] is not None and report["pid"] is None
    with pytest.raises(ProcessLookupError):
        os.kill(first["pid"], 0)
    batch = json.loads((out / "batch.json").read_text())
    assert batch["counts"] == {"ok": 1, "failed": 0, "not run": 0}
    assert batch["rows"][0]["frames"] == 20


def test_bad_input_is_still_one_line_and_exit_2(tmp_path: Path) -> None:
    config = tmp_path / "batch.toml"
    config.write_text(tomli_w.dumps(CONFIG))
    done = subprocess.run([sys.executable, "-m", "pipeline.cli", "batch", str(tmp_path / "nothing-here"),
                           "--config", str(config), "--out", str(tmp_path / "out")],
                          capture_output=True, text=True, cwd=REPO, check=False, timeout=300, env=_env())
    assert done.returncode == 2, done.stderr[-2000:]
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "nothing-here" in lines[0], done.stderr
    assert not (tmp_path / "out" / "clips").exists()


@pytest.mark.skipif(not forks_warm_workers(), reason="the platform has no forkserver: the workers spawn")
def test_bad_input_ends_the_forkserver_it_started_mid_warm_up(tmp_path: Path) -> None:
    """A source that does not exist is found after the forkserver started: the batch ends it (reaped, its pid
    cleared) rather than leaving it to finish its warm-up holding stdout and stderr; one line, exit 2."""
    config = tmp_path / "batch.toml"
    config.write_text(tomli_w.dumps(CONFIG))
    done = subprocess.run([sys.executable, "-c", _CLI, "batch", str(tmp_path / "nothing-here"),
                           "--config", str(config), "--out", str(tmp_path / "out"), "--workers", "1", "--json"],
                          capture_output=True, text=True, cwd=REPO, check=False, timeout=300, env=_env())
    assert done.returncode == 2, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["seen"]  # it was started (the pool's start asks again: a no-op while it runs)
    assert report["pid"] is None  # and ended before main returned
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "nothing-here" in lines[0], done.stderr


def test_stop_forkserver_without_one_is_a_no_op() -> None:
    code = "from pipeline.batch.forkserver import stop_forkserver; print(stop_forkserver())"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, check=False,
                          timeout=120, env=_env())
    assert done.returncode == 0 and done.stdout.strip() == "False", done.stderr
