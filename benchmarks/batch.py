"""Batch throughput with 1 and 2 workers (goal: ≥ 1.7× on 2 cores) and the scheduling overhead per clip.

The dataset is the 7 human clips of the repository (data/ and tests/data/), retargeted in full with one IK iteration and
no plots; both worker counts run in this same process, one after the other. The overhead per clip is
the marginal cost of one more (no-op) task through a pool: (time of 1 + N tasks − time of 1 task) / N.
"""

from __future__ import annotations

import os
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from benchmarks._data import HUMAN_CLIPS, clip
from pipeline.batch import BatchOptions, run_batch
from pipeline.batch.executors import Task, run_dask, run_local

CONFIG: dict[str, Any] = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "c3d"},
                          "retarget": {"plugin": "riley", "iterations": 1, "plot": False}}
OVERHEAD_TASKS = 100


def noop(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    return {"clip": clip_id, "status": "ok"}


def _throughput(workers: int, out: Path) -> dict[str, Any]:
    start = time.perf_counter()
    result = run_batch([clip(name) for name in HUMAN_CLIPS], CONFIG, out,
                       BatchOptions(workers=workers, progress=False))
    wall = time.perf_counter() - start
    assert not result.failed, result.failed
    return {"benchmark": "batch", "figure": "throughput", "executor": "local", "workers": workers,
            "clips": len(result.rows), "frames": sum(r["frames"] for r in result.rows), "seconds": round(wall, 3),
            "clips_per_s": round(len(result.rows) / wall, 3),
            "worker_seconds": round(sum(r["seconds"] for r in result.rows), 3)}


def _overhead(executor: str, out: Path) -> dict[str, Any]:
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
            "startup_s": round(one, 3), "ms_per_clip": round((many - few) / (4 * OVERHEAD_TASKS) * 1000, 3)}


def run() -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    with tempfile.TemporaryDirectory() as tmp:
        one = _throughput(1, Path(tmp) / "w1")
        two = _throughput(2, Path(tmp) / "w2")
        rows += [one, two, {"benchmark": "batch", "figure": "speedup_1_to_2_workers", "cores": os.cpu_count(),
                            "speedup": round(one["seconds"] / two["seconds"], 3), "goal": 1.7}]
        rows += [_overhead("local", Path(tmp)), _overhead("dask", Path(tmp))]
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    for row in run():
        print(results_line(row), flush=True)
