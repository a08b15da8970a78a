"""The start of the local pool's forkserver, which can come first thing in a batch process (issue #24).

The forkserver that the local pool forks its workers from warms itself up for the batch as it starts
(:mod:`pipeline.batch.zygote`: about a CPU second of imports, the robot and a rehearsal retarget, on a core of its
own). :func:`start_forkserver` starts it without waiting for it, and this module imports only the standard library,
so ``synergy batch`` calls it as soon as it has read the config (:func:`pipeline.batch.cli.cmd_batch`), before it
imports the batch's own modules (numpy, the runner, the dataset step): those imports and the batch's start-up then
run beside the warm-up instead of before it. :func:`pipeline.batch.executors.start_local_pool` calls it too (a
no-op when the forkserver already runs), so a batch started from Python warms up the same way, only later.

The forkserver and the workers it forks inherit :func:`single_thread_env` (one BLAS thread each: the workers are
the parallelism); this process's environment is as it was once the call returns.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
from collections.abc import Iterator, Mapping, Sequence
from multiprocessing import forkserver
from pathlib import Path
from typing import Any

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "VECLIB_MAXIMUM_THREADS",
               "NUMEXPR_NUM_THREADS")
ZYGOTE = "pipeline.batch.zygote"
"""The module the forkserver imports first (its warm-up)."""


def single_thread_env() -> dict[str, str]:
    """Environment for worker processes: one BLAS/OpenMP thread each (workers are the parallelism)."""
    return dict.fromkeys(THREAD_VARS, "1")


@contextlib.contextmanager
def child_env(extra: Mapping[str, str] | None = None) -> Iterator[None]:
    """Children started inside inherit :func:`single_thread_env` (and ``extra``); this process's environment is
    restored afterwards."""
    wanted = {**single_thread_env(), **dict(extra or {})}
    saved = {k: os.environ.get(k) for k in wanted}
    os.environ.update(wanted)
    try:
        yield
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def forks_warm_workers() -> bool:
    """Whether the local pool forks its workers from a warm forkserver here (where the platform has the
    forkserver start method); otherwise its workers spawn, as every other pool's."""
    return "forkserver" in multiprocessing.get_all_start_methods()


def start_forkserver(config: Mapping[str, Any], sources: Sequence[str | Path]) -> bool:
    """Start the forkserver, warming itself up for a batch of ``config`` over ``sources``, without waiting for it
    (nothing when one already runs in this process); False where the platform has no forkserver."""
    if not forks_warm_workers():
        return False
    from pipeline.batch import zygote  # light: its warm-up runs only in the forkserver (the batch spec is unset here)

    with child_env({zygote.ENV: zygote.spec(config, sources)}):
        multiprocessing.set_forkserver_preload([ZYGOTE])
        forkserver.ensure_running()
    return True


def end_forkserver() -> bool:
    """Send this process's forkserver SIGTERM and return at once (the default action: it exits without its Python
    teardown, beside whatever this process does next); call it once the pool's workers have exited (the pool's
    shutdown waits for them, and the forkserver reaps them first). :func:`stop_forkserver` then reaps it. False where
    none runs."""
    pid = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
    if pid is None:
        return False
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGTERM)
    return True


def stop_forkserver() -> bool:
    """End this process's forkserver now, mid warm-up too (a batch that ends before its workers run, e.g. on bad
    input: otherwise the forkserver would finish its warm-up, about a CPU second, before it exits, holding the
    batch's stdout and stderr open that long); the next :func:`start_forkserver` starts a fresh one. False where
    none runs."""
    server: Any = getattr(forkserver, "_forkserver", None)  # the module's ForkServer (no public handle)
    pid = getattr(server, "_forkserver_pid", None)
    if pid is None:
        return False
    with contextlib.suppress(ProcessLookupError):
        os.kill(pid, signal.SIGTERM)  # the warm-up is an import: the default action ends it at once
    server._stop()  # closes its "alive" pipe, reaps it, removes its socket
    return True


__all__ = ["THREAD_VARS", "ZYGOTE", "child_env", "end_forkserver", "forks_warm_workers", "single_thread_env",
           "start_forkserver", "stop_forkserver"]
