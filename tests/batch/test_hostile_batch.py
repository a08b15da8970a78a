"""A batch under hostile input and hard kills: safe clip names, stale temporaries swept, locked folders
refused, and pool workers that die with their parent (issue #16)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pipeline.batch import find_clips, run_batch
from pipeline.batch.clips import safe_clip_id
from pipeline.batch.driver import sweep_stale
from pipeline.errors import RunBusyError
from pipeline.locks import folder_lock
from pipeline.plugins import get_registry

from ..conftest import REPO

TRC = REPO / "data" / "addbiomech_subject4_squats1.trc"


@pytest.mark.parametrize(("text", "clip_id"), [("..", "clip"), ("...", "clip"), (".hidden", "hidden"),
                                               ("a/../b", "a_.._b"), ("-x-", "x"), ("walk 01", "walk_01")])
def test_clip_ids_are_plain_folder_names(text, clip_id):
    assert safe_clip_id(text) == clip_id


def test_a_clip_named_dot_dot_stays_inside_the_clips_folder(tmp_path):
    clip = tmp_path / "data" / "...trc"
    clip.parent.mkdir()
    shutil.copy(TRC, clip)
    [found] = find_clips([clip], get_registry())
    out = tmp_path / "batch"
    run_dir = (out / "clips" / found.id).resolve()
    assert found.id == "clip" and run_dir.parent == (out / "clips").resolve()


def test_a_resume_sweeps_stale_temporaries_and_refuses_a_folder_a_live_worker_holds(tmp_path):
    out = tmp_path / "batch"
    clip_dir = out / "clips" / "walk"
    (clip_dir / ".02_retarget.tmp-dask1").mkdir(parents=True)
    (clip_dir / ".manifest.json.tmp-77").write_text("{")
    (out / ".summary.csv.tmp-3").write_text("")
    (clip_dir / "01_ingest").mkdir()
    sweep_stale(out)
    assert sorted(p.name for p in out.rglob("*")) == ["01_ingest", "clips", "walk"]
    (clip_dir / ".01_ingest.tmp-live").mkdir()
    with folder_lock(clip_dir / ".lock", wait=False, what="clip"), \
            pytest.raises(RunBusyError, match=rf"clip run folder {clip_dir} is being written by another synergy "
                                              rf"process \(pid {os.getpid()}\)"):
        sweep_stale(out)
    assert (clip_dir / ".01_ingest.tmp-live").is_dir()  # a live writer's temporary is left alone


def test_a_second_batch_on_a_locked_batch_folder_is_refused(tmp_path):
    out = tmp_path / "batch"
    out.mkdir()
    config = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "trc"}, "retarget": {"plugin": "riley"}}
    with folder_lock(out / ".lock", wait=False, what="batch"), \
            pytest.raises(RunBusyError, match=rf"batch folder {out} is being written by another synergy process"):
        run_batch([TRC], config, out)


PARENT = ("import sys\nfrom pipeline.batch.executors import Task, run_local\nfrom tests.batch._orphans import sleeper\n"
          "tasks = [Task(clip_id=f'c{i}', clip_path='x', config={}, out_dir=sys.argv[1]) for i in range(2)]\n"
          "list(run_local(tasks, sleeper, 2))\n")
# the batch's own pool: workers forked by its warm forkserver (their parent is the forkserver, not the batch)
PARENT_FORKED = ("import sys\nfrom pipeline.batch.executors import Task, run_local, start_local_pool\n"
                 "from tests.batch._orphans import sleeper\n"
                 "if __name__ == '__main__':\n"
                 "    out = sys.argv[1]\n"
                 "    tasks = [Task(clip_id=f'c{i}', clip_path='x', config={}, out_dir=out) for i in range(2)]\n"
                 "    list(run_local(tasks, sleeper, 2, pool=start_local_pool(2, {}, [])))\n")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state != "Z"  # a zombie has exited: only its exit status waits to be collected


def _ppid(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _wait_for(predicate, limit: float = 60.0) -> bool:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.1)
    return predicate()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads process states from /proc (Linux)")
@pytest.mark.parametrize("script", [PARENT, PARENT_FORKED], ids=["spawned", "forked"])
def test_pool_workers_die_when_the_batch_parent_is_killed(tmp_path, script):
    parent = subprocess.Popen([sys.executable, "-c", script, str(tmp_path)], cwd=REPO)
    pids: list[int] = []
    try:
        assert _wait_for(lambda: len(list(tmp_path.glob("c*.pid"))) == 2), "the workers never started"
        pids = [int(p.read_text()) for p in sorted(tmp_path.glob("c*.pid"))]
        assert all(_alive(pid) for pid in pids)
        # the forked workers' forkserver goes too
        pids += {_ppid(pid) for pid in pids} - {parent.pid}
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        assert _wait_for(lambda: not any(_alive(pid) for pid in pids)), "orphaned workers kept running"
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        for pid in pids:
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)


def test_the_watchdog_ends_a_worker_whose_parent_is_gone():
    code = ("import time\nfrom pipeline.batch.executors import die_with_parent\n"
            "die_with_parent(parent=-1, interval=0.01)\ntime.sleep(60)\nraise SystemExit(0)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=REPO, timeout=120)
    assert proc.returncode == 1


@pytest.mark.parametrize("text", ["[" * 100_000 + "]" * 100_000, "[1, 2]", '{"row": 3}', "not json"])
def test_a_hostile_manifest_means_the_clip_is_redone(tmp_path, text):
    from pipeline.batch.worker import MANIFEST, read_manifest

    (tmp_path / MANIFEST).write_text(text)
    assert read_manifest(tmp_path) is None
