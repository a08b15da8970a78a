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
from pipeline.options import format_value, type_name
from pipeline.plugins import PluginInfo, Registry
from pipeline.redaction import public_options
from pipeline.resources import DEFAULT_ROBOT
from pipeline.run_graph import check_stage_graph
from pipeline.stages import STAGES

RESERVED = ("plugin", "source", "input")


@dataclass(frozen=True)
class RunConfig:
    """The ``[run]`` table."""

    name: str = "run"
    """The run folder's name inside ``output``: one plain folder name (see :func:`check_run_name`)."""
    output: str = "runs"
    robot: str = DEFAULT_ROBOT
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

    def config_hash(self, settings: RunConfig) -> str:
        """The stage's identity for ``--resume`` and a batch's reuse: stage, plugin and version, options, seed,
        source, the robot by name and by its files' contents (:mod:`pipeline.robot.fingerprint`: an edited
        robot.toml or MJCF is a different config), and the files the plugin reads beyond its inputs
        (:meth:`pipeline.stages.StagePlugin.reads`), where it names any."""
        from pipeline.robot.fingerprint import robot_fingerprint
        from pipeline.store import canonical_json, file_sha256, hash_text  # NumPy: not needed to parse a config

        identity = {
            "stage": self.stage, "plugin": self.plugin.name, "version": self.plugin.version,
            "options": public_options(self.options), "robot": settings.robot, "seed": settings.seed,
            "source": self.source, "robot_files": robot_fingerprint(settings.robot),
        }
        reads = self.plugin.cls.reads(self.options, settings.robot)
        if reads:  # a plugin's files beyond its inputs (StagePlugin.reads), by name and contents
            identity["reads"] = [[f"{p.parent.name}/{p.name}", file_sha256(p) if p.is_file() else "absent"]
                                 for p in reads]
        return hash_text(canonical_json(identity))


@dataclass(frozen=True)
class RunPlan:
    """A whole run config, validated: the ``[run]`` table (``settings``) and the resolved stage tables."""

    settings: RunConfig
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
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _to_toml(dataclasses.asdict(value))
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


def coerce(value: Any, tp: Any, where: str, *, finite: bool = True, base: Any = None) -> Any:
    """Check ``value`` (from TOML) against the type hint ``tp``; return it converted.

    With ``finite`` (the default) a NaN or infinite float is an error wherever it appears in ``value``. A
    dataclass hint is a sub-table: ``value`` (a table, or an instance of that dataclass) fills it through
    :func:`build_options`, recursively, so ``where`` = ``"[learn] pgpe"`` reports its keys as ``[learn.pgpe] KEY``
    (each field's own ``finite`` rule applies there); its missing keys take their values from ``base`` (the
    parent's default for that sub-table) when given, else the dataclass's own defaults.
    """
    if _is_config_class(tp):
        return _coerce_table(value, tp, where, base)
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
            if _is_config_class(arg) and isinstance(value, Mapping | arg):
                return _coerce_table(value, arg, where, base if isinstance(base, arg) else None)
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


def _is_config_class(tp: Any) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def table_path(where: str) -> str:
    """The TOML table path of the value ``where`` names: ``"[learn] pgpe"`` -> ``"learn.pgpe"``."""
    if where.startswith("[") and "] " in where:
        table, key = where[1:].split("] ", 1)
        return f"{table}.{key}"
    return where


def _coerce_table(value: Any, cls: type[Any], where: str, base: Any) -> Any:
    """A sub-table (or an already built ``cls``) as an instance of the dataclass ``cls``."""
    if isinstance(value, cls):
        return value
    path = table_path(where)
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a table ([{path}] or {where.rsplit(' ', 1)[-1]} = {{...}}) of "
                          f"{', '.join(f.name for f in dataclasses.fields(cls))}, got {type(value).__name__} "
                          f"{value!r}", key=where, value=value, expected="table")
    return build_options(cls, value, path, "", base=base)


def build_options(cls: type[Any], table: Mapping[str, Any], where: str, plugin: str, *, base: Any = None) -> Any:
    """Fill the dataclass ``cls`` from ``table``: unknown, missing and mistyped keys are errors.

    ``where`` is the table's path (``learn``, or ``learn.pgpe`` for a sub-table); a field whose type is a
    dataclass is filled from a sub-table of the same name (missing: its default; a key the sub-table leaves out
    keeps the value of the field's default). ``base``: an instance of ``cls`` whose values fill the keys
    ``table`` leaves out (None: the class's defaults). A key listed in the class's
    ``moved_options`` (``{"old_key": "sub.key"}``) is refused with its new place. A ``ConfigError`` that the
    class's ``__post_init__`` raises with ``rule`` evidence (:func:`option_error`) is reported as
    ``[where] KEY = VALUE: RULE``; any other ``TypeError``/``ValueError`` from it as ``[where] invalid options``.
    """
    fields = {f.name: f for f in dataclasses.fields(cls)}
    hints = typing.get_type_hints(cls)
    allowed = sorted(fields)
    moved: Mapping[str, str] = getattr(cls, "moved_options", {})
    for key in table:
        if key in moved and key not in fields:
            new_table, _, new_key = f"{where}.{moved[key]}".rpartition(".")
            raise ConfigError(f"[{where}] {key} moved to [{new_table}] {new_key}; write it there (a sub-table "
                              f"[{new_table}], or --set {moved[key]}=... on the stage command)",
                              table=where, key=key, moved_to=f"{new_table}.{new_key}")
        if key not in fields:
            owner = "" if where == "run" or "." in where else f" for plugin {plugin!r}"
            reserved = [] if where == "run" or "." in where else list(_reserved_for(where))
            raise ConfigError(
                f"[{where}] unknown key {key!r}{owner}{_hint(allowed, key)}; allowed keys: "
                f"{', '.join(allowed + reserved) or '(none)'}",
                table=where, key=key, allowed=allowed)
    values: dict[str, Any] = {}
    for name, f in fields.items():
        if name in table:
            values[name] = coerce(table[name], hints[name], f"[{where}] {name}",
                                  finite=not f.metadata.get(ALLOW_NONFINITE, False),
                                  base=getattr(base, name) if base is not None else _default(f))
        elif base is not None:
            values[name] = getattr(base, name)
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            owner = f"[{where}]" if "." in where else f"[{where}] plugin {plugin!r}"
            raise ConfigError(
                f"{owner} needs key {name!r} ({type_name(hints[name])}); add "
                f"`{name} = ...` to the [{where}] table", table=where, key=name)
    invalid = f"[{where}] invalid options" + ("" if "." in where else f" for plugin {plugin!r}")
    try:
        return cls(**values)
    except ConfigError as exc:
        if "rule" not in exc.evidence:
            raise ConfigError(f"{invalid}: {exc}", table=where) from None
        raise ConfigError(f"[{where}] {exc}", **{**exc.evidence, "table": where}) from None
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{invalid}: {exc}", table=where) from None


def _default(f: dataclasses.Field[Any]) -> Any:
    """A field's default value (None when it has none)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def option_error(key: str, value: Any, rule: str) -> ConfigError:
    """The error a Config's ``__post_init__`` raises for one bad option: ``KEY = VALUE: RULE`` (e.g. ``sigma =
    -1.0: must be > 0``); :func:`build_options` prefixes the table, so a config file reports
    ``[learn.pgpe] sigma = -1.0: must be > 0``."""
    return ConfigError(f"{key} = {format_value(value)}: {rule}", key=key, value=value, rule=rule)


def options_table(options: Any) -> dict[str, Any]:
    """A Config dataclass as the TOML table that rebuilds it (sub-configs as sub-tables, tuples as lists,
    paths as strings, unset (None) options left out, secrets redacted): what ``config.toml`` and a policy's
    config hold."""
    return dict(_to_toml(public_options(options)))


def _reserved_for(stage: str) -> tuple[str, ...]:
    return ("plugin", "source") if stage == "ingest" else ("plugin", "input")


def parse_config(raw: Mapping[str, Any], registry: Registry, path: str | None = None) -> RunPlan:
    """Validate a parsed TOML document completely; raise ConfigError on the first problem."""
    tables = ("run", *STAGES)
    for key, value in raw.items():
        if key not in tables:
            raise ConfigError(f"unknown table [{key}]{_hint(list(tables), key)}; allowed tables: "
                              f"{', '.join(tables)}", table=key, allowed=list(tables))
        if not isinstance(value, Mapping):
            raise ConfigError(f"[{key}] must be a table, got {type(value).__name__} {value!r}", table=key)
    settings = build_options(RunConfig, raw.get("run", {}), "run", "run")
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
    return RunPlan(settings=settings, stages=stages, path=path)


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
    """Apply ``table.key=value`` overrides (value parsed as TOML, else taken as a string); a dotted key
    ``learn.pgpe.sigma=0.02`` sets ``sigma`` in the sub-table ``[learn.pgpe]``. ``raw`` is not modified."""
    out = _copy_tables(raw)
    for item in overrides:
        if "=" not in item or "." not in item.split("=", 1)[0]:
            raise ConfigError(f"override {item!r} must look like table.key=value, e.g. execute.duration=5",
                              override=item)
        dotted, text = item.split("=", 1)
        *tables, key = dotted.split(".")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        _set_dotted(out, [*tables, key], value, f"override {item!r}")
    return out


def nest_dotted(options: Mapping[str, Any]) -> dict[str, Any]:
    """``{"pgpe.sigma": 0.02, "episodes": 4}`` as the table ``{"pgpe": {"sigma": 0.02}, "episodes": 4}`` (for
    :func:`build_options`; scripts that take options as ``key=value`` arguments)."""
    out: dict[str, Any] = {}
    for dotted, value in options.items():
        _set_dotted(out, dotted.split("."), value, f"option {dotted!r}")
    return out


def _set_dotted(root: dict[str, Any], path: list[str], value: Any, what: str) -> None:
    """Set ``root[path[0]]...[path[-1]] = value``, making the sub-tables on the way; a ConfigError starting with
    ``what`` when one of them is already a value."""
    node = root
    for depth, table in enumerate(path[:-1]):
        node = node.setdefault(table, {})
        if not isinstance(node, dict):
            raise ConfigError(f"{what}: [{'.'.join(path[:depth + 1])}] is not a table", key=".".join(path))
    node[path[-1]] = value


def _copy_tables(raw: Mapping[str, Any]) -> dict[str, Any]:
    return {k: _copy_tables(v) if isinstance(v, Mapping) else v for k, v in raw.items()}
