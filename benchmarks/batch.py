"""Batch throughput with 1 and 2 workers (goal: ≥ 1.7× on 2 cores on a quiet machine), split into its costs.

``python -m benchmarks.batch`` prints every figure as a JSON line (about 2–3 minutes on a quiet 2-core machine;
``python -m benchmarks.batch local copies=1,3`` about 2 minutes, 7 at load 9).
The dataset is the 7 human clips of the repository (data/ and tests/data/), retargeted in full with one IK
iteration and no plots; the dataset step fits the default features (``pca``) over them. Figures (issue #24):

* ``startup``: in a fresh interpreter, the main process's imports and plugin discovery (``import pipeline.batch``
  plus the registry), and which heavy libraries it has loaded then (none: the workers import their own); once
  compiling the checkout's modules from source (as this environment does when it forbids bytecode) and once
  with a bytecode cache. Then the batch's local pool of 2 to their first finished tasks: its forkserver's warm-up
  (:mod:`pipeline.batch.zygote`: imports, robot, a rehearsal retarget) and the 2 workers forked from it.
* ``throughput``: for the local pool and for Dask's ``LocalCluster``, 1 and 2 workers, each run of ``run_batch``
  in a *fresh* interpreter (no reuse of an earlier run's imports), timed end to end from the parent, with
  :attr:`~pipeline.batch.driver.BatchResult.phases` (the main process's start-up until the clips are handed
  over, the largest-first schedule, the clips, the dataset step, the summary), the heavy libraries the main
  process had loaded when it handed the clips over (the dataset warm-up's thread may have imported its own by
  then: scikit-learn, SciPy, Matplotlib), Σ of the per-clip worker seconds, and the ``teardown``: the forkserver's
  stop (wall and CPU; 0 since the batch ends it itself as the clips are back, as ``synergy batch`` does,
  ``BatchOptions.end_forkserver``, and reaps it, so that its CPU is the child's) and the child's exit after its last
  line (wall, and CPU: what the benchmark reaped less what the child had counted by then). The child ends as
  ``synergy batch`` does, without the final garbage collections (:mod:`pipeline.batch.teardown`).
* ``scaling``: 1 → 2 workers for each executor: end to end and for the clips phase alone (the part that runs on
  the workers; start-up and the dataset step run once in the main process whatever the worker count).
* ``parts``: the CPU time of each part of a batch (:class:`benchmarks._batch_model.BatchParts`), which hardly depends
  on the machine's load: the batch process's preamble, start-up, summary and teardown and each clip's CPU time
  (from the 1-worker local run), the pool's forkserver warm-up and a forked worker's start (in a fresh pool), each
  clip's bytes, and the dataset step in fresh interpreters over that run's clips, cold (as it ran before the
  warm-up) and after the warm-up (on the made-up trajectory, as the batch starts it), with the warm-up's own CPU
  time.
* ``cost_model``: the wall time these parts predict on a quiet machine for 1 and 2 workers
  (:func:`benchmarks._batch_model.predict`), the predicted speedup (as it was without the warm-up, and for the same
  clips 2, 4 and 8 times over: how far the fixed start-up and dataset step amortise), beside the measured ones and
  their ratio, and what no schedule of the same parts can beat with 2 workers (:func:`benchmarks._batch_model.bound`:
  ``bound_2_workers_s``, ``bound_speedup``) and, in ``for_goal`` (:func:`benchmarks._batch_model.for_goal`), what
  the goal needs of these parts; ``tail_2_workers`` (:func:`benchmarks._batch_model.tail`): the warm-up's CPU left
  as the clips start against the idle worker time of the clips' tail, and the clips' wall time with the warm-up
  beside them (as the batch runs it) or paused until fewer clips run than cores;
  a measured figure counts only when both runs were quiet (``quiet``, see
  :mod:`benchmarks._load`); otherwise the row says the quiet measurement is missing.
* ``import_costs``: where the serial start-up and the warm-up go, in CPU s in a fresh interpreter (bytecode cache
  on, each step's marginal cost after the ones before it): the forkserver's steps in its order (MuJoCo without its
  OpenGL back end, :func:`pipeline.batch.zygote.import_mujoco_headless`; the plugin registry, the robot with
  Pinocchio, numba, SciPy's linalg, which numba imports for its BLAS check as it loads a kernel, the IK package,
  the first rehearsal retarget, which loads numba's cached kernels, each listed with its CPU time in
  ``rehearsal_kernels_s`` (the first holds numba's one-off target set-up), and a second one: the rehearsal's own
  work), the heavy libraries and SciPy modules a worker then holds, then the dataset warm-up's steps (SciPy's
  stats, which scikit-learn imports, scikit-learn's decomposition, Matplotlib's figure and pyplot, the features
  plugin's plot module). Every one of them is used by the work that follows (the workers load no scikit-learn,
  Matplotlib or SciPy's ndimage): they are costs to amortise, not waste.
* ``startup_vs`` (only with ``startup_vs=CHECKOUT [rounds=N]``, :func:`startup_vs`): this checkout's forkserver
  warm-up, a fork and the batch process's serial preamble beside another checkout's (the code before a change),
  measured in turn in fresh interpreters so that both see the same load, medians of N rounds: a change's effect on
  the start-up in CPU s on a shared machine.
* ``scheduling_overhead_per_clip``: the marginal cost of one more (no-op) task through a pool: (time of N2 − time
  of N1 tasks) / (N2 − N1).

Every run is done with a bytecode cache (``PYTHONPYCACHEPREFIX`` in a temporary folder, filled by a small
warm-up batch first; ``PYTHONDONTWRITEBYTECODE`` dropped), as an installed package starts; the ``startup`` row
also shows the cost without it. Each measured row carries the 1-minute load average before and after it, the cores'
worth of CPU other processes used during it and whether it was ``quiet`` (:mod:`benchmarks._load`): on a shared
machine a wall time or a speedup means little without them. A throughput run first waits (at most 2 minutes,
``settled_s``) for the load average to fall under the quiet threshold (:func:`benchmarks._load.settle`): the run
before it, not other work, had held it there (until then the 21-input rows were "not quiet" by their own
predecessor's load, others' CPU at 0.01-0.03 cores).

A larger dataset, measured (not projected): ``copies=1,3`` runs the throughput, scaling, parts and cost-model rows
once per K listed, K = 1 being the 7 shared clips (the headline figure) and K > 1 a dataset of K copies of each
(:func:`copied_clips`: 7·K distinct inputs, every row labelled ``copies`` and ``data``). The copies are
byte-identical files under distinct names, which is honest here because the batch neither dedupes nor caches
across clips by content: a clip is reused only from its own run folder (named by its id), when that folder's
manifest holds the clip's SHA-256 and config hash (:func:`pipeline.batch.worker.is_done`), and the copies' ids
differ (``copy1-<stem>``, ``copy2-<stem>``, ...), so each copy is read, retargeted and fitted in full, as K
different clips of the same lengths would be (tests/batch/test_copies.py checks it on a real batch).

``python -m benchmarks.batch [local] [dask] [max_frames=N] [copies=K[,K...]]`` measures the executors named
(default both) on the datasets named (default ``copies=1``); with ``max_frames`` every clip is cut to its first
N frames (a quick check of the benchmark, not its figures).
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing.forkserver
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks._batch_model import BatchParts, bound, for_goal, predict, tail
from benchmarks._data import HUMAN_CLIPS, REPO, clip
from benchmarks._load import cores, open_window, settle
from pipeline.batch.clips import clip_bytes

CONFIG: dict[str, Any] = {"run": {"robot": "hoap2"}, "ingest": {"plugin": "c3d"},
                          "retarget": {"plugin": "riley", "iterations": 1, "plot": False}}
HEAVY = ("mujoco", "pinocchio", "scipy", "sklearn", "matplotlib", "numba", "dask", "distributed", "torch")
OVERHEAD_TASKS = {"local": (50, 250), "dask": (40, 200)}
DATASET_TIMES = (2, 4, 8)
"""The cost model also predicts the speedup of a dataset of the same clips this many times over (not measured)."""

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
import json, os, resource, sys, time
from pathlib import Path
from pipeline.batch.forkserver import start_forkserver
from pipeline.batch.teardown import freeze_at_exit

paths, config, out, workers, executor, heavy = json.loads(sys.argv[1])
freeze_at_exit()  # as synergy batch does (pipeline.batch.cli), first thing
if executor == "local":
    start_forkserver(config, paths)  # as synergy batch does: before it imports the batch's modules
preamble_cpu = time.process_time()
import pipeline.batch.driver as driver
from pipeline.batch import BatchOptions, run_batch
seen = {}
def handed_over(run):
    def wrapped(*args, **kwargs):
        seen["heavy"] = sorted({m.split(".")[0] for m in sys.modules} & set(heavy))
        return run(*args, **kwargs)
    return wrapped
driver.run_local, driver.run_dask = handed_over(driver.run_local), handed_over(driver.run_dask)

def cpu_of(pid):
    text = Path(f"/proc/{pid}/stat").read_text()
    return sum(int(v) for v in text[text.rindex(")") + 2:].split()[11:15]) / os.sysconf("SC_CLK_TCK")

if __name__ == "__main__":
    options = BatchOptions(executor=executor, workers=workers, progress=False, end_forkserver=True)  # as synergy batch
    imports_cpu = time.process_time() - preamble_cpu
    result = run_batch([Path(p) for p in paths], config, Path(out), options)
    # End the local pool's forkserver and reap it where the batch left it running (it ends it itself with
    # end_forkserver), so its CPU and its workers' (it reaps them) are this child's, counted by the benchmark's load
    # window; left to exit on its own, it is an orphan nobody accounts for.
    import multiprocessing.forkserver as forkserver
    stop = {"wall_s": 0.0, "cpu_s": 0.0}
    pid = getattr(forkserver._forkserver, "_forkserver_pid", None)
    if pid is not None:
        before, reaped, wall = cpu_of(pid), resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        forkserver._forkserver._stop()
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        stop = {"wall_s": time.perf_counter() - wall,
                "cpu_s": after.ru_utime + after.ru_stime - reaped.ru_utime - reaped.ru_stime - before}
    reaped, me = resource.getrusage(resource.RUSAGE_CHILDREN), resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"rows": result.rows, "failed": len(result.failed), "seconds": result.seconds,
                      "phases": result.phases, "phases_cpu": result.phases_cpu, "warmup": result.warmup,
                      "preamble_cpu": preamble_cpu, "imports_cpu": imports_cpu,
                      "dataset": result.dataset.get("status"),
                      "main_heavy_at_handover": seen.get("heavy"), "forkserver_stop": stop,
                      "cpu_at_end": me.ru_utime + me.ru_stime + reaped.ru_utime + reaped.ru_stime,
                      "printed_at": time.time()}), flush=True)
"""


_DATASET = """
import json, sys, time
from pathlib import Path
from pipeline.batch.dataset import DatasetWarmup, dataset_features
from pipeline.batch.worker import registry_for

rows, config, out, warm = json.loads(sys.argv[1])
registry_for(config)  # the batch's main process has its registry before the clips are handed over
report = None
if warm:
    warmup = DatasetWarmup(config, Path(out))
    warmup.start_early()  # as the batch starts it: on the made-up trajectory
    report = warmup.wait()
    warmup.finish()
cpu = time.process_time()
status = dataset_features(rows, config, Path(out))["status"]
print(json.dumps({"cpu": time.process_time() - cpu, "status": status, "warmup": report}))
"""


def worker_ready_cpu(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None
                     ) -> dict[str, Any]:
    """A forked pool worker's start: its CPU time from the fork to its first task, and the report of the
    forkserver it was forked from (:data:`pipeline.batch.zygote.REPORT`: ``cpu_s`` from its start to warm)."""
    from pipeline.batch import zygote

    return {"clip": clip_id, "status": "ok", "cpu": time.process_time(), "zygote": dict(zygote.REPORT)}


def noop(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    return {"clip": clip_id, "status": "ok"}


def with_registry(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None
                  ) -> dict[str, Any]:
    """A no-op task that first does a worker's imports (the plugin registry)."""
    from pipeline.batch.worker import registry_for

    registry_for(config)
    return {"clip": clip_id, "status": "ok"}


def copied_clips(paths: Sequence[str | Path], copies: int, folder: Path) -> list[str]:
    """The batch sources of a dataset of ``copies`` copies of each clip in ``paths``: ``[str(folder)]``, holding
    ``copy<i>/<name>`` for i = 1..copies (byte-identical copies, so the batch names them ``copy<i>-<stem>``; why
    this is honest: the module docstring); ``copies`` 1: ``paths`` as they are."""
    if copies < 1:
        raise ValueError(f"copies must be at least 1, got {copies}")
    if copies == 1:
        return [str(p) for p in paths]
    for i in range(1, copies + 1):
        (folder / f"copy{i}").mkdir(parents=True, exist_ok=True)
        for path in map(Path, paths):
            shutil.copyfile(path, folder / f"copy{i}" / path.name)
    return [str(folder)]


def dataset_label(copies: int, clips: int) -> str:
    """The ``data`` field of a row measured on ``copies`` copies of ``clips`` clips."""
    return (f"the {clips} shared clips (headline)" if copies == 1
            else f"the {clips} shared clips x{copies}: {clips * copies} inputs, byte-identical copies, distinct names")


def _env(cache: Path | None) -> dict[str, str]:
    """This environment, with a bytecode cache in ``cache`` (None: as it is)."""
    env = dict(os.environ)
    if cache is not None:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(cache)
    return env


@dataclasses.dataclass(frozen=True)
class Child:
    """A benchmark child's last JSON line, its wall time from launch to exit, its CPU time with everything it reaped
    (``resource.RUSAGE_CHILDREN`` of this process across it: it is the only child then) and when it ended."""

    result: dict[str, Any]
    wall: float
    cpu: float
    ended_at: float


def _child(code: str, *args: str, env: dict[str, str], cwd: Path = REPO) -> Child:
    before, start = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, cwd=cwd,
                          check=False, env=env)
    wall, ended_at, after = time.perf_counter() - start, time.time(), resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(f"benchmark child failed ({done.returncode}): {done.stderr[-3000:]}")
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    return Child(json.loads(done.stdout.strip().splitlines()[-1]), wall, cpu, ended_at)


def _python(code: str, *args: str, env: dict[str, str]) -> tuple[dict[str, Any], float]:
    child = _child(code, *args, env=env)
    return child.result, child.wall


def _startup(out: Path, cache: Path, paths: list[str]) -> dict[str, Any]:
    from pipeline.batch.executors import Task, run_local, start_local_pool

    window = open_window()
    row: dict[str, Any] = {"benchmark": "batch", "figure": "startup"}
    for label, env in (("source", _env(None)), ("bytecode_cached", _env(cache))):
        main, wall = _python(_STARTUP, json.dumps(HEAVY), env=env)
        row.update({f"main_import_s_{label}": round(main["import_s"], 3),
                    f"main_plugin_registry_s_{label}": round(main["registry_s"], 3),
                    f"main_interpreter_wall_s_{label}": round(wall, 3)})
        row["main_heavy_imports"] = main["heavy"]
    tasks = [Task(clip_id=f"w{i}", clip_path="-", config=CONFIG, out_dir=str(out)) for i in range(2)]
    start = time.perf_counter()
    # this process has a forkserver already when it ran a batch before: the figure is then the forks alone
    fresh = multiprocessing.forkserver._forkserver._forkserver_pid is None  # type: ignore[attr-defined]
    assert sum(1 for _ in run_local(tasks, with_registry, 2, pool=start_local_pool(2, CONFIG, paths))) == 2
    row["pool_of_2_ready_s"] = round(time.perf_counter() - start, 3)
    row["pool_forkserver_fresh"] = fresh
    return {**row, **window.close()}


def _throughput(executor: str, workers: int, out: Path, cache: Path, paths: list[str],
                config: Mapping[str, Any] = CONFIG) -> dict[str, Any]:
    settled_s = settle()  # the previous run's own load decays first (benchmarks._load.settle)
    window = open_window()
    args = json.dumps([paths, dict(config), str(out), workers, executor, HEAVY])
    child = _child(_BATCH, args, env=_env(cache))
    result, wall = child.result, child.wall
    assert not result["failed"], result["rows"]
    rows = result["rows"]
    return {"benchmark": "batch", "figure": "throughput", "executor": executor, "workers": workers,
            "clips": len(rows), "frames": sum(r["frames"] for r in rows), "seconds": round(wall, 3),
            "clips_per_s": round(len(rows) / wall, 3),
            "phases_s": {k: round(v, 3) for k, v in result["phases"].items()},
            "main_cpu_s": {"preamble": round(result["preamble_cpu"], 3), "imports": round(result["imports_cpu"], 3),
                           **{k: round(v, 3) for k, v in result["phases_cpu"].items()}},
            "dataset_warmup": result["warmup"],
            "worker_seconds": round(sum(r["seconds"] for r in rows), 3),
            "worker_cpu_s": round(sum(r["cpu_seconds"] for r in rows), 3), "dataset": result["dataset"],
            "main_heavy_at_handover": result["main_heavy_at_handover"],
            "teardown": {"forkserver_stop_s": round(result["forkserver_stop"]["wall_s"], 3),
                         "forkserver_stop_cpu_s": round(result["forkserver_stop"]["cpu_s"], 3),
                         "exit_s": round(child.ended_at - result["printed_at"], 3),
                         "exit_cpu_s": round(child.cpu - result["cpu_at_end"], 3)},
            **window.close(), "settled_s": settled_s,
            "rows": [(r["clip"], r["frames"], r["seconds"], r["cpu_seconds"]) for r in rows]}


def _scaling(one: dict[str, Any], two: dict[str, Any]) -> dict[str, Any]:
    return {"benchmark": "batch", "figure": "scaling", "executor": one["executor"], "workers": "1 -> 2",
            "speedup": round(one["seconds"] / two["seconds"], 3),
            "clips_phase_speedup": round(one["phases_s"]["clips"] / two["phases_s"]["clips"], 3), "goal": 1.7,
            "serial_s_1_worker": round(one["seconds"] - one["phases_s"]["clips"], 3), "cores": cores(),
            "worker_cpu_2_over_1": round(two["worker_cpu_s"] / one["worker_cpu_s"], 3),
            "quiet": one["quiet"] and two["quiet"], "load_before": [one["load_before"], two["load_before"]],
            "load_after": [one["load_after"], two["load_after"]],
            "others_cores": [one["others_cores"], two["others_cores"]]}


def _parts(one: dict[str, Any], out: Path, cache: Path, paths: list[str], config: Mapping[str, Any] = CONFIG
           ) -> tuple[BatchParts, dict[str, Any]]:
    """The CPU time of each part of the batch (see the module docstring), from the 1-worker local run ``one``
    (its batch folder ``out``) and fresh processes."""
    window = open_window()
    pool, _ = _python(_POOL_PARTS, json.dumps([paths, dict(config), str(out / "ready")]), env=_env(cache))
    assert "error" not in pool["zygote"], pool["zygote"]
    rows = json.loads((out / "batch.json").read_text())["rows"]
    dataset: dict[str, dict[str, Any]] = {}
    for label, warm in (("cold", False), ("warm", True)):
        dataset[label], _ = _python(_DATASET, json.dumps([rows, dict(config), str(out / f"dataset-{label}"), warm]),
                                    env=_env(cache))
        assert dataset[label]["status"] == "ok", dataset[label]
    frames, clips = [int(r["frames"]) for r in rows], [float(r["cpu_seconds"]) for r in rows]
    per_frame, per_clip = np.polyfit(np.array(frames, dtype=float), np.array(clips), 1)
    parts = BatchParts(preamble=one["main_cpu_s"]["preamble"], main_imports=one["main_cpu_s"]["imports"],
                       main_startup=one["main_cpu_s"]["main_startup"],
                       zygote=pool["zygote"]["cpu_s"], fork=pool["fork"], frames=tuple(frames),
                       sizes=tuple(clip_bytes(r["source"]) or 0 for r in rows), clips=tuple(clips),
                       warmup=dataset["warm"]["warmup"]["cpu_s"],
                       dataset_warm=dataset["warm"]["cpu"], dataset_cold=dataset["cold"]["cpu"],
                       summary=one["main_cpu_s"]["summary"],
                       teardown=one["teardown"]["forkserver_stop_cpu_s"] + one["teardown"]["exit_cpu_s"])
    row = {"benchmark": "batch", "figure": "parts", "unit": "CPU seconds",
           **{k: (round(v, 3) if isinstance(v, float) else v) for k, v in vars(parts).items()
              if k not in ("frames", "sizes", "clips")},
           "clips_total": round(sum(parts.clips), 3), "zygote_rehearsed": pool["zygote"].get("rehearsed"),
           "zygote_parts": {k: pool["zygote"].get(k) for k in ("warm_cpu_s", "rehearsal_cpu_s")},
           "per_clip_s": round(float(per_clip), 4), "per_frame_ms": round(1000 * float(per_frame), 4),
           "per_clip": [(f, round(c, 3)) for f, c in zip(parts.frames, parts.clips, strict=True)],
           "warmup_parts": dataset["warm"]["warmup"]["parts"],
           "warmup_parts_cpu_s": dataset["warm"]["warmup"].get("parts_cpu_s"), **window.close()}
    return parts, row


_POOL_PARTS = """
import json, sys
from benchmarks.batch import worker_ready_cpu
from pipeline.batch.executors import Task, run_local, start_local_pool

if __name__ == "__main__":
    paths, config, out = json.loads(sys.argv[1])
    pool = start_local_pool(1, config, paths)
    ready = list(run_local([Task("ready", "-", config, out)], worker_ready_cpu, 1, pool=pool))
    print(json.dumps({"zygote": ready[0]["zygote"], "fork": ready[0]["cpu"]}))
"""


_PREAMBLE = """
import json, sys, time
from pathlib import Path
paths, config = json.loads(sys.argv[1])
if Path("pipeline/batch/forkserver.py").is_file():  # synergy batch starts the forkserver first thing
    from pipeline.batch.forkserver import start_forkserver
    start_forkserver(config, paths)
    serial = time.process_time()
    import pipeline.batch.driver
else:  # before it did: the batch's imports, then the forkserver's start as the batch began
    import pipeline.batch.driver
    serial = time.process_time()
print(json.dumps({"serial": serial, "imports": time.process_time() - serial}))
"""


def startup_vs(other: Path, rounds: int, paths: Sequence[str], config: Mapping[str, Any] = CONFIG
               ) -> dict[str, Any]:
    """The ``startup_vs`` row: this checkout's forkserver warm-up (:data:`pipeline.batch.zygote.REPORT` ``cpu_s``),
    a forked worker's start and the batch process's serial preamble (CPU until it starts the forkserver) beside
    those of the checkout ``other`` (the code before a change), measured in turn, ``rounds`` times each, in fresh
    interpreters with their own bytecode caches (filled by a first, unrecorded round), so that both see the same
    load; medians and this checkout's over the other's."""
    window = open_window()
    found: dict[str, dict[str, list[float]]] = {"this": {}, "other": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds + 1):
            for label, root in (("this", REPO), ("other", Path(other).resolve())):
                env = {**_env(Path(tmp) / f"pycache-{label}"), "PYTHONPATH": str(root)}
                args = json.dumps([[str(root / Path(p).relative_to(REPO)) for p in paths], dict(config),
                                   str(Path(tmp) / f"{label}-{r}")])
                pool = _child(_POOL_PARTS, args, env=env, cwd=root).result
                pre = _child(_PREAMBLE, json.dumps([[str(root / Path(p).relative_to(REPO)) for p in paths],
                                                   dict(config)]), env=env, cwd=root).result
                if r == 0:
                    continue
                got = found[label]
                for key, value in (("zygote", pool["zygote"]["cpu_s"]), ("fork", pool["fork"]),
                                   ("warm", pool["zygote"].get("warm_cpu_s", 0.0)),
                                   ("rehearsal", pool["zygote"].get("rehearsal_cpu_s", 0.0)),
                                   ("preamble_serial", pre["serial"]), ("imports_beside", pre["imports"])):
                    got.setdefault(key, []).append(round(float(value), 3))
    median = {label: {k: round(float(np.median(v)), 3) for k, v in got.items()} for label, got in found.items()}
    return {"benchmark": "batch", "figure": "startup_vs", "unit": "CPU seconds", "other": str(other),
            "rounds": rounds, "this": median["this"], "other_code": median["other"],
            "zygote_this_over_other": round(median["this"]["zygote"] / median["other"]["zygote"], 3),
            "serial_this_minus_other_s": round(median["this"]["preamble_serial"] + median["this"]["zygote"]
                                               - median["other"]["preamble_serial"] - median["other"]["zygote"], 3),
            "per_round": found, **window.close()}


def _cost_model(parts: BatchParts, one: dict[str, Any], two: dict[str, Any]) -> dict[str, Any]:
    n = max(2, cores())  # the 2 cores, or what this machine has
    p1, p2 = predict(parts, 1, n), predict(parts, 2, n)
    before = predict(parts, 1, n, warmup=False)["total"] / predict(parts, 2, n, warmup=False)["total"]
    measured = one["seconds"] / two["seconds"]
    quiet = bool(one["quiet"] and two["quiet"])
    larger = {}  # the same clips k times over: the start-up and the dataset step stay, the clips' part grows
    for k in DATASET_TIMES:
        more = dataclasses.replace(parts, frames=parts.frames * k, sizes=parts.sizes * k, clips=parts.clips * k)
        larger[f"x{k}"] = round(predict(more, 1, n)["total"] / predict(more, 2, n)["total"], 3)
    return {"benchmark": "batch", "figure": "cost_model", "executor": one["executor"], "cores": n,
            "predicted_1_worker_s": p1, "predicted_2_workers_s": p2,
            "predicted_speedup": round(p1["total"] / p2["total"], 3),
            "predicted_speedup_without_warmup": round(before, 3), "predicted_speedup_dataset_times": larger,
            "bound_2_workers_s": bound(parts, 2, n), "bound_speedup": round(p1["total"] / bound(parts, 2, n), 3),
            "for_goal": for_goal(parts, p1["total"], n), "tail_2_workers": tail(parts, 2, n),
            "measured_1_worker_s": one["seconds"], "measured_2_workers_s": two["seconds"],
            "measured_speedup": round(measured, 3),
            "measured_over_predicted_s": [round(one["seconds"] / p1["total"], 3),
                                          round(two["seconds"] / p2["total"], 3)],
            "goal": 1.7, "quiet": quiet,
            "verdict": (f"quiet machine: measured {measured:.2f}x, predicted {p1['total'] / p2['total']:.2f}x" if quiet
                        else "the machine was not quiet: the measured speedup is not the quiet one, which is still "
                             f"missing (predicted {p1['total'] / p2['total']:.2f}x)"),
            "load_before": [one["load_before"], two["load_before"]],
            "load_after": [one["load_after"], two["load_after"]],
            "others_cores": [one["others_cores"], two["others_cores"]]}


_IMPORTS = """
import json, sys, time
from pathlib import Path
config, rehearsal, heavy = json.loads(sys.argv[1])
costs = {}
def step(name, stmt):
    cpu = time.process_time()
    exec(stmt, globals())
    costs[name] = round(time.process_time() - cpu, 3)
step("numpy", "import numpy")
step("mujoco_headless", "from pipeline.batch.zygote import import_mujoco_headless; import_mujoco_headless()")
step("plugin_registry", "from pipeline.batch.worker import registry_for; registry_for(config)")
step("robot_pinocchio_mujoco", "from pipeline.robot import load_robot; load_robot(config['run']['robot'])")
step("numba", "import numba")
step("scipy_linalg", "import scipy.linalg")
step("ik_package", "import pipeline.robot.ik")
import numba.core.dispatcher as dispatcher
kernels, compile = {}, dispatcher.Dispatcher.compile
def timed(self, sig):  # each compiled kernel the rehearsal loads (from numba's cache), and its CPU time
    cpu = time.process_time()
    try:
        return compile(self, sig)
    finally:
        name = f"{self.py_func.__module__}.{self.py_func.__qualname__}"
        kernels[name] = round(kernels.get(name, 0.0) + time.process_time() - cpu, 3)
dispatcher.Dispatcher.compile = timed
step("rehearsal_first", "from pipeline.batch.zygote import rehearse; rehearse(Path(rehearsal), config)")
step("rehearsal_again", "rehearse(Path(rehearsal), config)")
worker = sorted({m.split(".")[0] for m in sys.modules} & set(heavy))
scipy_modules = sorted(m for m in sys.modules if m.startswith("scipy.") and "._" not in m)
step("scipy_stats", "import scipy.stats")
step("sklearn_decomposition", "import sklearn.decomposition")
step("matplotlib_figure", "import matplotlib; matplotlib.use('Agg'); import matplotlib.figure")
step("matplotlib_pyplot", "import matplotlib.pyplot")
step("features_plot", "import plugins.features.plot")
print(json.dumps({"costs": costs, "kernels": kernels, "worker_heavy": worker, "worker_scipy": scipy_modules}))
"""


def _import_costs(cache: Path, paths: list[str], config: Mapping[str, Any]) -> dict[str, Any]:
    """The ``import_costs`` row (see the module docstring)."""
    from pipeline.batch.zygote import smallest_clip

    window = open_window()
    rehearsal = smallest_clip(paths, config)
    found, _ = _python(_IMPORTS, json.dumps([dict(config), str(rehearsal), HEAVY]), env=_env(cache))
    costs = found["costs"]
    names = list(costs)
    split = names.index("rehearsal_again") + 1
    return {"benchmark": "batch", "figure": "import_costs", "unit": "CPU seconds", "steps": costs,
            "forkserver_steps_s": round(sum(costs[k] for k in names[1:split]), 3),
            "warmup_imports_s": round(sum(costs[k] for k in names[split:]), 3),
            "rehearsal_kernels_s": found["kernels"], "kernels_s": round(sum(found["kernels"].values()), 3),
            "worker_heavy_modules": found["worker_heavy"], "worker_scipy_modules": found["worker_scipy"],
            **window.close()}


def _overhead(executor: str, out: Path) -> dict[str, Any]:
    from pipeline.batch.executors import Task, run_dask, run_local

    def timed(n: int) -> float:
        tasks = [Task(clip_id=f"t{i}", clip_path="-", config={}, out_dir=str(out)) for i in range(n)]
        start = time.perf_counter()
        runs = run_dask(tasks, noop, 2) if executor == "dask" else run_local(tasks, noop, 2)
        assert sum(1 for _ in runs) == n
        return time.perf_counter() - start

    window = open_window()
    few_n, many_n = OVERHEAD_TASKS[executor]
    one = timed(1)
    few, many = timed(few_n), timed(many_n)
    return {"benchmark": "batch", "figure": "scheduling_overhead_per_clip", "executor": executor, "workers": 2,
            "startup_s": round(one, 3), "ms_per_clip": round((many - few) / (many_n - few_n) * 1000, 3),
            **window.close()}


def run(executors: tuple[str, ...] = ("local", "dask"), max_frames: int = 0, copies: tuple[int, ...] = (1,)
        ) -> list[dict[str, Any]]:
    """Every figure for the executors named, once per dataset of ``copies`` copies of the 7 clips
    (:func:`copied_clips`); ``max_frames`` > 0 cuts every clip (a quick check of the benchmark)."""
    config = {**CONFIG, "batch": {"max_frames": max_frames}} if max_frames else CONFIG
    rows: list[dict[str, Any]] = []
    paths = [str(clip(name)) for name in HUMAN_CLIPS]
    with tempfile.TemporaryDirectory() as tmp:
        root, cache = Path(tmp), Path(tmp) / "pycache"
        # fill the bytecode cache (the main process's, the workers' and the dataset step's modules; a Dask batch
        # imports what a local one does, and Dask)
        _throughput(executors[-1], 1, root / "warm", cache, paths[:2], {**CONFIG, "batch": {"max_frames": 10}})
        rows.append(_startup(root, cache, paths))
        if "local" in executors:
            rows.append(_import_costs(cache, paths, config))
        for k in copies:
            sources = copied_clips(paths, k, root / f"copies{k}")
            label = {"copies": k, "data": dataset_label(k, len(paths))}
            for executor in executors:
                tag = f"{executor}-x{k}-"
                one = _throughput(executor, 1, root / f"{tag}1", cache, sources, config)
                two = _throughput(executor, 2, root / f"{tag}2", cache, sources, config)
                found = [{**label, **r} for r in (one, two, _scaling(one, two))]
                if executor == "local":
                    parts, parts_row = _parts(one, root / f"{tag}1", cache, sources, config)
                    found += [{**label, **parts_row}, {**label, **_cost_model(parts, one, two)}]
                for row in found:
                    print(json.dumps(row, default=str), file=sys.stderr, flush=True)  # progress of a long run
                rows += found
        rows += [_overhead(executor, root) for executor in executors]
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    chosen = tuple(a for a in sys.argv[1:] if a in ("local", "dask")) or ("local", "dask")
    cut = [int(a.split("=", 1)[1]) for a in sys.argv[1:] if a.startswith("max_frames=")]
    times = [tuple(int(k) for k in a.split("=", 1)[1].split(",")) for a in sys.argv[1:] if a.startswith("copies=")]
    vs = [Path(a.split("=", 1)[1]) for a in sys.argv[1:] if a.startswith("startup_vs=")]
    if vs:  # python -m benchmarks.batch startup_vs=CHECKOUT [rounds=N]: the start-up against other code only
        n = [int(a.split("=", 1)[1]) for a in sys.argv[1:] if a.startswith("rounds=")]
        print(results_line(startup_vs(vs[-1], n[-1] if n else 3, [str(clip(name)) for name in HUMAN_CLIPS])))
        sys.exit(0)
    for row in run(chosen, cut[-1] if cut else 0, times[-1] if times else (1,)):
        print(results_line(row), flush=True)
