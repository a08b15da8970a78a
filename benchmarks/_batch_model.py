"""The batch's cost model (issue #24): its wall time on a quiet machine, from the CPU time of each of its parts.

CPU times (``time.process_time`` of the process doing the part) hardly change with what else the machine runs,
so the parts can be measured on a busy machine; the model then says what the batch takes on a quiet one, with
``workers`` worker processes on ``cores`` free cores (``workers <= cores``, ``cores >= 2``), following the batch's
own structure (:mod:`pipeline.batch.driver`, :mod:`pipeline.batch.zygote`):

1. the batch process's preamble (its interpreter and what it does before it starts the pool's forkserver), alone;
2. its imports (``main_imports``: those after the forkserver's start, as ``synergy batch`` starts it first thing,
   :mod:`pipeline.batch.forkserver`; 0 where the preamble holds them) and its start-up (finding and checking the
   clips) while the pool's forkserver warms up on another core (its interpreter, the plugins, the robot and a short
   rehearsal retarget: once, whatever the number of workers); then the workers fork from it (each its own start, on
   its own core): ``max(imports + main, zygote) + fork``;
3. the dataset step's warm-up (:class:`pipeline.batch.dataset.DatasetWarmup`) from the end of the main start-up,
   on the core the forkserver leaves free; what is left of it when the clips start runs beside them: with fewer
   workers than cores on a free core, otherwise the ``workers + 1`` threads share the cores and the clips lose what
   it takes from them; what does not fit before the last clip's end follows it;
4. the clips, handed out largest first (by bytes, as the batch does: no read), each to the first free worker;
5. the dataset step in the main process, with the CPU time it takes once warmed up, and the summary tables;
6. the teardown: the forkserver stopped and reaped where the batch left it running (``synergy batch``, and the
   benchmark's batch child, end it as the clips are back, ``BatchOptions.end_forkserver``: it then exits beside the
   dataset step and this part is 0) and the batch process's exit (both without their final garbage collections:
   :mod:`pipeline.batch.teardown`).

:func:`bound` is what no schedule of these parts can beat on ``cores`` cores: the serial parts, plus the larger of
the longest chain (start-up, a fork, the largest clip) and the rest's CPU time spread over every core.

Not modelled in :func:`predict`: handing tasks and rows between processes (about a millisecond per clip, measured
separately), the core that the clips' tail frees for the warm-up (:func:`tail` weighs it: the alternative of pausing
the warm-up while every worker is busy), the interpreter's exit, and anything a busy machine adds. A
measured wall time on a quiet machine close to the prediction says the model has every part; a larger one on a
busy machine is the load.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple


@dataclass(frozen=True)
class BatchParts:
    """The CPU time [s] of each part of a batch (see the module docstring)."""

    preamble: float
    """The batch process until it starts the forkserver (all of its imports where it starts it later)."""
    main_startup: float
    zygote: float
    """The pool's forkserver, from its start to warm (:data:`pipeline.batch.zygote.REPORT` ``cpu_s``)."""
    fork: float
    """A worker forked from it, to its first task."""
    frames: tuple[int, ...]
    sizes: tuple[int, ...]
    """Per clip, its bytes (the order the clips are handed out in)."""
    clips: tuple[float, ...]
    """Per clip, in a worker (with one worker, so no other worker shares the machine)."""
    warmup: float
    dataset_warm: float
    dataset_cold: float
    """The dataset step in a process that has not run the feature plugin before (the step without a warm-up)."""
    summary: float
    teardown: float = 0.0
    """The forkserver's stop and the batch process's exit, after the summary."""
    main_imports: float = 0.0
    """The batch process's imports after it started the forkserver, before its start-up (beside the warm-up)."""


class Schedule(NamedTuple):
    makespan: float
    """[s] from the first clip's start to the last clip's end."""
    first_back: float
    """[s] from the first clip's start to the first clip's end."""


def schedule(sizes: Sequence[int], seconds: Sequence[float], workers: int) -> Schedule:
    """The clips (``seconds`` each) on ``workers`` processes, largest first by ``sizes`` (ties in the order given),
    each clip to the first free worker."""
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i], i))
    free = [0.0] * workers
    ends: list[float] = []
    for i in order:
        w = free.index(min(free))
        free[w] += seconds[i]
        ends.append(free[w])
    return Schedule(max(ends), min(ends)) if ends else Schedule(0.0, 0.0)


def tail_idle(sizes: Sequence[int], seconds: Sequence[float], workers: int) -> float:
    """[core s] the idle worker time at the end of :func:`schedule`: each worker's wait from its last clip's end to
    the last clip's end."""
    order = sorted(range(len(sizes)), key=lambda i: (-sizes[i], i))
    free = [0.0] * workers
    for i in order:
        w = free.index(min(free))
        free[w] += seconds[i]
    return sum(max(free) - f for f in free) if order else 0.0


def tail(parts: BatchParts, workers: int, cores: int) -> dict[str, float]:
    """The warm-up beside the clips (as :func:`predict`) against pausing it while every worker is busy and resuming
    it once fewer clips run than cores: ``left_s`` (its CPU left as the clips start), ``tail_idle_s`` (the idle worker
    time at the clips' end, :func:`tail_idle`), and the wall time of the clips and what follows them before the
    dataset step (the warm-up's rest) each way, ``beside_s`` and ``paused_s``: paused, the clips run unslowed, the
    warm-up gets the tail's idle cores and the rest follows the clips alone."""
    main = parts.main_imports + parts.main_startup
    ready = max(main, parts.zygote) + parts.fork
    left = max(0.0, parts.warmup - (ready - main))
    plan = schedule(parts.sizes, parts.clips, workers)
    idle = tail_idle(parts.sizes, parts.clips, workers) if workers > 1 else plan.makespan * (cores - 1)
    clips, rest = overlap(plan.makespan, left, workers, cores)
    paused = plan.makespan + max(0.0, left - idle)  # (one worker: the free core is idle all along)
    return {"left_s": round(left, 3), "tail_idle_s": round(idle, 3), "beside_s": round(clips + rest, 3),
            "paused_s": round(paused, 3)}


def overlap(makespan: float, warmup: float, workers: int, cores: int) -> tuple[float, float]:
    """(the clips' end, the warm-up's remainder after it) [s] when ``warmup`` CPU seconds of the warm-up are left as
    the clips start: each of the ``workers + 1`` threads gets ``min(1, cores / (workers + 1))`` of a core."""
    share = min(1.0, cores / (workers + 1))
    if warmup <= makespan:  # it ends before the clips: they lost (1 - share) of a core for warmup / share seconds
        return makespan + warmup * (1 - share) / share, 0.0
    return makespan / share, warmup - makespan  # the clips ran at share all along; so did the warm-up


def predict(parts: BatchParts, workers: int, cores: int, warmup: bool = True) -> dict[str, float]:
    """Each phase's predicted wall time [s] with ``workers`` on ``cores`` free cores, and ``total``; ``warmup``
    False: the dataset step as without the warm-up (``dataset_cold``, after the clips)."""
    if not 1 <= workers <= cores or cores < 2:
        raise ValueError(f"the model covers 1..cores workers on 2+ cores, got {workers} on {cores} cores")
    main = parts.main_imports + parts.main_startup
    ready = max(main, parts.zygote) + parts.fork
    plan = schedule(parts.sizes, parts.clips, workers)
    if warmup:
        left = max(0.0, parts.warmup - (ready - main))  # the forkserver left a core free
        clips, rest = overlap(plan.makespan, left, workers, cores)
        dataset = parts.dataset_warm + rest
    else:
        clips, dataset = plan.makespan, parts.dataset_cold
    phases = {"preamble": parts.preamble, "startup": ready, "clips": clips, "dataset": dataset,
              "summary": parts.summary, "teardown": parts.teardown}
    phases["total"] = sum(phases.values())
    return {k: round(v, 3) for k, v in phases.items()}


def bound(parts: BatchParts, workers: int, cores: int) -> float:
    """[s] the least wall time any schedule of ``parts`` can take with ``workers`` on ``cores`` free cores: the
    serial parts (preamble, the warm dataset step, summary, teardown) plus the larger of the chain (the start-up
    and a fork, then the clips on ``workers``: no less than the largest clip, nor than their sum over ``workers``)
    and the CPU time of everything that can run meanwhile (the main imports and start-up, the forkserver, a fork per
    worker, the dataset warm-up, the clips) over ``cores``."""
    if not 1 <= workers <= cores:
        raise ValueError(f"the bound covers 1..cores workers, got {workers} on {cores} cores")
    serial = parts.preamble + parts.dataset_warm + parts.summary + parts.teardown
    main = parts.main_imports + parts.main_startup
    ready = max(main, parts.zygote) + parts.fork
    chain = ready + max(max(parts.clips, default=0.0), sum(parts.clips) / workers)
    spread = (main + parts.zygote + workers * parts.fork + parts.warmup + sum(parts.clips)) / cores
    return round(serial + max(chain, spread), 3)


def for_goal(parts: BatchParts, one_worker_s: float, cores: int, goal: float = 1.7) -> dict[str, float]:
    """What a ``goal`` speedup of 2 workers over ``one_worker_s`` (the 1-worker batch's time) needs of ``parts``:

    * ``needed_2_workers_s``: the 2 workers' time it needs, beside :func:`bound` (``bound_2_workers_s``) and the
      bound's chain alone (``chain_2_workers_s``: the serial parts, the start-up, the clips on 2 workers);
    * ``cpu_to_cut_s``: the CPU time of what runs beside the clips that would have to go, with nothing else changed,
      for the bound's CPU term to allow it (work that a 1-worker batch does on its free core, such as the dataset
      warm-up, shortens only the 2 workers' time);
    * ``fixed_s`` and ``fixed_s_max``: the serial parts and the start-up (the forkserver, a fork) as they are, and
      the most they may take for the goal with the clips as they are, perfectly balanced and nothing beside them:
      ``(C - goal * M) / (goal - 1)`` with ``C`` the clips' CPU time and ``M`` the larger of the largest clip and
      ``C / 2`` (negative: no start-up can reach it with these clips).
    """
    needed = one_worker_s / goal
    serial = parts.preamble + parts.dataset_warm + parts.summary + parts.teardown
    main = parts.main_imports + parts.main_startup
    ready = max(main, parts.zygote) + parts.fork
    total = sum(parts.clips)
    most = max(max(parts.clips, default=0.0), total / 2)
    spread = main + parts.zygote + 2 * parts.fork + parts.warmup + total
    return {"needed_2_workers_s": round(needed, 3), "bound_2_workers_s": bound(parts, 2, cores),
            "chain_2_workers_s": round(serial + ready + most, 3),
            "cpu_to_cut_s": round(max(0.0, spread - cores * (needed - serial)), 3),
            "fixed_s": round(serial + ready, 3), "fixed_s_max": round((total - goal * most) / (goal - 1), 3)}
