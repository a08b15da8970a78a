"""The local pool's warm forkserver (issue #24, :mod:`pipeline.batch.zygote`): its workers are forked with the
plugins, the robot and the retarget's lazy imports loaded by one short rehearsal, which leaves nothing behind, and
a bad batch is recorded there, never raised; what it loaded is frozen for the garbage collector before any worker
forks. (That a forked worker's artifacts are those of a fresh process:
``test_dask_gives_bit_identical_artifacts`` compares this pool's batch with Dask's spawned workers.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.batch import zygote
from pipeline.batch.executors import forks_warm_workers, parent_alive

from ..conftest import REPO, clip

CONFIG = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "c3d"},
          "retarget": {"plugin": "riley", "iterations": 1, "plot": False}}

_POOL = """
import json, os, sys
from pipeline.batch.executors import Task, run_local, start_local_pool
from tests.batch._helpers import zygote_probe

if __name__ == "__main__":
    sources, out, config = json.loads(sys.argv[1])
    pool = start_local_pool(2, config, sources)
    tasks = [Task(f"p{i}", "-", config, out) for i in range(2)]
    print(json.dumps({"pid": os.getpid(), "rows": list(run_local(tasks, zygote_probe, 2, pool=pool))}))
"""


@pytest.mark.skipif(not forks_warm_workers(), reason="the platform has no forkserver: the workers spawn")
def test_workers_fork_from_a_process_that_rehearsed_the_batch(tmp_path: Path) -> None:
    small, big = clip("cmu_basketball_dribble_shoot.c3d"), clip("cmu_135_02_karate_empi.c3d")
    (tmp_path / "tmp").mkdir()
    (tmp_path / "out").mkdir()
    env = {**{k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}, "TMPDIR": str(tmp_path / "tmp")}
    args = json.dumps([[str(big), str(small)], str(tmp_path / "out"), CONFIG])
    done = subprocess.run([sys.executable, "-c", _POOL, args], capture_output=True, text=True, cwd=REPO,
                          check=False, timeout=300, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    for row in report["rows"]:
        assert row["zygote"]["warmed"] and row["zygote"]["rehearsed"] == small.name, row  # the smallest clip
        assert "error" not in row["zygote"], row["zygote"]
        assert 0 < row["zygote"]["warm_cpu_s"] <= row["zygote"]["cpu_s"] and row["zygote"]["rehearsal_cpu_s"] > 0
        assert row["loaded"] == ["pinocchio", "mujoco", "numba", "pipeline.robot.ik"]  # before any task ran
        assert row["ppid"] != report["pid"]  # forked by the forkserver, not spawned by the batch
        # MuJoCo was imported without its OpenGL back end (no GLFW), and the workers' environment is the batch's
        assert row["zygote"]["mujoco_headless"] and not row["glfw"] and row["mujoco_gl"] is None, row
        # the forkserver froze what it loaded before forking: the worker's collections never walk it
        assert row["zygote"]["frozen"] > 10_000 and row["frozen"] > 10_000, row
    assert not list((tmp_path / "tmp").iterdir())  # the rehearsal's folder is gone
    assert not list((tmp_path / "out").iterdir())


def test_a_bad_spec_or_batch_is_recorded_never_raised(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(zygote, "REPORT", {"warmed": False})
    monkeypatch.delenv(zygote.ENV, raising=False)
    zygote.warm_from_env()  # no batch: nothing to do
    assert zygote.REPORT == {"warmed": False}
    monkeypatch.setenv(zygote.ENV, "not json")
    zygote.warm_from_env()
    assert zygote.ENV in zygote.REPORT["error"] and not zygote.REPORT["warmed"]
    monkeypatch.setattr(zygote, "REPORT", {"warmed": False})
    zygote.warm({**CONFIG, "run": {"robot": "no-such-robot"}}, [str(clip("cmu_basketball_dribble_shoot.c3d"))])
    assert "no-such-robot" in zygote.REPORT["error"] and zygote.REPORT["cpu_s"] > 0
    monkeypatch.setattr(zygote, "REPORT", {"warmed": False})
    zygote.warm(CONFIG, [str(tmp_path / "missing")])
    assert zygote.REPORT["warmed"] and "does not exist" in zygote.REPORT["error"]


def test_the_spec_round_trips_and_names_the_smallest_clip() -> None:
    sources = [str(clip("cmu_135_02_karate_empi.c3d")), str(clip("cmu_12_01_walk.bvh"))]
    batch = json.loads(zygote.spec(CONFIG, sources))
    assert batch == {"config": CONFIG, "sources": sources}
    assert zygote.smallest_clip(sources, CONFIG) == clip("cmu_12_01_walk.bvh").resolve()


def test_a_worker_watches_the_batch_process_not_its_forkserver() -> None:
    assert parent_alive(os.getppid()) and parent_alive(os.getpid())
    assert not parent_alive(-1) and not parent_alive(0)
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    assert not parent_alive(gone.pid)


_HEADLESS = """
import json, os, sys
from pipeline.batch.zygote import import_mujoco_headless
first = import_mujoco_headless()
print(json.dumps({"first": first, "again": import_mujoco_headless(), "glfw": "glfw" in sys.modules,
                  "mujoco": "mujoco" in sys.modules, "gl": os.environ.get("MUJOCO_GL")}))
"""


@pytest.mark.parametrize("gl", [None, "egl"])
def test_mujoco_is_imported_headless_unless_the_environment_names_a_back_end(gl: str | None) -> None:
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    if gl is not None:
        env["MUJOCO_GL"] = gl
    done = subprocess.run([sys.executable, "-c", _HEADLESS], capture_output=True, text=True, cwd=REPO, check=False,
                          timeout=120, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    got = json.loads(done.stdout)
    if gl is None:
        assert got == {"first": True, "again": False, "glfw": False, "mujoco": True, "gl": None}
    else:  # the user's choice is left alone, and nothing is imported
        assert got == {"first": False, "again": False, "glfw": False, "mujoco": False, "gl": "egl"}
