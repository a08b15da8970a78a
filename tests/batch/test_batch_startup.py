"""The batch's main process imports only what it needs (issue #24): finding the clips, checking the config and
handing the clips to the workers load neither MuJoCo nor Pinocchio; the workers import their own. Counted in a
fresh interpreter, never timed (the times are benchmarks/batch.py's)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from ..conftest import REPO, clip

HEAVY = ("mujoco", "pinocchio", "scipy", "sklearn", "numba", "matplotlib", "dask", "distributed", "torch")

_PROBE = """
import json, os, sys
from pathlib import Path
from pipeline.batch import BatchOptions, run_batch

paths, out, heavy = json.loads(sys.argv[1])
config = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "c3d"},
          "retarget": {"plugin": "riley", "iterations": 1, "plot": False}, "batch": {"max_frames": 20}}
result = run_batch([Path(p) for p in paths], config, Path(out), BatchOptions(workers=1, limit=1, progress=False))
print(json.dumps({"rows": [{k: r.get(k) for k in ("clip", "status", "error", "frames", "worker_pid")}
                           for r in result.rows], "pid": os.getpid(), "dataset": result.dataset.get("status"),
                  "heavy": sorted({m.split(".")[0] for m in sys.modules} & set(heavy))}))
"""


def test_the_main_process_of_a_batch_imports_no_physics_or_kinematics_library(tmp_path: Path) -> None:
    """One clip runs for real in a worker (ingest and retarget import Pinocchio there), the second is left
    'not run' by the limit, so the dataset step (which fits features in the main process) is skipped: what the
    main process imported is then its own start-up, the clip checks, the scheduling and the summary."""
    paths = [str(clip("cmu_85_02_jumptwist.c3d")), str(clip("cmu_12_01_walk.bvh"))]
    done = subprocess.run([sys.executable, "-c", _PROBE, json.dumps([paths, str(tmp_path / "batch"), HEAVY])],
                          capture_output=True, text=True, cwd=REPO, check=False, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    rows = sorted(report["rows"], key=lambda r: r["status"])
    assert [r["status"] for r in rows] == ["not run", "ok"], rows
    assert rows[1]["frames"] > 0 and rows[1]["worker_pid"] != report["pid"]  # retargeted in a worker
    assert report["dataset"] == "skipped"
    assert report["heavy"] == []


_WARM = """
import json, sys
from pipeline.batch.worker import warm_worker
from pipeline.robot import model

warm_worker({"run": {"robot": "no-such-robot"}})  # a bad config is left for the clips to report
cold = {"pinocchio": "pinocchio" in sys.modules, "robots": model._load_cached.cache_info().currsize}
warm_worker({"run": {"robot": "kid"}})
print(json.dumps({"cold": cold, "pinocchio": "pinocchio" in sys.modules,
                  "robots": model._load_cached.cache_info().currsize}))
"""


def test_a_pool_worker_warms_up_with_the_plugins_and_the_runs_robot() -> None:
    done = subprocess.run([sys.executable, "-c", _WARM], capture_output=True, text=True, cwd=REPO, check=False,
                          timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["cold"]["robots"] == 0
    assert report["pinocchio"] and report["robots"] == 1
