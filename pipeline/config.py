"""The run config: one TOML file, a ``[run]`` table and one table per stage naming its ``plugin``.

::

    [run]
    name = "demo"          # run folder: <output>/<name>
    output = "runs"
    robot = "hoap2"
    seed = 0

    [ingest]
    plugin = "c3d"
    source = "data/cmu_basketball_dribble_shoot.c3d"

    [execute]
    plugin = "mujoco"
    duration = 10.0

Reserved stage keys: ``plugin`` (every stage), ``source`` (ingest: the file to read) and ``input``
(other stages: an artifact folder, or a list of them, to use instead of the previous stage's output).
Every other key fills the plugin's ``Config`` dataclass. The whole file is checked before anything
runs; errors name the table, the key, the bad value and what is allowed.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pipeline.errors import ConfigError, PluginError
from pipeline.options import type_name
from pipeline.plugins import PluginInfo, Registry
from pipeline.redaction import public_options
from pipeline.run_graph import check_stage_graph
from pipeline.stages import STAGES

RESERVED = ("plugin", "source", "input")


@dataclass(frozen=True)
class RunSettings:
    """The ``[run]`` table."""

    name: str = "run"
    """The run folder's name inside ``output``: one plain folder name (see :func:`check_run_name`)."""
    output: str = "runs"
    robot: str = "hoap2"
    seed: int = 0


@dataclass(frozen=True)
class StageConfig:
    """One stage table, resolved: the plugin, its validated options, and the reserved keys."""

    stage: str
    plugin: PluginInfo
    options: Any
    source: str | None = None
    inputs: tuple[str, ...] = ()
    given: tuple[str, ...] = ()
    """The option keys the stage table set; every other option has its default."""

    def defaults_used(self) -> dict[str, Any]:
        """The plugin's ``notable_defaults`` (options whose default surprises) that the table left unset, with the
        values used: the run summary prints them so a default such as select's task is never silent."""
        notable = getattr(self.plugin.cls, "notable_defaults", ())
        return {k: _to_toml(getattr(self.options, k)) for k in notable
                if k not in self.given and hasattr(self.options, k)}

    def as_table(self) -> dict[str, Any]:
        table: dict[str, Any] = {"plugin": self.plugin.name}
        if self.source is not None:
            table["source"] = self.source
        if self.inputs:
            table["input"] = list(self.inputs) if len(self.inputs) > 1 else self.inputs[0]
        table.update(_to_toml(public_options(self.options)))  # secrets redacted
        return table

    def config_hash(self, settings: RunSettings) -> str:
        from pipeline.store import canonical_json, hash_text  # NumPy: not needed to parse a config

        return hash_text(canonical_json({
            "stage": self.stage, "plugin": self.plugin.name, "version": self.plugin.version,
            "options": public_options(self.options), "robot": settings.robot, "seed": settings.seed,
            "source": self.source,
        }))


@dataclass(frozen=True)
class RunConfig:
    settings: RunSettings
    stages: Mapping[str, StageConfig] = field(default_factory=dict)
    path: str | None = None

    def as_toml_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"run": dataclasses.asdict(self.settings)}
        for stage in STAGES:
            if stage in self.stages:
                out[stage] = self.stages[stage].as_table()
        return out

    @property
    def run_dir(self) -> Path:
        return Path(self.settings.output) / self.settings.name


def _to_toml(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _to_toml(v) for k, v in value.items() if v is not None}
    if isinstance(value, tuple | list):
        return [_to_toml(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


def _hint(options: list[str], key: str) -> str:
    close = difflib.get_close_matches(key, options, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


ALLOW_NONFINITE = "allow_nonfinite"
"""Field metadata key: ``field(default=..., metadata={ALLOW_NONFINITE: True})`` lets a float option be NaN/inf."""


def _nonfinite(value: Any, where: str) -> ConfigError:
    return ConfigError(f"{where} is {value!r}; NaN and infinity are not allowed here, set a finite number",
                       key=where, value=value)


def _check_finite(value: Any, where: str) -> None:
    """Raise for a NaN or infinite float anywhere inside ``value`` (tables and lists included)."""
    if isinstance(value, float) and not math.isfinite(value):
        raise _nonfinite(value, where)
    if isinstance(value, Mapping):
        for key, item in value.items():
            _check_finite(item, f"{where}.{key}")
    elif isinstance(value, list | tuple):
        for i, item in enumerate(value):
            _check_finite(item, f"{where}[{i}]")


def coerce(value: Any, tp: Any, where: str, *, finite: bool = True) -> Any:
    """Check ``value`` (from TOML) against the type hint ``tp``; return it converted.

    With ``finite`` (the default) a NaN or infinite float is an error wherever it appears in ``value``.
    """
    if finite:
        _check_finite(value, where)
    origin = typing.get_origin(tp)
    bad = ConfigError(f"{where} must be {type_name(tp)}, got {type(value).__name__} {value!r}",
                      key=where, value=value, expected=type_name(tp))
    if tp is Any:
        return value
    if origin is Literal:
        if value not in typing.get_args(tp):
            raise ConfigError(f"{where} is {value!r}; allowed values: "
                              f"{', '.join(repr(a) for a in typing.get_args(tp))}", key=where, value=value)
        return value
    if origin in (typing.Union, types.UnionType):
        for arg in typing.get_args(tp):
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, where, finite=finite)
            except ConfigError:
                continue
        raise bad
    if origin in (tuple, list):
        if not isinstance(value, list | tuple):
            raise bad
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        items = [coerce(v, args[0], f"{where}[{i}]", finite=finite) if args else v for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise bad
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise bad
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise bad
        return value
    if tp is Path:
        if not isinstance(value, str):
            raise bad
        return Path(value)
    raise bad


def build_options(cls: type[Any], table: Mapping[str, Any], where: str, plugin: str) -> Any:
    """Fill the dataclass ``cls`` from ``table``: unknown, missing and mistyped keys are errors."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    allowed = sorted(fields)
    for key in table:
        if key not in fields:
            owner = "" if where == "run" else f" for plugin {plugin!r}"
            reserved = [] if where == "run" else list(_reserved_for(where))
            raise ConfigError(
                f"[{where}] unknown key {key!r}{owner}{_hint(allowed, key)}; allowed keys: "
                f"{', '.join(allowed + reserved) or '(none)'}",
                table=where, key=key, allowed=allowed)
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name in table:
            values[name] = coerce(table[name], hints[name], f"[{where}] {name}",
                                  finite=not f.metadata.get(ALLOW_NONFINITE, False))
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ConfigError(
                f"[{where}] plugin {plugin!r} needs key {name!r} ({type_name(hints[name])}); add "
                f"`{name} = ...` to the [{where}] table", table=where, key=name)
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"[{where}] invalid options for plugin {plugin!r}: {exc}", table=where) from None


def _reserved_for(stage: str) -> tuple[str, ...]:
    return ("plugin", "source") if stage == "ingest" else ("plugin", "input")


def parse_config(raw: Mapping[str, Any], registry: Registry, path: str | None = None) -> RunConfig:
    """Validate a parsed TOML document completely; raise ConfigError on the first problem."""
    tables = ("run", *STAGES)
    for key, value in raw.items():
        if key not in tables:
            raise ConfigError(f"unknown table [{key}]{_hint(list(tables), key)}; allowed tables: "
                              f"{', '.join(tables)}", table=key, allowed=list(tables))
        if not isinstance(value, Mapping):
            raise ConfigError(f"[{key}] must be a table, got {type(value).__name__} {value!r}", table=key)
    settings = build_options(RunSettings, raw.get("run", {}), "run", "run")
    check_run_name(settings.name)
    _check_robot(settings.robot)
    stages: dict[str, StageConfig] = {}
    for stage in STAGES:
        if stage not in raw:
            continue
        table = dict(raw[stage])
        if "plugin" not in table:
            raise ConfigError(f"[{stage}] needs key 'plugin'; installed {stage} plugins: "
                              f"{', '.join(registry.names(stage)) or '(none)'}", table=stage, key="plugin")
        name = table.pop("plugin")
        if not isinstance(name, str):
            raise ConfigError(f"[{stage}] plugin must be str, got {name!r}", table=stage, key="plugin")
        try:
            info = registry.get(stage, name)
        except PluginError as exc:
            raise ConfigError(f"[{stage}] {exc}", table=stage, key="plugin", value=name) from None
        source = table.pop("source", None) if stage == "ingest" else None
        if stage == "ingest" and source is not None and not isinstance(source, str):
            raise ConfigError(f"[ingest] source must be a file path (str), got {source!r}", table=stage)
        raw_inputs = table.pop("input", None) if stage != "ingest" else None
        inputs = _inputs(raw_inputs, stage)
        options = build_options(info.cls.Config, table, stage, name)
        stages[stage] = StageConfig(stage=stage, plugin=info, options=options, source=source, inputs=inputs,
                                    given=tuple(table))
    if "ingest" in stages and stages["ingest"].source is None:
        raise ConfigError("[ingest] needs key 'source' (the file to read); add `source = \"path/to/file\"`",
                          table="ingest", key="source")
    check_stage_graph(stages)  # every stage gets the artifact it needs, before anything runs
    return RunConfig(settings=settings, stages=stages, path=path)


def check_run_name(name: str) -> None:
    """A run name is one plain folder name inside ``output``: not empty, no separator, not hidden or ``..``."""
    if not name or "/" in name or "\\" in name or "\0" in name or name.startswith(".") or name != name.strip():
        raise ConfigError(
            f"[run] name {name!r} is not a plain folder name: the run folder is <output>/<name>, so the name "
            "must be non-empty, without '/' or '\\', and not start with '.'; set e.g. name = \"demo\" (and "
            "[run] output for the parent folder)", table="run", key="name", value=name)


def _check_robot(name: str) -> None:
    from pipeline.errors import RobotError
    from pipeline.robot.description import find_robot

    try:
        find_robot(name)
    except RobotError as exc:
        raise ConfigError(f"[run] robot: {exc}", table="run", key="robot", value=name) from None


def _inputs(value: Any, stage: str) -> tuple[str, ...]:
    if value is None:
        return ()
    if isinstance(value, str):
        return (value,)
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise ConfigError(f"[{stage}] input must be an artifact folder (str) or a list of them, got {value!r}",
                      table=stage, key="input")


def load_toml(path: Path) -> dict[str, Any]:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {path} does not exist; pass the path of a TOML run config",
                          path=str(path))
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})", path=str(path)) from None


def apply_overrides(raw: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Apply ``table.key=value`` overrides (value parsed as TOML, else taken as a string)."""
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in raw.items()}
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"override {item!r} must look like table.key=value, e.g. execute.duration=5",
                              override=item)
        dotted, text = item.split("=", 1)
        table, key = dotted.split(".", 1)
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        out.setdefault(table, {})
        if not isinstance(out[table], dict):
            raise ConfigError(f"override {item!r}: [{table}] is not a table", override=item)
        out[table][key] = value
    return out
