"""A worker function that never finishes: it records its pid, then sleeps (for the orphaned-worker test)."""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def sleeper(clip_path: str, config: Mapping[str, Any], out_dir: str, clip_id: str | None = None) -> dict[str, Any]:
    """Write ``<out_dir>/<clip_id>.pid`` (atomically) and sleep for ten minutes."""
    tmp = Path(out_dir) / f".{clip_id}.pid.part"
    tmp.write_text(str(os.getpid()))
    os.replace(tmp, Path(out_dir) / f"{clip_id}.pid")
    time.sleep(600)
    return {"clip": clip_id, "status": "ok"}
