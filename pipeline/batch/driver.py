"""``run_batch``: find the clips, skip those already done, process the rest on an executor, write the
summary table, then fit one feature basis over every retarget trajectory of the dataset.

Output layout::

    <out>/clips/<clip-id>/        a run folder per clip (01_ingest, 02_retarget[, 03_features], manifest.json)
    <out>/dataset/03_features/    the dataset's synergies (features over all retargeted clips)
    <out>/summary.csv, summary.parquet, batch.json

A batch holds ``<out>/.lock`` while it runs (a second batch on the folder is refused) and first sweeps the
temporaries that killed workers left behind; a clip folder still locked by a live worker of a killed batch
makes the resume refuse until that worker is gone.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pipeline.batch.clips import Clip, clip_bytes, find_clips
from pipeline.batch.dataset import DatasetWarmup, dataset_features
from pipeline.batch.executors import ClipFn, Task, by_size, run_dask, run_local, start_local_pool, stop_local_pool
from pipeline.batch.forkserver import end_forkserver, stop_forkserver
from pipeline.batch.summary import write_csv, write_parquet
from pipeline.batch.worker import (
    CLIP_STAGES,
    batch_table,
    clip_run_config,
    config_hash,
    is_done,
    process_clip,
    read_manifest,
    registry_for,
)
from pipeline.errors import ConfigError, OutputError
from pipeline.locks import folder_lock
from pipeline.progress import progress_enabled
from pipeline.runner import LOCK_FILE, clean_stale_temps
from pipeline.store import file_sha256, write_text_atomic

BATCH_SCHEMA = "synergy.batch/1"


@dataclass(frozen=True)
class BatchOptions:
    executor: Literal["local", "dask"] = "local"
    workers: int = 2
    scheduler: str | None = None
    limit: int | None = None
    """Process at most this many of the clips still to do (the rest are left 'not run')."""
    retries: int = 2
    progress: bool = True
    end_forkserver: bool = False
    """End the local pool's forkserver once the clips are back, so that it exits beside the dataset step (reaped
    before :func:`run_batch` returns); ``synergy batch`` sets it (left to exit with the batch process, it would hold
    the batch's stdout and stderr open the while). False: a later batch of this process forks from it again."""


@dataclass
class BatchResult:
    out_dir: Path
    rows: list[dict[str, Any]] = field(default_factory=list)
    dataset: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)
    """[s] wall time of each phase of :func:`run_batch`: ``main_startup`` (finding and checking the clips; the
    local pool's forkserver starts at the beginning and warms up meanwhile, :mod:`pipeline.batch.zygote`),
    ``schedule`` (the longest-first order, by the clips' sizes in bytes: :func:`schedule_by_size`), ``clips``
    (until the last clip's row came back: with the local pool also the rest of its forkserver's warm-up, with Dask
    its cluster's start), ``dataset`` (the dataset's features, in this process, after
    :class:`~pipeline.batch.dataset.DatasetWarmup` has paid for their imports from the start of the clips phase)
    and ``summary``."""
    phases_cpu: dict[str, float] = field(default_factory=dict)
    """[s] this process's CPU time in each phase of :attr:`phases` (all its threads: the ``clips`` phase holds the
    dataset warm-up's); unlike wall times these hardly depend on what else the machine runs."""
    warmup: dict[str, Any] = field(default_factory=dict)
    """What the dataset step's warm-up did (:meth:`~pipeline.batch.dataset.DatasetWarmup.finish`)."""

    @property
    def failed(self) -> list[dict[str, Any]]:
        return [r for r in self.rows if r["status"] == "failed"]

    def as_dict(self) -> dict[str, Any]:
        counts = {s: sum(r["status"] == s for r in self.rows) for s in ("ok", "failed", "not run")}
        return {"ok": not self.failed and self.dataset.get("status") != "failed", "schema": BATCH_SCHEMA,
                "out_dir": str(self.out_dir), "clips": len(self.rows), "counts": counts,
                "reused": sum(bool(r.get("reused")) for r in self.rows), "seconds": round(self.seconds, 3),
                "phases_s": {k: round(v, 3) for k, v in self.phases.items()},
                "phases_cpu_s": {k: round(v, 3) for k, v in self.phases_cpu.items()}, "dataset_warmup": self.warmup,
                "summary_csv": str(self.out_dir / "summary.csv"),
                "summary_parquet": str(self.out_dir / "summary.parquet"), "dataset": self.dataset,
                "rows": sorted(self.rows, key=lambda r: r["clip"])}


def _already_done(clip: Clip, config: Mapping[str, Any], out_dir: Path) -> dict[str, Any] | None:
    run_dir = out_dir / "clips" / clip.id
    manifest = read_manifest(run_dir)
    if manifest is None or manifest.get("status") != "ok":
        return None
    run_config = clip_run_config(clip, config, out_dir, registry_for(config))
    chash = config_hash(run_config, int(batch_table(config).get("max_frames", 0)))
    if not is_done(manifest, file_sha256(clip.path), chash, run_dir):
        return None
    return {**manifest["row"], "status": "ok", "reused": True, "run_dir": str(run_dir)}


def _check_config(clips: Sequence[Clip], config: Mapping[str, Any], out_dir: Path) -> None:
    """Validate the config once per clip format before anything runs (a config error is not a bad clip)."""
    seen: set[str] = set()
    for clip in clips:
        if clip.suffix not in seen:
            seen.add(clip.suffix)
            clip_run_config(clip, config, out_dir, registry_for(config))


def _progress(results: Iterator[dict[str, Any]], total: int, enabled: bool) -> Iterator[dict[str, Any]]:
    if not (enabled and progress_enabled()) or total == 0:
        yield from results
        return
    from tqdm import tqdm

    done = failed = 0
    with tqdm(total=total, desc="batch", unit="clip", dynamic_ncols=True, file=sys.stderr) as bar:
        for row in results:
            done += row["status"] == "ok"
            failed += row["status"] == "failed"
            bar.set_postfix(done=done, failed=failed)
            bar.update()
            yield row


def run_batch(sources: Sequence[str | Path], config: Mapping[str, Any], out_dir: str | Path,
              options: BatchOptions | None = None, fn: ClipFn = process_clip) -> BatchResult:
    """Process every clip under ``sources`` with the run config ``config`` (a parsed TOML dict)."""
    opts = options or BatchOptions()
    if opts.workers < 1:
        raise ConfigError(f"batch: --workers must be at least 1, got {opts.workers}")
    started, cpu_started = time.perf_counter(), time.process_time()
    out = Path(out_dir).resolve()
    # local pool: its forkserver warms up for the workers (plugins, robot, a short rehearsal retarget) while this
    # process finds and checks the clips
    pool = start_local_pool(opts.workers, dict(config), [str(s) for s in sources]) \
        if opts.executor == "local" and fn is process_clip else None
    try:
        return _run_batch(sources, config, out, opts, fn, started, pool, cpu_started)
    except BaseException:
        if pool is not None:
            stop_local_pool(pool)
            stop_forkserver()  # mid warm-up too: the batch ends now, not after it
        raise


def _run_batch(sources: Sequence[str | Path], config: Mapping[str, Any], out: Path, opts: BatchOptions, fn: ClipFn,
               started: float, pool: ProcessPoolExecutor | None, cpu_started: float) -> BatchResult:
    registry = registry_for(config)
    clips = find_clips(sources, registry)
    _check_config(clips, config, out)
    rows: list[dict[str, Any]] = []
    todo: list[Clip] = []
    for clip in clips:
        reused = _already_done(clip, config, out)
        if reused is not None:
            rows.append(reused)
        else:
            todo.append(clip)
    if opts.limit is not None:
        rows += [{"clip": c.id, "source": str(c.path), "status": "not run", "error": "", "reused": False}
                 for c in todo[opts.limit:]]
        todo = todo[: opts.limit]
    tasks = [Task(clip_id=c.id, clip_path=str(c.path), config=dict(config), out_dir=str(out)) for c in todo]
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError.from_os(exc, out, "create") from None
    with folder_lock(out / LOCK_FILE, wait=False, what=f"batch folder {out}"):
        sweep_stale(out)
        return _process(tasks, rows, config, out, opts, fn, started, pool, cpu_started)


def schedule_by_size(tasks: Sequence[Task], workers: int) -> list[Task]:
    """The tasks as the workers get them: with 2+ workers largest clip first (in bytes, :func:`clip_bytes`, which
    needs no read of the clip; ties and unreadable clips in their order), so that the last clips to finish are
    short ones (the greedy longest-processing-time schedule); with one worker in their order."""
    if workers < 2:
        return list(tasks)
    return by_size(tasks, [clip_bytes(t.clip_path) for t in tasks])


def sweep_stale(out: Path) -> None:
    """Remove what killed writers left in a batch folder (hold its lock): stale temporaries in the folder
    and in every clip's run folder. A clip folder another process still writes (a worker of a batch that
    was killed) is refused with RunBusyError: the resume waits until that worker is gone."""
    clean_stale_temps(out)
    clips = out / "clips"
    if not clips.is_dir():
        return
    clean_stale_temps(clips)
    for run_dir in sorted(p for p in clips.iterdir() if p.is_dir() and not p.is_symlink()):
        with folder_lock(run_dir / LOCK_FILE, wait=False, what=f"clip run folder {run_dir}"):
            clean_stale_temps(run_dir)


class _Phases:
    """Wall and main-process CPU time of each phase, from ``started`` (wall) and this process's CPU time then."""

    def __init__(self, started: float, cpu_started: float) -> None:
        self.wall: dict[str, float] = {}
        self.cpu: dict[str, float] = {}
        self._wall, self._cpu = started, cpu_started

    def end(self, name: str) -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        self.wall[name], self.cpu[name] = wall - self._wall, cpu - self._cpu
        self._wall, self._cpu = wall, cpu


def _with_warmup(results: Iterator[dict[str, Any]], rows: list[dict[str, Any]], warmup: DatasetWarmup) -> None:
    """Append the clips' rows to ``rows`` as they come back, offering each (and the reused ones first) to the
    dataset step's warm-up; none when some clips are left for later (--limit: no dataset step)."""
    limited = any(r["status"] == "not run" for r in rows)
    try:
        for row in rows if not limited else ():
            warmup.offer(row)
        for row in results:
            rows.append(row)
            if not limited:
                warmup.offer(row)
    except BaseException:
        warmup.finish(wait=False)
        raise


def _process(tasks: list[Task], rows: list[dict[str, Any]], config: Mapping[str, Any], out: Path,
             opts: BatchOptions, fn: ClipFn, started: float, pool: ProcessPoolExecutor | None = None,
             cpu_started: float = 0.0) -> BatchResult:
    if not tasks and pool is not None:
        stop_local_pool(pool)
    phases = _Phases(started, cpu_started)
    phases.end("main_startup")
    tasks = schedule_by_size(tasks, opts.workers)
    phases.end("schedule")
    warmup = DatasetWarmup(config, out)
    if tasks and not any(r["status"] == "not run" for r in rows):
        warmup.start_early()  # on a made-up trajectory: it needs no clip back, and the forkserver holds one core
    if tasks:
        workers = min(opts.workers, len(tasks))
        results = (run_dask(tasks, fn, workers, opts.scheduler, opts.retries) if opts.executor == "dask"
                   else run_local(tasks, fn, workers, opts.retries, pool=pool))
        _with_warmup(_progress(results, len(tasks), opts.progress), rows, warmup)
    ending = pool is not None and opts.end_forkserver and end_forkserver()  # its workers have exited
    phases.end("clips")
    result = BatchResult(out_dir=out, rows=rows, phases=phases.wall, phases_cpu=phases.cpu, warmup=warmup.finish())
    unfinished = any(r["status"] == "not run" for r in rows)
    result.dataset = ({"status": "skipped", "error": "some clips were not run (--limit)"} if unfinished
                      else dataset_features(rows, config, out))
    phases.end("dataset")
    write_csv(rows, out / "summary.csv")
    write_parquet(rows, out / "summary.parquet")
    if ending:
        stop_forkserver()  # reaped: it exited meanwhile
    phases.end("summary")
    result.seconds = time.perf_counter() - started
    write_text_atomic(out / "batch.json", json.dumps({**result.as_dict(), "executor": opts.executor,
                                                      "workers": opts.workers}, indent=2, default=str) + "\n")
    return result




__all__ = ["CLIP_STAGES", "BatchOptions", "BatchResult", "run_batch"]
