"""Batch throughput with 1 and 2 workers (goal: ≥ 1.7× on 2 cores on a quiet machine), split into its costs.

``python -m benchmarks.batch`` prints every figure as a JSON line (about 2–3 minutes on a quiet 2-core machine).
The dataset is the 7 human clips of the repository (data/ and tests/data/), retargeted in full with one IK
iteration and no plots; the dataset step fits the default features (``pca``) over them. Figures (issue #24):

* ``startup``: in a fresh interpreter, the main process's imports and plugin discovery (``import pipeline.batch``
  plus the registry), and which heavy libraries it has loaded then (none: the workers import their own); once
  compiling the checkout's modules from source (as this environment does when it forbids bytecode) and once
  with a bytecode cache. Then a pool's worker start-up (spawn + the same imports) to its first finished task.
* ``throughput``: for the local pool and for Dask's ``LocalCluster``, 1 and 2 workers, each run of ``run_batch``
  in a *fresh* interpreter (no reuse of an earlier run's imports), timed end to end from the parent, with
  :attr:`~pipeline.batch.driver.BatchResult.phases` (the main process's start-up until the clips are handed
  over, the longest-first schedule, the clips, the dataset step, the summary), the heavy libraries the main
  process had loaded when it handed the clips over, and Σ of the per-clip worker seconds.
* ``scaling``: 1 → 2 workers for each executor: end to end and for the clips phase alone (the part that runs on
  the workers; start-up and the dataset step run once in the main process whatever the worker count).
* ``cost_model``: from the 1-worker local rows, ``seconds = per_clip + per_frame · frames`` by least squares, the
  fixed part (wall − Σ clip seconds: start-up, dataset step, summary), and the 2-worker wall this model predicts
  (fixed + the clips on 2 workers longest first, as both executors schedule them; also in path order, the
  order before that schedule, and without the fixed part): a measured speedup below the prediction is the
  machine's load, the prediction below 1.7 is the batch's structure (Amdahl: the serial part; and which clips
  share a worker).
* ``scheduling_overhead_per_clip``: the marginal cost of one more (no-op) task through a pool: (time of N2 − time
  of N1 tasks) / (N2 − N1).

Every run is done with a bytecode cache (``PYTHONPYCACHEPREFIX`` in a temporary folder, filled by a small
warm-up batch first; ``PYTHONDONTWRITEBYTECODE`` dropped), as an installed package starts; the ``startup`` row
also shows the cost without it. Each row carries the 1-minute load average (``os.getloadavg``) before and after
its measurement: on a shared machine the speedup means little without it.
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
HEAVY = ("mujoco", "pinocchio", "scipy", "sklearn", "matplotlib", "numba", "dask", "distributed", "torch")
OVERHEAD_TASKS = {"local": (50, 250), "dask": (40, 200)}

_STARTUP = """
import json, sys, time
t0 = time.perf_counter()
import pipeline.batch
t1 = time.perf_counter()
from pipeline.batch.worker import registry_for
registry_for({})
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(json.loads(sys.argv[1])))
print(json.dumps({"import_s": t1 - t0, "registry_s": time.perf_counter() - t1, "heavy": heavy}))
"""

_BATCH = """
import json, sys
from pathlib import Path
import pipeline.batch.driver as driver
from pipeline.batch import BatchOptions, run_batch

paths, config, out, workers, executor, heavy = json.loads(sys.argv[1])
seen = {}
def handed_over(run):
    def wrapped(*args, **kwargs):
        seen["heavy"] = sorted({m.split(".")[0] for m in sys.modules} & set(heavy))
        return run(*args, **kwargs)
    return wrapped
driver.run_local, driver.run_dask = handed_over(driver.run_local), handed_over(driver.run_dask)
if __name__ == "__main__":
    options = BatchOptions(executor=executor, workers=workers, progress=False)
    result = run_batch([Path(p) for p in paths], config, Path(out), options)
    print(json.dumps({"rows": result.rows, "failed": len(result.failed), "seconds": result.seconds,
                      "phases": result.phases, "dataset": result.dataset.get("status"),
                      "main_heavy_at_handover": seen.get("heavy")}))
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


def _env(cache: Path | None) -> dict[str, str]:
    """This environment, with a bytecode cache in ``cache`` (None: as it is)."""
    env = dict(os.environ)
    if cache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(cache)
    return env


def _python(code: str, *args: str, env: dict[str, str]) -> tuple[dict[str, Any], float]:
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=REPO,
                          check=False, env=env)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"benchmark child failed ({done.returncode}): {done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1]), wall


def _startup(out: Path, cache: Path) -> dict[str, Any]:
    from pipeline.batch.executors import Task, run_local

    load = _load()
    row: dict[str, Any] = {"benchmark": "batch", "figure": "startup", "load_before": load}
    for label, env in (("source", _env(None)), ("bytecode_cached", _env(cache))):
        main, wall = _python(_STARTUP, json.dumps(HEAVY), env=env)
        row.update({f"main_import_s_{label}": round(main["import_s"], 3),
                    f"main_plugin_registry_s_{label}": round(main["registry_s"], 3),
                    f"main_interpreter_wall_s_{label}": round(wall, 3)})
        row["main_heavy_imports"] = main["heavy"]
    tasks = [Task(clip_id=f"w{i}", clip_path="-", config={}, out_dir=str(out)) for i in range(2)]
    start = time.perf_counter()
    assert sum(1 for _ in run_local(tasks, with_registry, 2)) == 2
    row["pool_of_2_ready_s"] = round(time.perf_counter() - start, 3)
    row["load_after"] = _load()
    return row


def _throughput(executor: str, workers: int, out: Path, cache: Path, paths: list[str],
                config: Mapping[str, Any] = CONFIG) -> dict[str, Any]:
    load = _load()
    args = json.dumps([paths, dict(config), str(out), workers, executor, HEAVY])
    result, wall = _python(_BATCH, args, env=_env(cache))
    assert not result["failed"], result["rows"]
    rows = result["rows"]
    return {"benchmark": "batch", "figure": "throughput", "executor": executor, "workers": workers,
            "clips": len(rows), "frames": sum(r["frames"] for r in rows), "seconds": round(wall, 3),
            "clips_per_s": round(len(rows) / wall, 3),
            "phases_s": {k: round(v, 3) for k, v in result["phases"].items()},
            "worker_seconds": round(sum(r["seconds"] for r in rows), 3), "dataset": result["dataset"],
            "main_heavy_at_handover": result["main_heavy_at_handover"], "load_before": load, "load_after": _load(),
            "rows": [(r["frames"], r["seconds"]) for r in rows]}


def _scaling(one: dict[str, Any], two: dict[str, Any]) -> dict[str, Any]:
    return {"benchmark": "batch", "figure": "scaling", "executor": one["executor"], "workers": "1 -> 2",
            "speedup": round(one["seconds"] / two["seconds"], 3),
            "clips_phase_speedup": round(one["phases_s"]["clips"] / two["phases_s"]["clips"], 3), "goal": 1.7,
            "serial_s_1_worker": round(one["seconds"] - one["phases_s"]["clips"], 3), "cores": os.cpu_count(),
            "load_before": one["load_before"], "load_after": two["load_after"]}


def _longest_first(seconds: list[float], workers: int) -> float:
    """Makespan of the clips on ``workers`` processes, each taking the longest clip left."""
    finish = [0.0] * workers
    for s in sorted(seconds, reverse=True):
        finish[finish.index(min(finish))] += s
    return max(finish)


def _in_order(seconds: list[float], workers: int) -> float:
    """Makespan of the clips on ``workers`` processes, each taking the next clip in the order given."""
    finish = [0.0] * workers
    for s in seconds:
        finish[finish.index(min(finish))] += s
    return max(finish)


def _cost_model(one: dict[str, Any], two: dict[str, Any]) -> dict[str, Any]:
    frames = np.array([f for f, _ in one["rows"]], dtype=float)
    secs = np.array([s for _, s in one["rows"]], dtype=float)  # 1 worker: the rows come in path order
    per_frame, per_clip = np.polyfit(frames, secs, 1)
    fixed = one["seconds"] - float(secs.sum())
    predicted = fixed + _longest_first(secs.tolist(), 2)  # the batch's schedule with 2 workers
    return {"benchmark": "batch", "figure": "cost_model", "executor": one["executor"],
            "per_clip_s": round(float(per_clip), 4), "per_frame_ms": round(1000 * float(per_frame), 4),
            "fixed_s": round(fixed, 3), "predicted_2_workers_s": round(predicted, 3),
            "predicted_speedup": round(one["seconds"] / predicted, 3),
            "predicted_speedup_in_path_order": round(one["seconds"] / (fixed + _in_order(secs.tolist(), 2)), 3),
            "predicted_speedup_no_fixed_part": round(float(secs.sum()) / _longest_first(secs.tolist(), 2), 3),
            "measured_speedup": round(one["seconds"] / two["seconds"], 3), "goal": 1.7, "cores": os.cpu_count(),
            "load_before": one["load_before"], "load_after": two["load_after"]}


def _overhead(executor: str, out: Path) -> dict[str, Any]:
    from pipeline.batch.executors import Task, run_dask, run_local

    def timed(n: int) -> float:
        tasks = [Task(clip_id=f"t{i}", clip_path="-", config={}, out_dir=str(out)) for i in range(n)]
        start = time.perf_counter()
        runs = run_dask(tasks, noop, 2) if executor == "dask" else run_local(tasks, noop, 2)
        assert sum(1 for _ in runs) == n
        return time.perf_counter() - start

    load = _load()
    few_n, many_n = OVERHEAD_TASKS[executor]
    one = timed(1)
    few, many = timed(few_n), timed(many_n)
    return {"benchmark": "batch", "figure": "scheduling_overhead_per_clip", "executor": executor, "workers": 2,
            "startup_s": round(one, 3), "ms_per_clip": round((many - few) / (many_n - few_n) * 1000, 3),
            "load_before": load, "load_after": _load()}


def run() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    paths = [str(clip(name)) for name in HUMAN_CLIPS]
    with tempfile.TemporaryDirectory() as tmp:
        root, cache = Path(tmp), Path(tmp) / "pycache"
        # fill the bytecode cache (the main process's, the workers' and the dataset step's modules; a Dask batch
        # imports what a local one does, and Dask)
        _throughput("dask", 1, root / "warm", cache, paths[:2], {**CONFIG, "batch": {"max_frames": 10}})
        rows.append(_startup(root, cache))
        for executor in ("local", "dask"):
            one = _throughput(executor, 1, root / f"{executor}1", cache, paths)
            two = _throughput(executor, 2, root / f"{executor}2", cache, paths)
            rows += [one, two, _scaling(one, two)]
            if executor == "local":
                rows.append(_cost_model(one, two))
        rows += [_overhead("local", root), _overhead("dask", root)]
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    for row in run():
        print(results_line(row), flush=True)
