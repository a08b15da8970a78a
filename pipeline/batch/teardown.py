"""A batch's processes end without the interpreter's final garbage collections (issue #24).

When an interpreter exits, its finalisation runs full garbage collections over every object still alive. A batch's
processes hold a great many (the batch process: SciPy, scikit-learn and Matplotlib from the dataset step; the local
pool's forkserver: Pinocchio, MuJoCo, numba and SciPy), so those collections took 0.3-0.6 s of CPU after the work
was done (measured on the 2-core machine of the issue: 0.41-0.64 s for the batch process, 0.26-0.45 s for the
forkserver), in both the 1- and the 2-worker batch. :func:`freeze_at_exit` moves every tracked object into the
collector's permanent generation (``gc.freeze``) as the interpreter starts to exit, so those collections skip them.

What still happens at exit: every ``atexit`` handler runs (last registered first, so the handlers of libraries
imported after :func:`freeze_at_exit` run before this one), modules are torn
down and objects freed by reference counting as before (files are closed and flushed); only reference cycles left
at exit are not collected, and their memory goes back with the process's (Python does not promise to finalise
objects still alive at exit either). It changes no result: the batch's files are all written, atomically, before.
"""

from __future__ import annotations

import atexit
import gc

_REGISTERED: list[bool] = []


def freeze_at_exit() -> None:
    """Have this process skip the final garbage collections when it exits (see the module docstring); once per
    process, however often it is called. Call it from a process that ends after the batch (``synergy batch``, the
    pool's forkserver), not from a library function in a long-lived one."""
    if not _REGISTERED:
        atexit.register(gc.freeze)
        _REGISTERED.append(True)


__all__ = ["freeze_at_exit"]
