"""The ids :mod:`synergy_gym` registers, and how: right after ``gymnasium/__init__.py`` has run.

:func:`watched_spec` finds gymnasium's spec with the other finders and wraps its loader: the wrapper runs the
module, puts the real loader back on the module (``__loader__``, ``__spec__.loader``), takes the watcher out of
``sys.meta_path`` and calls :func:`register_quietly`. :func:`register_envs` registers each id of :data:`ENVS` by its
``module:Class`` string, so the env modules (and MuJoCo, Pinocchio) are imported by ``gymnasium.make``, not by
``import gymnasium``; an id whose top-level package is not installed (the CPG biped is a distribution of its own) is
left out. A failure is one warning (none where warnings are errors, ``-W error``); ``import gymnasium`` itself
never fails because of it.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Sequence
from importlib.machinery import ModuleSpec
from importlib.util import find_spec
from types import ModuleType
from typing import Any

from synergy_gym import OPT_OUT_ENV, GymnasiumWatcher

ENVS: dict[str, tuple[str, str]] = {
    "synergy/Punch-v0": ("plugins.punch.gym_env", "PunchGymEnv"),
    "synergy/CPGBiped-v0": ("synergy_cpg_biped.gym_env", "CPGBipedEnv"),
}
"""Id -> (module, class), as plugins/punch/gym_env.py and synergy_cpg_biped/gym_env.py register them on import."""


def _installed(module: str) -> bool:
    try:
        return find_spec(module.split(".")[0]) is not None
    except (ImportError, ValueError):
        return False


def register_envs() -> list[str]:
    """Register each installed id of :data:`ENVS` not registered yet; the ids it registered."""
    from gymnasium.envs.registration import register, registry

    added = []
    for env_id, (module, cls) in ENVS.items():
        if env_id not in registry and _installed(module):
            register(env_id, entry_point=f"{module}:{cls}")
            added.append(env_id)
    return added


def register_quietly() -> None:
    """:func:`register_envs`, with any failure turned into one warning."""
    try:
        register_envs()
    except Exception as exc:
        warnings.warn(f"synergy_gym: the synergy/* Gymnasium ids are not registered ({type(exc).__name__}: {exc}); "
                      f"import plugins.punch.gym_env first, or set {OPT_OUT_ENV}=1 to skip this", RuntimeWarning,
                      stacklevel=2)


class RegisteringLoader:
    """gymnasium's own loader, registering the ids after it has executed the module (all else delegated)."""

    def __init__(self, loader: Any) -> None:
        self.loader = loader

    def __getattr__(self, name: str) -> Any:
        return getattr(self.loader, name)

    def create_module(self, spec: ModuleSpec) -> ModuleType | None:
        create = getattr(self.loader, "create_module", None)
        return create(spec) if create is not None else None

    def exec_module(self, module: ModuleType) -> None:
        self.loader.exec_module(module)
        module.__loader__ = self.loader  # no trace of the wrapper left on the module
        if module.__spec__ is not None:
            module.__spec__.loader = self.loader
        sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, GymnasiumWatcher)]  # its work is done
        try:
            register_quietly()
        except Exception:  # its warning made an error (python -W error): gymnasium is imported all the same
            return


def watched_spec(watcher: GymnasiumWatcher, name: str, path: Sequence[str] | None,
                 target: ModuleType | None) -> ModuleSpec | None:
    """The spec the other finders of ``sys.meta_path`` give ``name``, with a :class:`RegisteringLoader` (the spec as
    found where its loader cannot execute a module). The watcher stays until the module is executed: a
    ``find_spec("gymnasium")`` that only checks whether gymnasium is installed does not use it up."""
    for finder in sys.meta_path:
        if finder is watcher:
            continue
        find = getattr(finder, "find_spec", None)
        spec: ModuleSpec | None = find(name, path, target) if find is not None else None
        if spec is not None:
            if spec.loader is not None and hasattr(spec.loader, "exec_module"):
                spec.loader = RegisteringLoader(spec.loader)  # type: ignore[assignment]
            return spec
    return None
