"""Synergy's Gymnasium ids without an import: ``gymnasium.make("synergy/Punch-v0")`` and ``"synergy/CPGBiped-v0"``.

Gymnasium 1.x loads no ``gymnasium.envs`` entry points, so the installation carries ``synergy_gym.pth``, whose one
line calls :func:`install` at interpreter start unless ``SYNERGY_NO_GYM_REGISTRATION`` is set. :func:`install` puts
a :class:`GymnasiumWatcher` first in ``sys.meta_path``; until ``gymnasium`` is imported it costs each import one
string comparison, and then it is gone. This module runs at every interpreter start, so it imports nothing (``os``
and ``sys`` are loaded already) and never raises; the rest is in :mod:`synergy_gym.registration`, imported with
gymnasium.
"""

from __future__ import annotations

import os
import sys

TYPE_CHECKING = False  # typing itself is not imported at interpreter start (mypy reads this name as True)
if TYPE_CHECKING:
    from collections.abc import Sequence
    from importlib.machinery import ModuleSpec
    from types import ModuleType

OPT_OUT_ENV = "SYNERGY_NO_GYM_REGISTRATION"


class GymnasiumWatcher:
    """A ``sys.meta_path`` finder that finds nothing itself: for ``gymnasium`` it hands the import system
    gymnasium's spec with its loader wrapped to register the ids (and leave ``sys.meta_path``) once it has run."""

    def find_spec(self, name: str, path: Sequence[str] | None = None,
                  target: ModuleType | None = None) -> ModuleSpec | None:
        if name != "gymnasium":
            return None
        try:
            from synergy_gym.registration import watched_spec

            return watched_spec(self, name, path, target)
        except Exception:
            sys.meta_path[:] = [f for f in sys.meta_path if f is not self]
            return None  # the import system goes on and finds gymnasium (not registered, never broken)


def install() -> None:
    """Register the ids when gymnasium is imported (now, if it is already); nothing with $SYNERGY_NO_GYM_REGISTRATION
    set or when a watcher is already installed. Never raises."""
    try:
        if os.environ.get(OPT_OUT_ENV):
            return
        if "gymnasium" in sys.modules:
            from synergy_gym.registration import register_quietly

            register_quietly()
        elif not any(isinstance(f, GymnasiumWatcher) for f in sys.meta_path):
            sys.meta_path.insert(0, GymnasiumWatcher())
    except Exception:
        return
