"""A pytest plugin that fails the run when a test opens a path outside the checkout that a bare clone lacks.

Enabled when ``CI=true`` or ``SYNERGY_STRICT_PATHS=1``. A ``sys.addaudithook`` hook sees every ``open``
(``open()``, ``os.open``, ``io.open``) and directory listing (``os.listdir``, ``os.scandir``) of this
process. A path is *outside* when it is

- inside the checkout's parent folder but not inside the checkout (a sibling such as ``../shared``), unless it
  is a hidden sibling (``.cache``, ``.local``, ``.venv``: caches and installs) or, when the temporary folder is
  itself in that parent (a checkout in ``/tmp``), inside the temporary folder;
- inside ``/work/shared``, a folder named ``shared`` beside the checkout, or beside the checkout it was copied
  from (``SYNERGY_ORIGINAL_CHECKOUT``, set by ``.ci/run``), or that original checkout itself.

The folder ``SYNERGY_EXTERNAL_BAGS`` names (the optional suite of real bags) is never outside. Each such open
is recorded with the test that made it (the open itself goes ahead, so code that catches errors cannot hide
it); at the end the run fails (exit status 1) with the list. Subprocesses are not watched:
``.ci/run`` runs the suite on a copy with nothing beside it, where such a read finds no file.
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any

import pytest

EVENTS = frozenset({"open", "os.listdir", "os.scandir"})


def enabled(environ: os._Environ[str] | dict[str, str] = os.environ) -> bool:
    """Whether the guard is on: ``CI=true`` or ``SYNERGY_STRICT_PATHS=1``."""
    return environ.get("CI", "").lower() == "true" or environ.get("SYNERGY_STRICT_PATHS", "") == "1"


def _under(path: str, root: str) -> bool:
    return path == root or path.startswith(root.rstrip(os.sep) + os.sep)


class PathGuard:
    """Decides which paths are outside ``repo`` (see the module docstring) and records the opens of them."""

    def __init__(self, repo: Path, original: Path | None = None, temp: str | None = None,
                 allowed: Path | None = None) -> None:
        self.repo = os.path.abspath(repo)
        self.allowed = os.path.abspath(allowed) if allowed is not None else None
        self.parent = os.path.dirname(self.repo)
        self.temp = os.path.abspath(temp or tempfile.gettempdir())
        self.banned = [os.path.abspath(p) for p in ("/work/shared", os.path.join(self.parent, "shared"))]
        if original is not None:
            original_abs = os.path.abspath(original)
            if not _under(self.repo, original_abs):
                self.banned += [original_abs, os.path.join(os.path.dirname(original_abs), "shared")]
        self.violations: list[tuple[str, str]] = []  # (test id, path)
        self.current = "(collection)"
        self._busy = threading.local()

    def outside(self, path: str) -> bool:
        """Whether opening ``path`` (absolute, or relative to the working directory) reads outside the checkout."""
        path = os.path.abspath(path)
        if _under(path, self.repo) or (self.allowed is not None and _under(path, self.allowed)):
            return False
        if any(_under(path, banned) for banned in self.banned):
            return True
        if self.parent == os.sep or not _under(path, self.parent):
            return False
        if _under(path, self.temp) and _under(self.temp, self.parent):
            return False  # e.g. a checkout in /tmp: its siblings there are temporary folders
        sibling = path[len(self.parent):].lstrip(os.sep).split(os.sep, 1)[0]
        return not sibling.startswith(".")

    def audit(self, event: str, args: tuple[Any, ...]) -> None:
        """The audit hook: record an open or listing of an outside path (never raises)."""
        if event not in EVENTS or not args or getattr(self._busy, "on", False):
            return
        target = args[0]
        if not isinstance(target, (str, bytes, os.PathLike)):
            return  # a file descriptor
        self._busy.on = True
        try:
            path = os.fsdecode(target)
            if event != "open" and path in sys.path:
                return  # the import system listing a sys.path entry (an installed .pth may add one); reading a
                # module from there is still an "open"
            if self.outside(path):
                self.violations.append((self.current, os.path.abspath(path)))
        except Exception:  # an audit hook must not break the code it watches
            pass
        finally:
            self._busy.on = False

    @pytest.hookimpl
    def pytest_runtest_logstart(self, nodeid: str) -> None:
        self.current = nodeid

    @pytest.hookimpl
    def pytest_sessionfinish(self, session: pytest.Session) -> None:
        if not self.violations:
            return
        seen = sorted(set(self.violations))
        lines = "\n".join(f"  {test}: {path}" for test, path in seen)
        sys.stderr.write(f"\nsynergy path guard: {len(seen)} open(s) outside the checkout {self.repo} (a bare clone "
                         f"has none of these; put the data in tests/data/ and resolve it with clip()):\n{lines}\n")
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def install(config: pytest.Config, repo: Path) -> PathGuard | None:
    """Register the guard and its audit hook when :func:`enabled`; audit hooks cannot be removed, so the hook
    stays for the life of the process (it is cheap: one set lookup per event)."""
    if not enabled():
        return None
    original, external = os.environ.get("SYNERGY_ORIGINAL_CHECKOUT"), os.environ.get("SYNERGY_EXTERNAL_BAGS")
    guard = PathGuard(repo, Path(original) if original else None, allowed=Path(external) if external else None)
    sys.addaudithook(guard.audit)
    config.pluginmanager.register(guard, "synergy-path-guard")
    return guard
