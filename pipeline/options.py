"""A plugin's options as a user reads them (``synergy plugins NAME``), from its ``Config`` dataclass alone.

One source: each field's type hint and default, and the attribute docstring right below the field::

    duration: float = 10.0
    '''[s] how long a held pose is simulated.'''

A leading ``[unit]`` in that docstring is the option's unit; ``Literal`` types give the allowed values. Field
metadata ``unit``, ``doc`` and ``choices`` (``field(..., metadata={"unit": "m"})``) take precedence, for options
declared without a docstring. The docstrings are read once per class with :mod:`ast` from the class's source;
a class whose source cannot be read (built at run time) still lists its options, without docs.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
import textwrap
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

_UNIT = re.compile(r"^\[([^\]]+)\]\s*")


@dataclass(frozen=True)
class OptionDoc:
    """One option of a plugin: its TOML key, type, default, unit, allowed values and one-line doc."""

    name: str
    type: str
    default: Any  # the TOML value, or None when the option has no default (required)
    required: bool
    unit: str
    allowed: tuple[Any, ...]
    doc: str

    def as_dict(self) -> dict[str, Any]:
        return {"name": self.name, "type": self.type, "default": self.default, "required": self.required,
                "unit": self.unit or None, "allowed": list(self.allowed) or None, "doc": self.doc}


def type_name(tp: Any) -> str:
    """A type hint as the config's error messages spell it: ``float``, ``list of str``, ``'a' | 'b'``."""
    origin = typing.get_origin(tp)
    if origin is Literal:
        return " | ".join(repr(a) for a in typing.get_args(tp))
    if origin in (typing.Union, types.UnionType):
        return " | ".join(type_name(a) for a in typing.get_args(tp))
    if origin in (tuple, list):
        args = [a for a in typing.get_args(tp) if a is not Ellipsis]
        return f"list of {type_name(args[0])}" if args else "list"
    if origin is dict:
        args = list(typing.get_args(tp))
        return f"table of {type_name(args[1])}" if len(args) == 2 else "table"
    if tp is type(None):
        return "none"
    return getattr(tp, "__name__", str(tp))


def allowed_values(tp: Any) -> tuple[Any, ...]:
    """The values a ``Literal`` hint (or an optional one) allows; () for any other type."""
    origin = typing.get_origin(tp)
    if origin is Literal:
        return typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return tuple(v for a in typing.get_args(tp) for v in allowed_values(a))
    return ()


def toml_value(value: Any) -> Any:
    """A default as it is written in a run config (tuples as lists, paths as strings)."""
    if isinstance(value, tuple | list):
        return [toml_value(v) for v in value]
    if isinstance(value, dict):
        return {str(k): toml_value(v) for k, v in value.items()}
    if isinstance(value, Path):
        return str(value)
    return value


_DOCS: dict[type[Any], dict[str, str]] = {}


def field_docstrings(cls: type[Any]) -> dict[str, str]:
    """``{field: docstring}`` of the attribute docstrings in ``cls`` and its dataclass bases ({} without source);
    each class's source is parsed once per process."""
    if cls not in _DOCS:
        _DOCS[cls] = _parse_docstrings(cls)
    return _DOCS[cls]


def _parse_docstrings(cls: type[Any]) -> dict[str, str]:
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if not dataclasses.is_dataclass(klass):
            continue
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = next((n.body for n in ast.walk(tree) if isinstance(n, ast.ClassDef) and n.name == klass.__name__),
                    [])
        for stmt, after in zip(body, [*body[1:], None], strict=True):
            if isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name) \
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) \
                    and isinstance(after.value.value, str):
                docs[stmt.target.id] = inspect.cleandoc(after.value.value)
    return docs


def _unit_and_doc(text: str) -> tuple[str, str]:
    """Split ``"[rad/s] the limit..."`` into the unit and the doc as one line."""
    one_line = " ".join(text.split())
    match = _UNIT.match(one_line)
    if match is None:
        return "", one_line
    return match.group(1), one_line[match.end():]


def describe_options(config_cls: type[Any], defaults: Any = None, prefix: str = "") -> list[OptionDoc]:
    """Every option of a plugin's ``Config`` dataclass, in declaration order. A field whose type is a dataclass
    (a sub-table) is listed as its options, ``sub.key`` (recursively), with the defaults the parent gives it;
    ``defaults`` is the instance whose values are the defaults (the class's own when None)."""
    hints = typing.get_type_hints(config_cls)
    docs = field_docstrings(config_cls)
    out: list[OptionDoc] = []
    for f in dataclasses.fields(config_cls):
        required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        if defaults is not None:
            value = getattr(defaults, f.name)
        elif required:
            value = None
        elif f.default is not dataclasses.MISSING:
            value = f.default
        else:
            value = f.default_factory()  # type: ignore[operator]
        tp = hints.get(f.name, Any)
        if isinstance(tp, type) and dataclasses.is_dataclass(tp):
            out += describe_options(tp, value, f"{prefix}{f.name}.")
            continue
        unit, doc = _unit_and_doc(docs.get(f.name, ""))
        unit = str(f.metadata.get("unit", unit))
        doc = str(f.metadata.get("doc", doc))
        allowed = tuple(f.metadata.get("choices", ())) or allowed_values(tp)
        out.append(OptionDoc(name=prefix + f.name, type=type_name(tp), default=toml_value(value),
                             required=required and defaults is None, unit=unit, allowed=allowed, doc=doc))
    return out


def format_value(value: Any) -> str:
    """A TOML value written inline (``"auto"``, ``true``, ``[1, 2]``, ``{}``); ``none`` for an unset one."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {format_value(v)}" for k, v in value.items()) + "}"
    return repr(value) if isinstance(value, float) else str(value)
