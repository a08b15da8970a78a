"""The local pool's warm parent (issue #24): the process the pool's workers are forked from.

A spawned worker pays for its own start-up: the interpreter, the plugins, Pinocchio and MuJoCo, the robot, and on
its first clip the retarget's lazy imports (SciPy, numba and its compiled kernels); about 1.2-1.6 CPU s, once per
worker. The local pool instead forks its workers from a forkserver that imports this module first
(:func:`pipeline.batch.forkserver.start_forkserver`): at import, when :data:`ENV` holds the batch's config and
sources, it imports MuJoCo without its OpenGL back end (:func:`import_mujoco_headless`: the workers render nothing),
warms itself once as a worker would (:func:`~pipeline.batch.worker.warm_worker`) and rehearses one
short retarget (:func:`rehearse`: the first :data:`REHEARSAL_FRAMES` frames of the batch's smallest clip, into a
temporary folder that is then removed), so that every worker forked from it starts with all of it loaded. The
start-up is then paid once for any number of workers, on one core, while the batch process uses the other.
Once warm, it moves what it holds into the garbage collector's permanent generation (``gc.freeze``, as Python's
documentation advises before forking): the forked workers' collections never walk those objects (nor write to their
pages), and the forkserver's own exit skips its final collections (:mod:`pipeline.batch.teardown`).

The rehearsal writes nothing into the batch and changes no result (a worker runs each clip exactly as a fresh
process would; the tests check the rows and artifacts). Whatever goes wrong here is recorded in :data:`REPORT`,
never raised: a forkserver whose preload raised would break the pool, and the clips report their own errors.
"""

from __future__ import annotations

import gc
import json
import os
import sys
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

ENV = "SYNERGY_BATCH_ZYGOTE"
"""The environment variable that carries ``{"config": ..., "sources": [...]}`` (JSON) to the forkserver."""
REHEARSAL_FRAMES = 24
"""Frames of the rehearsal retarget (enough for riley's whole-clip steps; its cost is not what it warms)."""

REPORT: dict[str, Any] = {"warmed": False}
"""What the warm-up did, as a forked worker inherits it: ``warmed``, ``rehearsed`` (the clip's file name),
``mujoco_headless`` (:func:`import_mujoco_headless`), ``cpu_s`` (this process's CPU time when it was done, from its
start), ``warm_cpu_s`` (when the plugins and the robot were loaded) and ``rehearsal_cpu_s`` (the rehearsal's share),
``frozen`` (the objects it froze for its workers: see the module docstring), ``error``."""


def spec(config: Mapping[str, Any], sources: Sequence[str | Path]) -> str:
    """The value of :data:`ENV` for a batch of ``config`` over ``sources``."""
    return json.dumps({"config": dict(config), "sources": [str(s) for s in sources]}, default=str)


def smallest_clip(sources: Sequence[str | Path], config: Mapping[str, Any]) -> Path | None:
    """The batch's clip with the fewest bytes (cheapest to read), or None when there is none."""
    from pipeline.batch.clips import clip_bytes, find_clips
    from pipeline.batch.worker import registry_for

    clips = find_clips(sources, registry_for(config))
    return min((c.path for c in clips), key=lambda p: clip_bytes(p) or 0, default=None)


def rehearse(clip: Path, config: Mapping[str, Any]) -> dict[str, Any]:
    """Process the first :data:`REHEARSAL_FRAMES` frames of ``clip`` as a worker would, in a temporary folder that
    is removed afterwards; its row."""
    from pipeline.batch.worker import batch_table, process_clip

    short = {**dict(config), "batch": {**batch_table(config), "max_frames": REHEARSAL_FRAMES}}
    with tempfile.TemporaryDirectory(prefix="synergy-zygote-") as tmp:
        return process_clip(str(clip), short, tmp, clip_id="rehearsal")


def import_mujoco_headless() -> bool:
    """Import MuJoCo with its OpenGL back end off (``MUJOCO_GL=disable`` while it imports: it then loads no GLFW,
    about 0.1 CPU s), unless the environment names a back end or MuJoCo is imported already; the variable is
    removed again, so the workers' environment is the batch's. A batch's workers ingest and retarget, and render
    nothing with MuJoCo (:mod:`pipeline.render` makes its own OpenGL context where it renders). True when it
    imported MuJoCo so."""
    if "MUJOCO_GL" in os.environ or "mujoco" in sys.modules:
        return False
    os.environ["MUJOCO_GL"] = "disable"
    try:
        import mujoco  # noqa: F401
    finally:
        del os.environ["MUJOCO_GL"]
    return True


def warm(config: Mapping[str, Any], sources: Sequence[str | Path]) -> None:
    """Warm this process for the batch (see the module docstring); the outcome in :data:`REPORT`."""
    from pipeline.batch.worker import warm_worker

    try:
        REPORT["mujoco_headless"] = import_mujoco_headless()
        warm_worker(config)
        REPORT["warmed"], REPORT["warm_cpu_s"] = True, round(time.process_time(), 3)
        clip = smallest_clip(sources, config)
        if clip is not None:
            row = rehearse(clip, config)
            REPORT["rehearsed"] = clip.name
            REPORT["rehearsal_cpu_s"] = round(time.process_time() - REPORT["warm_cpu_s"], 3)
            if row.get("status") != "ok":
                REPORT["error"] = str(row.get("error", ""))[:300]
    except Exception as exc:  # the clips report their own errors
        REPORT["error"] = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
    REPORT["cpu_s"] = round(time.process_time(), 3)


def warm_from_env() -> None:
    """:func:`warm` with the batch named by :data:`ENV`, then freeze what it loaded (the module docstring); nothing
    when it is unset or not readable."""
    text = os.environ.get(ENV)
    if not text:
        return
    try:
        batch = json.loads(text)
        config, sources = dict(batch["config"]), [str(s) for s in batch["sources"]]
    except (ValueError, KeyError, TypeError) as exc:
        REPORT["error"] = f"{ENV} is not a batch spec ({exc})"
        return
    warm(config, sources)
    from pipeline.batch.teardown import freeze_at_exit

    gc.freeze()
    REPORT["frozen"] = gc.get_freeze_count()
    freeze_at_exit()


warm_from_env()

__all__ = ["ENV", "REHEARSAL_FRAMES", "REPORT", "import_mujoco_headless", "rehearse", "smallest_clip", "spec", "warm",
           "warm_from_env"]
