"""``synergy plugins [NAME]``: the installed plugins, the ones that failed to load, and one plugin's options.

``NAME`` may be ``STAGE:NAME`` (or ``--stage STAGE``) where two stages have a plugin of that name. The options
come from the plugin's ``Config`` dataclass (:func:`pipeline.options.describe_options`), so what is listed is
what a run config accepts.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from pipeline.errors import ConfigError


def _find(name: str, stage: str | None) -> Any:
    """The :class:`~pipeline.plugins.PluginInfo` for ``[STAGE:]NAME``; a ConfigError naming the choices."""
    from pipeline.plugins import get_registry
    from pipeline.stages import STAGES

    registry = get_registry()
    if ":" in name:
        stage, name = name.split(":", 1)
    if stage is not None:
        if stage not in STAGES:
            raise ConfigError(f"unknown stage {stage!r}; stages are {', '.join(STAGES)}", stage=stage)
        try:
            return registry.get(stage, name)
        except Exception as exc:
            raise ConfigError(str(exc), stage=stage, name=name) from None
    matches = [info for info in registry.all() if info.name == name]
    if len(matches) > 1:
        stages = [m.stage for m in matches]
        raise ConfigError(f"{len(matches)} plugins are named {name!r}, in stages {', '.join(stages)}; ask for one "
                          f"as {stages[0]}:{name} (or pass --stage {stages[0]})", name=name, stages=stages)
    if not matches:
        import difflib

        names = sorted({info.name for info in registry.all()})
        close = difflib.get_close_matches(name, names, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        failed = "".join(f"; plugin {b.name!r} ({b.source}) is installed but failed to load: {b.error}"
                         for b in registry.broken if b.name == name)
        raise ConfigError(f"no plugin is named {name!r}{hint}; installed: {', '.join(names)}{failed}", name=name)
    return matches[0]


def _detail(info: Any) -> tuple[dict[str, Any], str]:
    from pipeline.options import describe_options, format_value

    options = describe_options(info.cls.Config)
    notable = list(getattr(info.cls, "notable_defaults", ()))
    payload = {"ok": True, "plugin": {**info.as_dict(), "options": [o.as_dict() for o in options],
                                      "notable_defaults": notable}}
    lines = [f"{info.stage}:{info.name} {info.version} - {info.cls.describe()}", f"source: {info.source}"]
    if not options:
        lines.append("no options")
        return payload, "\n".join(lines)
    cells = [(o.name, o.type, "(required)" if o.required else format_value(o.default), o.unit or "-")
             for o in options]
    widths = [min(28, max(len(r[i]) for r in [*cells, ("option", "type", "default", "unit")])) for i in range(4)]
    lines.append(f"{'option':{widths[0]}}  {'type':{widths[1]}}  {'default':{widths[2]}}  {'unit':{widths[3]}}  doc")
    for (name, tp, default, unit), o in zip(cells, options, strict=True):
        doc = o.doc + (f" Allowed: {', '.join(format_value(v) for v in o.allowed)}." if o.allowed else "")
        doc += " (printed under \"defaults used\" when left unset)" if name in notable else ""
        lines.append(f"{name:{widths[0]}}  {tp:{widths[1]}}  {default:{widths[2]}}  {unit:{widths[3]}}  {doc}")
    lines.append(f"set them in the [{info.stage}] table of a run config, or --set KEY=VALUE on `synergy {info.stage}`")
    nested = next((o.name for o in options if "." in o.name), None)
    if nested is not None:
        table, key = nested.rsplit(".", 1)
        lines.append(f"a dotted option is a key of a sub-table: {nested} is `{key} = ...` in [{info.stage}.{table}] "
                     f"(--set {nested}=...)")
    return payload, "\n".join(lines)


def _listing() -> tuple[dict[str, Any], str]:
    from pipeline.plugins import get_registry

    registry = get_registry()
    rows = [i.as_dict() for i in registry.all()]
    broken = [b.as_dict() for b in registry.broken]
    lines = [f"{'stage':9} {'name':14} {'version':9} source"]
    lines += [f"{r['stage']:9} {r['name']:14} {r['version']:9} {r['source']}" for r in rows]
    if broken:
        lines.append("failed to load (skipped; SYNERGY_DISABLE_PLUGINS=NAME or --no-external-plugins silences them):")
        lines += [f"  {b['name']} ({b['source']}): {b['error']}" for b in broken]
    lines.append("options of one plugin: synergy plugins NAME (or STAGE:NAME)")
    return {"ok": True, "plugins": rows, "broken": broken}, "\n".join(lines)


def cmd_plugins(args: argparse.Namespace) -> int:
    """List the plugins (and the broken ones), or with NAME every option of that plugin."""
    if args.name:
        payload, text = _detail(_find(args.name, args.stage))
    elif args.stage:
        raise ConfigError("--stage needs a plugin NAME: synergy plugins NAME --stage STAGE")
    else:
        payload, text = _listing()
    print(json.dumps(payload, indent=2, default=str) if args.json else text)
    return 0


def add_plugins_command(sub: Any, common: Any) -> None:
    """Add ``synergy plugins [NAME] [--stage STAGE]`` to the subcommands ``sub``."""
    p = common(sub.add_parser("plugins", help="list installed plugins, or one plugin's options"))
    p.add_argument("name", nargs="?", default=None, metavar="NAME",
                   help="show every option of this plugin (STAGE:NAME where two stages share the name)")
    p.add_argument("--stage", default=None, help="the stage of NAME, where two stages have a plugin of that name")
    p.set_defaults(func=cmd_plugins)
