"""A numba kernel compiled on its first call, so that importing riley loads no numba (plugin discovery and a batch's
main process import riley: tests/test_cli_startup.py, tests/batch/test_batch_startup.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


class LazyKernel:
    """``LazyKernel(fn)(*args)`` is ``njit(cache=True)(fn)(*args)``, compiled (or loaded from numba's disk cache, keyed
    on ``fn``'s own source file) at the first call."""

    def __init__(self, fn: Callable[..., Any]) -> None:
        self.fn = fn
        self._kernel: Callable[..., Any] | None = None

    def __call__(self, *args: Any) -> Any:
        if self._kernel is None:
            from numba import njit

            self._kernel = njit(cache=True)(self.fn)
        return self._kernel(*args)
