"""Executors: run one function over many clips on a local process pool or on Dask, yielding summaries.

Both submit the same picklable task (``fn(clip_path, config_dict, out_dir, clip_id=...)``), one clip per
task and one task at a time per worker (a pool process, or a Dask worker with one thread), so memory
stays bounded by one clip per worker; only small summary dicts travel back.

A worker that dies mid-clip does not lose the clip: Dask reschedules its task on another worker (and
``retries`` covers a task that raises); the local pool, once broken, is restarted and the clips that were
in flight are resubmitted, each up to ``retries`` times. Pool workers die with the batch process
(:func:`die_with_parent`), so a killed batch leaves no worker writing clips behind it.

The batch's local pool (:func:`start_local_pool`) forks its workers from a forkserver that has warmed itself up for
the batch (:mod:`pipeline.batch.zygote`), so the workers' start-up is paid once; other pools, and a pool restarted
after a worker died, spawn fresh interpreters.
"""

from __future__ import annotations

import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pipeline.batch.forkserver import child_env, single_thread_env, start_forkserver
from pipeline.batch.forkserver import forks_warm_workers as forks_warm_workers  # re-exported (its home before)
from pipeline.errors import ConfigError

ClipFn = Callable[..., dict[str, Any]]


@dataclass(frozen=True)
class Task:
    """One clip to process: its id, path, and the worker's arguments."""

    clip_id: str
    clip_path: str
    config: Mapping[str, Any]
    out_dir: str


PR_SET_PDEATHSIG = 1
WATCHDOG_INTERVAL = 0.5
"""[s] how often a pool worker's watchdog thread checks that its parent is alive."""


def _pdeathsig() -> bool:
    """Ask Linux to SIGKILL this process when its parent dies (prctl PR_SET_PDEATHSIG); False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def parent_alive(parent: int) -> bool:
    """Whether the process ``parent`` still runs: this process's parent, or another live process that is not a
    zombie (a worker forked by the pool's forkserver watches the batch process, not the forkserver)."""
    if parent <= 0:
        return False
    if os.getppid() == parent:
        return True
    try:
        os.kill(parent, 0)  # signal 0: only whether it exists
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        state = Path(f"/proc/{parent}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True  # no /proc: it exists
    return state != "Z"  # a zombie has exited: only its exit status waits to be collected


def _watch_parent(parent: int, interval: float) -> None:
    while parent_alive(parent):
        time.sleep(interval)
    os._exit(1)  # the batch process is gone: stop writing clips nobody collects


def die_with_parent(parent: int | None = None, interval: float = WATCHDOG_INTERVAL) -> None:
    """Make this worker process end when the batch process ``parent`` (default the current parent) dies, even
    by SIGKILL: PR_SET_PDEATHSIG on Linux (for the process that forked it), and everywhere a daemon thread that
    exits the process once ``parent`` is gone (:func:`parent_alive`). Also covers a parent that died before the
    call."""
    parent = os.getppid() if parent is None else parent
    _pdeathsig()
    threading.Thread(target=_watch_parent, args=(parent, interval), name="synergy-parent-watchdog",
                     daemon=True).start()


def _init_worker(parent: int | None = None) -> None:
    die_with_parent(parent)
    os.environ.update(single_thread_env())
    with contextlib.suppress(ImportError):
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=1)


def _lost(task: Task, why: str, attempts: int) -> dict[str, Any]:
    return {"clip": task.clip_id, "source": task.clip_path, "status": "failed", "reused": False,
            "error": f"{why} while processing this clip ({attempts} attempts); rerun the batch to retry it"}


def _new_pool(workers: int, method: str = "spawn") -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context(method),
                               initializer=_init_worker, initargs=(os.getpid(),))


def start_local_pool(workers: int, config: Mapping[str, Any], sources: Sequence[str | Path]) -> ProcessPoolExecutor:
    """:func:`run_local`'s pool for a batch of ``config`` over ``sources``, its start begun now: the forkserver
    its workers are forked from starts at once and warms itself up for the batch (:mod:`pipeline.batch.zygote`)
    while the caller goes on; the workers fork from it on the first tasks, so the start-up is paid once whatever
    the number of workers. (Where there is no forkserver, the workers spawn on the first tasks.) Hand it to
    :func:`run_local` (``pool=``), or end it with :func:`stop_local_pool`."""
    if not start_forkserver(config, sources):  # starts it (and its warm-up) without waiting, unless it runs
        return _new_pool(workers)
    return _new_pool(workers, "forkserver")


def stop_local_pool(pool: ProcessPoolExecutor) -> None:
    """End a pool from :func:`start_local_pool` that gets no tasks, without waiting for its warm-up."""
    procs = list((getattr(pool, "_processes", None) or {}).values())  # the pool has no public handle on them
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()
    for proc in procs:
        proc.join(5)


def by_size(tasks: Sequence[Task], sizes: Sequence[int | None]) -> list[Task]:
    """``tasks`` in decreasing ``sizes``; ties and unknown sizes (None, after the others) in their order."""
    order = sorted(range(len(tasks)), key=lambda i: (sizes[i] is None, -(sizes[i] or 0), i))
    return [tasks[i] for i in order]


def run_local(tasks: Sequence[Task], fn: ClipFn, workers: int, retries: int = 2,
              pool: ProcessPoolExecutor | None = None) -> Iterator[dict[str, Any]]:
    """A spawn-context ``ProcessPoolExecutor``; restarted when a worker process dies. ``pool``: one from
    :func:`start_local_pool` to use first (it is shut down at the end)."""
    todo = list(tasks)
    attempts = {t.clip_id: 0 for t in todo}
    if not todo and pool is not None:
        stop_local_pool(pool)
    while todo:
        broken: list[Task] = []
        first, pool = pool, None
        if first is not None and getattr(first, "_broken", False):  # a worker died while warming up
            stop_local_pool(first)
            first = None
        with child_env(), (first if first is not None else _new_pool(workers)) as pool:
            futures: dict[Future[dict[str, Any]], Task] = {
                pool.submit(fn, t.clip_path, t.config, t.out_dir, clip_id=t.clip_id): t for t in todo}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    task = futures.pop(fut)
                    try:
                        yield fut.result()
                    except BrokenProcessPool:
                        broken.append(task)
                    except Exception as exc:  # the task itself raised (process_clip never does)
                        yield {**_lost(task, f"the worker raised {type(exc).__name__}: {exc}", 1)}
        todo = []
        for task in sorted(broken, key=lambda t: t.clip_id):
            attempts[task.clip_id] += 1
            if attempts[task.clip_id] > retries:
                yield _lost(task, "a worker process died", attempts[task.clip_id])
            else:
                todo.append(task)


def run_dask(tasks: Sequence[Task], fn: ClipFn, workers: int, scheduler: str | None = None,
             retries: int = 2) -> Iterator[dict[str, Any]]:
    """Dask: a ``LocalCluster`` (processes, ``workers`` workers × 1 thread) unless ``scheduler`` is given; the
    tasks are submitted in their order."""
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError as exc:  # pragma: no cover - dask[distributed] is a dependency
        raise ConfigError(f"--executor dask needs dask.distributed: pip install 'dask[distributed]' ({exc})") from None
    with contextlib.ExitStack() as stack:
        if scheduler:
            client = stack.enter_context(Client(scheduler))
        else:
            cluster = stack.enter_context(LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                env=single_thread_env(), silence_logs=40))
            client = stack.enter_context(Client(cluster))
        futures = {client.submit(fn, t.clip_path, t.config, t.out_dir, clip_id=t.clip_id, pure=False,
                                 retries=retries, key=f"clip-{t.clip_id}-{os.urandom(4).hex()}"): t
                   for t in tasks}
        for fut in as_completed(list(futures)):
            task = futures.pop(fut)
            try:
                yield fut.result()
            except Exception as exc:  # KilledWorker after too many deaths, or a task that kept raising
                yield _lost(task, f"{type(exc).__name__}: {exc}", retries + 1)
            fut.release()
