"""Worker functions for the fault tests: importable by spawned pool processes and Dask workers."""

from __future__ import annotations

import os
import signal
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.batch import process_clip


def _first(out_dir: str | Path, name: str) -> bool:
    """True for exactly one caller per batch folder (atomic create of a marker file)."""
    try:
        os.close(os.open(Path(out_dir) / name, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
    except FileExistsError:
        return False
    return True


def killed_once(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    """The first clip of the batch kills its own worker process mid-task (SIGKILL); later calls work."""
    if _first(out_dir, "killed-worker"):
        Path(out_dir, "killed-clip").write_text(str(clip_id))
        os.kill(os.getpid(), signal.SIGKILL)
    return process_clip(clip_path, config, out_dir, clip_id=clip_id)


def raises_once(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    """The first clip of the batch raises (a transient failure); Dask's retries run it again."""
    if _first(out_dir, "raised"):
        raise RuntimeError(f"transient failure on {clip_id}")
    return process_clip(clip_path, config, out_dir, clip_id=clip_id)


def zygote_probe(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None
                 ) -> dict[str, Any]:
    """What a pool worker holds before it runs anything: the report of the process it was forked from
    (:mod:`pipeline.batch.zygote`), which of the retarget's libraries are loaded already, its pids, and how many
    objects it inherited frozen (``gc.get_freeze_count``), whether GLFW is loaded and ``MUJOCO_GL`` set."""
    import gc
    import sys

    from pipeline.batch import zygote

    wanted = ("pinocchio", "mujoco", "numba", "pipeline.robot.ik")
    return {"clip": clip_id, "status": "ok", "zygote": dict(zygote.REPORT), "pid": os.getpid(), "ppid": os.getppid(),
            "loaded": [m for m in wanted if m in sys.modules], "frozen": gc.get_freeze_count(),
            "glfw": "glfw" in sys.modules, "mujoco_gl": os.environ.get("MUJOCO_GL")}
