"""The only place plugins are found, registered and checked.

Built-in plugins and third-party ones are found the same way: modules named in the entry-point group
``synergy`` (``[project.entry-points.synergy]`` in a ``pyproject.toml``). Each module is registered
with pluggy, its hook implementations are validated against :mod:`pipeline.hookspecs`
(``check_pending``), and every stage class it returns is checked and indexed by (stage, name).

One broken plugin does not brick the CLI: :func:`get_registry` isolates each installed plugin, so one that
fails to import, implements an unknown hook or returns an invalid class is reported once on stderr, listed by
``synergy plugins`` with its error, and refused only when a run asks for it. Two plugins claiming one name
stay a hard error (which one to run cannot be decided). ``SYNERGY_DISABLE_PLUGINS=name[,name...]`` (entry-point
or distribution names) skips plugins before they are imported; ``SYNERGY_NO_EXTERNAL_PLUGINS=1`` (the CLI's
``--no-external-plugins``) loads only the plugins of the ``synergy`` distribution itself, like pytest's
``-p no:NAME``.
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import importlib
import os
import re
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from types import ModuleType
from typing import Any

import pluggy

from pipeline import hookspecs
from pipeline.errors import PluginError
from pipeline.stages import STAGE_BASES, STAGES, StagePlugin

ENTRY_POINT_GROUP = "synergy"
BUILTIN_DISTRIBUTION = "synergy"
DISABLE_ENV = "SYNERGY_DISABLE_PLUGINS"
NO_EXTERNAL_ENV = "SYNERGY_NO_EXTERNAL_PLUGINS"
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass(frozen=True)
class PluginInfo:
    """One stage implementation and where it came from."""

    stage: str
    name: str
    cls: type[StagePlugin]
    version: str
    source: str  # "<distribution> <version> (<module>)" or "<module>"
    module: str

    def as_dict(self) -> dict[str, Any]:
        return {"stage": self.stage, "name": self.name, "version": self.version, "source": self.source,
                "module": self.module, "class": f"{self.cls.__module__}.{self.cls.__qualname__}",
                "description": self.cls.describe(),
                "options": [f.name for f in dataclasses.fields(self.cls.Config)]}


@dataclass(frozen=True)
class BrokenPlugin:
    """An installed plugin that could not be loaded, and why (reported, never run)."""

    name: str  # the entry-point name
    source: str
    error: str

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "source": self.source, "error": self.error}


class Registry:
    """Stage implementations by (stage, name), and the installed plugins that failed to load."""

    def __init__(self, manager: pluggy.PluginManager, plugins: Iterable[PluginInfo],
                 broken: Iterable[BrokenPlugin] = ()) -> None:
        self.manager = manager
        self.broken: tuple[BrokenPlugin, ...] = tuple(broken)
        self._by_key: dict[tuple[str, str], PluginInfo] = {}
        for info in plugins:
            key = (info.stage, info.name)
            if key in self._by_key:
                other = self._by_key[key]
                raise PluginError(
                    f"two {info.stage} plugins are named {info.name!r}: one from {other.source}, one from "
                    f"{info.source}; uninstall one of them or rename its class's `name`",
                    stage=info.stage, name=info.name, sources=[other.source, info.source])
            self._by_key[key] = info

    def get(self, stage: str, name: str) -> PluginInfo:
        if stage not in STAGES:
            raise PluginError(f"unknown stage {stage!r}; stages are {', '.join(STAGES)}", stage=stage)
        info = self._by_key.get((stage, name))
        if info is None:
            allowed = self.names(stage)
            hint = _did_you_mean(name, allowed)
            failed = "".join(f"; plugin {b.name!r} ({b.source}) is installed but failed to load: {b.error}"
                             for b in self.broken)
            raise PluginError(
                f"unknown {stage} plugin {name!r}; installed {stage} plugins: "
                f"{', '.join(allowed) or '(none)'}{hint} (see `synergy plugins`){failed}",
                stage=stage, name=name, allowed=allowed, broken=[b.as_dict() for b in self.broken])
        return info

    def names(self, stage: str) -> list[str]:
        return sorted(n for (s, n) in self._by_key if s == stage)

    def ingesters_for(self, suffix: str) -> list[str]:
        """The ingest plugins (by name, sorted) whose ``suffixes`` list ``suffix`` (lower case, with the dot)."""
        return [n for n in self.names("ingest") if suffix in getattr(self.get("ingest", n).cls, "suffixes", ())]

    def all(self) -> list[PluginInfo]:
        order = {s: i for i, s in enumerate(STAGES)}
        return sorted(self._by_key.values(), key=lambda p: (order[p.stage], p.name))


def _did_you_mean(name: str, allowed: Iterable[str]) -> str:
    close = difflib.get_close_matches(name, list(allowed), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _new_manager() -> pluggy.PluginManager:
    pm = pluggy.PluginManager(hookspecs.PROJECT)
    pm.add_hookspecs(hookspecs)
    return pm


def _register(pm: pluggy.PluginManager, module: ModuleType, name: str, source: str) -> None:
    existing = pm.get_plugin(name)
    if existing is not None:
        raise PluginError(
            f"two plugins are registered as {name!r}: {pm.get_name(existing)} from "
            f"{getattr(existing, '__name__', existing)} and {source}; rename one entry point",
            name=name, sources=[str(getattr(existing, "__name__", existing)), source])
    try:
        pm.register(module, name=name)
    except pluggy.PluginValidationError as exc:
        raise PluginError(f"plugin {name!r} from {source} is invalid: {exc}", name=name,
                          source=source) from None


def _check_hook_names(plugin_name: str, plugin: object, source: str) -> None:
    known = list(hookspecs.HOOK_OF_STAGE.values())
    for attr in dir(plugin):
        if not attr.startswith("synergy_"):
            continue
        fn = getattr(plugin, attr)
        if callable(fn) and hasattr(fn, f"{hookspecs.PROJECT}_impl") and attr not in known:
            raise PluginError(
                f"plugin {plugin_name!r} ({source}) implements unknown "
                f"hook {attr!r}{_did_you_mean(attr, known)}; hooks are: {', '.join(known)}",
                plugin=plugin_name, hook=attr, allowed=known)


def _check_class(cls: Any, stage: str, source: str) -> type[StagePlugin]:
    base = STAGE_BASES[stage]
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise PluginError(f"{source} returned {cls!r} from {hookspecs.HOOK_OF_STAGE[stage]}; expected a "
                          f"subclass of pipeline.stages.{base.__name__}", source=source, stage=stage)
    name = getattr(cls, "name", None)
    if not isinstance(name, str) or not _NAME.match(name):
        raise PluginError(f"{cls.__qualname__} from {source} has name {name!r}; a plugin name is lower "
                          "case letters, digits and underscores, e.g. 'pca'", source=source)
    if not dataclasses.is_dataclass(cls.Config):
        raise PluginError(f"{cls.__qualname__}.Config from {source} is not a dataclass; declare its "
                          "options as a @dataclass", source=source)
    for f in dataclasses.fields(cls.Config):
        if f.name in ("plugin", "source", "input"):
            raise PluginError(f"{cls.__qualname__}.Config from {source} uses the reserved key {f.name!r}",
                              source=source)
    if getattr(cls, "__abstractmethods__", None):
        missing = ", ".join(sorted(cls.__abstractmethods__))
        raise PluginError(f"{cls.__qualname__} from {source} does not implement {missing}", source=source)
    return cls


def _stage_classes(pm: pluggy.PluginManager, name: str, module: ModuleType, source: str) -> list[PluginInfo]:
    """Register one plugin module and check every stage class its hooks return."""
    _register(pm, module, name, source)
    _check_hook_names(name, module, source)
    version = _version_of(source)
    infos: list[PluginInfo] = []
    for stage, hook_name in hookspecs.HOOK_OF_STAGE.items():
        for impl in getattr(pm.hook, hook_name).get_hookimpls():
            if impl.plugin is not module:
                continue
            try:
                classes = impl.function()
            except Exception as exc:
                raise PluginError(f"plugin {name!r} ({source}) failed in {hook_name}: {exc}",
                                  plugin=name) from exc
            for cls in classes or ():
                checked = _check_class(cls, stage, source)
                infos.append(PluginInfo(stage=stage, name=checked.name, cls=checked,
                                        version=getattr(checked, "version", "0") or version,
                                        source=source, module=module.__name__))
    return infos


def build_registry(modules: Iterable[tuple[str, ModuleType, str]], *, isolate: bool = False,
                   broken: Iterable[BrokenPlugin] = ()) -> Registry:
    """Register ``(name, module, source)`` triples and index their stage classes.

    With ``isolate``, a plugin whose hooks or classes are invalid is set aside as a :class:`BrokenPlugin`
    instead of failing the whole registry (``broken`` adds the ones that failed to import).
    """
    pm = _new_manager()
    infos: list[PluginInfo] = []
    failed = list(broken)
    for name, module, source in modules:
        try:
            infos.extend(_stage_classes(pm, name, module, source))
        except PluginError as exc:
            if not isolate:
                raise
            if pm.is_registered(module):
                pm.unregister(module)
            failed.append(BrokenPlugin(name=name, source=source, error=str(exc)))
    try:
        pm.check_pending()
    except pluggy.PluginValidationError as exc:  # pragma: no cover - covered by the name check above
        raise PluginError(f"invalid plugin: {exc}") from None
    return Registry(pm, infos, failed)


def _version_of(source: str) -> str:
    parts = source.split(" ")
    return parts[1] if len(parts) > 1 else "0"


def _disabled() -> set[str]:
    return {n.strip() for n in os.environ.get(DISABLE_ENV, "").split(",") if n.strip()}


def discover(broken: list[BrokenPlugin] | None = None) -> list[tuple[str, ModuleType, str]]:
    """Load every module named in the ``synergy`` entry-point group.

    A module that fails to import is appended to ``broken`` (raised as a :class:`PluginError` when
    ``broken`` is None). Plugins named in ``$SYNERGY_DISABLE_PLUGINS``, and with
    ``$SYNERGY_NO_EXTERNAL_PLUGINS`` every plugin outside the ``synergy`` distribution, are not imported.
    """
    from importlib import metadata  # not needed by `synergy --help`

    disabled = _disabled()
    builtin_only = os.environ.get(NO_EXTERNAL_ENV, "").strip().lower() not in ("", "0", "false", "no")
    found: list[tuple[str, ModuleType, str]] = []
    seen: dict[str, str] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        dist = ep.dist
        dist_name = dist.name if dist is not None else ""
        if ep.name in disabled or dist_name in disabled or (builtin_only and dist_name != BUILTIN_DISTRIBUTION):
            continue
        source = f"{dist_name} {dist.version} ({ep.value})" if dist is not None else ep.value
        if ep.name in seen and seen[ep.name] != source:
            raise PluginError(
                f"two plugins use the entry-point name {ep.name!r}: {seen[ep.name]} and {source}; "
                "uninstall one of them or rename its entry point", name=ep.name,
                sources=[seen[ep.name], source])
        if ep.name in seen:
            continue  # the same distribution seen twice on sys.path
        seen[ep.name] = source
        try:
            module = ep.load()
            if not isinstance(module, ModuleType):
                module = importlib.import_module(ep.module)
        except Exception as exc:
            error = PluginError(f"plugin {ep.name!r} ({source}) failed to import: "
                                f"{type(exc).__name__}: {exc}", name=ep.name, source=source)
            if broken is None:
                raise error from exc
            broken.append(BrokenPlugin(name=ep.name, source=source, error=f"{type(exc).__name__}: {exc}"))
            continue
        found.append((ep.name, module, source))
    return found


def _warn_broken(registry: Registry) -> None:
    for b in registry.broken:
        sys.stderr.write(f"synergy: warning: plugin {b.name!r} ({b.source}) is skipped: {b.error} "
                         f"(uninstall it, or set {DISABLE_ENV}={b.name} to silence this)\n")


@functools.lru_cache(maxsize=1)
def get_registry() -> Registry:
    """The registry of every installed plugin (cached for the process); broken plugins are warned about once."""
    broken: list[BrokenPlugin] = []
    registry = build_registry(discover(broken), isolate=True, broken=broken)
    _warn_broken(registry)
    return registry
