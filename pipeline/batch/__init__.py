"""Batch processing of motion datasets: every clip ingested and retargeted in its own run folder, on a
local process pool or on Dask, then one feature extraction over the whole dataset.

See :func:`run_batch` (the driver), :func:`process_clip` (what a worker runs, one clip) and
:mod:`pipeline.batch.cli` (``synergy batch``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pipeline.batch.clips import Clip, find_clips
    from pipeline.batch.driver import BatchOptions, BatchResult, run_batch
    from pipeline.batch.worker import process_clip

_HOME = {"Clip": "clips", "find_clips": "clips", "BatchOptions": "driver", "BatchResult": "driver",
         "run_batch": "driver", "process_clip": "worker"}


def __getattr__(name: str) -> Any:
    """The package's names, imported on first use (``synergy --help`` imports only :mod:`pipeline.batch.cli`)."""
    if name not in _HOME:
        raise AttributeError(f"module 'pipeline.batch' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"pipeline.batch.{_HOME[name]}"), name)

__all__ = ["BatchOptions", "BatchResult", "Clip", "find_clips", "process_clip", "run_batch"]
