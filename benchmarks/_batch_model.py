"""The batch's cost model (issue #24): its wall time on a quiet machine, from the CPU time of each of its parts.

CPU times (``time.process_time`` of the process doing the part) hardly change with what else the machine runs,
so the parts can be measured on a busy machine; the model then says what the batch takes on a quiet one, with
``workers`` worker processes on ``cores`` free cores (``workers <= cores``), following the batch's own structure
(:mod:`pipeline.batch.driver`):

1. the batch process's preamble (interpreter, imports), alone;
2. its start-up (finding and checking the clips) while the pool's workers start (spawn, imports, robot); with more
   processes than cores they share them: ``max(main, worker, (main + workers · worker) / cores)``;
3. with the longest-first schedule (:func:`pipeline.batch.driver.longest_first_pays`), every clip's frame count,
   spread over the workers;
4. the clips, handed out longest first (by frames, as the batch does), each to the first free worker;
5. the dataset step's warm-up (:class:`pipeline.batch.dataset.DatasetWarmup`) from the moment the first clip is
   back: with fewer workers than cores it runs on a free core; otherwise the ``workers + 1`` threads share the
   cores and the clips lose what it takes from them; what does not fit before the last clip's end follows it;
6. the dataset step in the main process, with the CPU time it takes once warmed up, and the summary tables.

Not modelled: handing tasks and rows between processes (about a millisecond per clip, measured separately), the
core that the clips' tail frees for the warm-up, the interpreter's exit, and anything a busy machine adds. A
measured wall time on a quiet machine close to the prediction says the model has every part; a larger one on a
busy machine is the load.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

from pipeline.batch.driver import longest_first_pays


@dataclass(frozen=True)
class BatchParts:
    """The CPU time [s] of each part of a batch (see the module docstring)."""

    preamble: float
    main_startup: float
    worker_startup: float
    frames: tuple[int, ...]
    clips: tuple[float, ...]
    """Per clip, in a worker (with one worker, so no other worker shares the machine)."""
    frame_counts: tuple[float, ...]
    """Per clip, reading it to count its frames (the longest-first schedule)."""
    warmup: float
    dataset_warm: float
    dataset_cold: float
    """The dataset step in a process that has not run the feature plugin before (the step without a warm-up)."""
    summary: float


class Schedule(NamedTuple):
    makespan: float
    """[s] from the first clip's start to the last clip's end."""
    first_back: float
    """[s] from the first clip's start to the first clip's end (when the warm-up starts)."""


def schedule(frames: Sequence[int], seconds: Sequence[float], workers: int) -> Schedule:
    """The clips (``seconds`` each) on ``workers`` processes, longest first by ``frames`` (ties in the order given),
    each clip to the first free worker."""
    order = sorted(range(len(frames)), key=lambda i: (-frames[i], i))
    free = [0.0] * workers
    ends: list[float] = []
    for i in order:
        w = free.index(min(free))
        free[w] += seconds[i]
        ends.append(free[w])
    return Schedule(max(ends), min(ends)) if ends else Schedule(0.0, 0.0)


def overlap(plan: Schedule, warmup: float, workers: int, cores: int) -> tuple[float, float]:
    """(the clips' end, the warm-up's remainder after it) [s] when a warm-up of ``warmup`` CPU seconds starts as the
    first clip is back: each of the ``workers + 1`` threads gets ``min(1, cores / (workers + 1))`` of a core."""
    share = min(1.0, cores / (workers + 1))
    window = plan.makespan - plan.first_back
    if warmup <= window:  # it ends before the clips: they lost (1 - share) of a core for warmup / share seconds
        return plan.makespan + warmup * (1 - share) / share, 0.0
    return plan.first_back + window / share, warmup - window


def predict(parts: BatchParts, workers: int, cores: int, warmup: bool = True) -> dict[str, float]:
    """Each phase's predicted wall time [s] with ``workers`` on ``cores`` free cores, and ``total``; ``warmup``
    False: the dataset step as it was before the warm-up (``dataset_cold``, after the clips)."""
    if not 1 <= workers <= cores:
        raise ValueError(f"the model covers 1..cores workers, got {workers} on {cores} cores")
    n = len(parts.frames)
    ready = max(parts.main_startup, parts.worker_startup,
                (parts.main_startup + workers * parts.worker_startup) / cores)
    count = sum(parts.frame_counts) / workers if longest_first_pays(workers, n) else 0.0
    plan = schedule(parts.frames, parts.clips, workers)
    if warmup:
        clips, rest = overlap(plan, parts.warmup, workers, cores)
        dataset = parts.dataset_warm + rest
    else:
        clips, dataset = plan.makespan, parts.dataset_cold
    phases = {"preamble": parts.preamble, "startup": ready, "schedule": count, "clips": clips, "dataset": dataset,
              "summary": parts.summary}
    phases["total"] = sum(phases.values())
    return {k: round(v, 3) for k, v in phases.items()}
