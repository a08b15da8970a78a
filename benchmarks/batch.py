"""Batch throughput with 1 and 2 workers (goal: ≥ 1.7× on 2 cores on a quiet machine), split into its costs.

The dataset is the 7 human clips of the repository (data/ and tests/data/), retargeted in full with one IK
iteration and no plots. Figures (issue #24):

* ``startup``: in a fresh interpreter, the main process's imports and plugin discovery (``import pipeline.batch``
  plus the registry), which ran before any worker started until #24 and now overlap the workers' own; and a
  pool's worker start-up (spawn + the same imports) measured to its first finished no-op task.
* ``throughput``: each worker count runs ``run_batch`` in a *fresh* interpreter (so the second run does not
  reuse the first's imports), timed end to end from the parent; the rows give the per-clip worker seconds.
* ``cost_model``: from the 1-worker rows, ``seconds = per_clip + per_frame · frames`` by least squares, the
  fixed part (wall − Σ clip seconds: start-up, dataset features, summary), and the 2-worker wall this model
  predicts (fixed + the longest-first schedule of the clips on 2 workers), so a measured speedup below the
  prediction is the machine's load, not the batch's structure.
* ``scheduling_overhead_per_clip``: the marginal cost of one more (no-op) task through a pool: (time of 1 + N
  tasks − time of 1 task) / N.

The 1-minute load average (``os.getloadavg``) is printed beside each timing: on a shared machine the speedup
means little without it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._data import HUMAN_CLIPS, REPO, clip

CONFIG: dict[str, Any] = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "c3d"},
                          "retarget": {"plugin": "riley", "iterations": 1, "plot": False}}
OVERHEAD_TASKS = 100

_STARTUP = """
import json, time
t0 = time.perf_counter()
import pipeline.batch
t1 = time.perf_counter()
from pipeline.batch.worker import registry_for
registry_for({})
print(json.dumps({"import_s": t1 - t0, "registry_s": time.perf_counter() - t1}))
"""

_BATCH = """
import json, sys
from pathlib import Path
from pipeline.batch import BatchOptions, run_batch
paths, config, out, workers = json.loads(sys.argv[1])
result = run_batch([Path(p) for p in paths], config, Path(out), BatchOptions(workers=workers, progress=False))
print(json.dumps({"rows": result.rows, "failed": len(result.failed), "seconds": result.seconds}))
"""


def _load() -> float:
    return round(os.getloadavg()[0], 2)


def noop(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    return {"clip": clip_id, "status": "ok"}


def with_registry(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None
                  ) -> dict[str, Any]:
    """A no-op task that first does a worker's imports (the plugin registry)."""
    from pipeline.batch.worker import registry_for

    registry_for(config)
    return {"clip": clip_id, "status": "ok"}


def _python(code: str, *args: str) -> tuple[dict[str, Any], float]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=REPO, check=True)
    wall = time.perf_counter() - start
    return json.loads(done.stdout.strip().splitlines()[-1]), wall


def _startup(out: Path) -> list[dict[str, Any]]:
    from pipeline.batch.executors import Task, run_local

    load = _load()
    main, wall = _python(_STARTUP)
    tasks = [Task(clip_id=f"w{i}", clip_path="-", config={}, out_dir=str(out)) for i in range(2)]
    start = time.perf_counter()
    assert sum(1 for _ in run_local(tasks, with_registry, 2)) == 2
    workers = time.perf_counter() - start
    return [{"benchmark": "batch", "figure": "startup", "main_import_s": round(main["import_s"], 3),
             "main_plugin_registry_s": round(main["registry_s"], 3), "main_interpreter_wall_s": round(wall, 3),
             "pool_of_2_ready_s": round(workers, 3), "load_1min": load, "load_after": _load()}]


def _throughput(workers: int, out: Path) -> dict[str, Any]:
    load = _load()
    args = json.dumps([[str(clip(name)) for name in HUMAN_CLIPS], CONFIG, str(out), workers])
    result, wall = _python(_BATCH, args)
    assert not result["failed"], result["rows"]
    rows = result["rows"]
    return {"benchmark": "batch", "figure": "throughput", "executor": "local", "workers": workers,
            "clips": len(rows), "frames": sum(r["frames"] for r in rows), "seconds": round(wall, 3),
            "clips_per_s": round(len(rows) / wall, 3), "worker_seconds": round(sum(r["seconds"] for r in rows), 3),
            "load_1min": load, "load_after": _load(), "rows": [(r["frames"], r["seconds"]) for r in rows]}


def _longest_first(seconds: list[float], workers: int) -> float:
    """Makespan of the clips on ``workers`` processes, each taking the longest clip left."""
    finish = [0.0] * workers
    for s in sorted(seconds, reverse=True):
        finish[finish.index(min(finish))] += s
    return max(finish)


def _cost_model(one: dict[str, Any], two: dict[str, Any]) -> dict[str, Any]:
    frames = np.array([f for f, _ in one["rows"]], dtype=float)
    secs = np.array([s for _, s in one["rows"]], dtype=float)
    per_frame, per_clip = np.polyfit(frames, secs, 1)
    fixed = one["seconds"] - float(secs.sum())
    predicted = fixed + _longest_first(secs.tolist(), 2)
    return {"benchmark": "batch", "figure": "cost_model", "per_clip_s": round(float(per_clip), 4),
            "per_frame_ms": round(1000 * float(per_frame), 4), "fixed_s": round(fixed, 3),
            "predicted_2_workers_s": round(predicted, 3), "predicted_speedup": round(one["seconds"] / predicted, 3),
            "measured_speedup": round(one["seconds"] / two["seconds"], 3), "goal": 1.7, "cores": os.cpu_count(),
            "load_1min": _load()}


def _overhead(executor: str, out: Path) -> dict[str, Any]:
    from pipeline.batch.executors import Task, run_dask, run_local

    def timed(n: int) -> float:
        tasks = [Task(clip_id=f"t{i}", clip_path="-", config={}, out_dir=str(out)) for i in range(n)]
        start = time.perf_counter()
        runs = run_dask(tasks, noop, 2) if executor == "dask" else run_local(tasks, noop, 2)
        assert sum(1 for _ in runs) == n
        return time.perf_counter() - start

    # slope between a small and a large batch of no-op tasks; each size's best of two runs, so that the
    # (variable) cluster start-up cancels instead of landing in the per-clip figure
    few = min(timed(OVERHEAD_TASKS) for _ in range(2))
    many = min(timed(5 * OVERHEAD_TASKS) for _ in range(2))
    one = timed(1)
    return {"benchmark": "batch", "figure": "scheduling_overhead_per_clip", "executor": executor, "workers": 2,
            "startup_s": round(one, 3), "ms_per_clip": round((many - few) / (4 * OVERHEAD_TASKS) * 1000, 3),
            "load_1min": _load()}


def run() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        rows += _startup(Path(tmp))
        one = _throughput(1, Path(tmp) / "w1")
        two = _throughput(2, Path(tmp) / "w2")
        rows += [one, two, _cost_model(one, two)]
        rows += [_overhead("local", Path(tmp)), _overhead("dask", Path(tmp))]
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    for row in run():
        print(results_line(row), flush=True)
