"""The shape of a marker-set file's tables, checked when it is loaded (:func:`plugins.riley.markerset.load_markerset`).

A marker set is hand-written (``synergy markerset draft`` writes a first one to edit), so a missing ``to``, an
offset of two numbers or a keypoint without ``markers`` is likely; each is one :class:`~pipeline.errors.DataError`
naming the file, the table and the key and saying what it should be, before anything is computed from it (rather
than a KeyError or a NumPy shape error out of the keypoint computation). What the values mean is
:mod:`plugins.riley.markerset`'s docstring; whether the markers are in a clip is checked against the clip.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pipeline.errors import DataError

AXES = ("forward", "left", "up")


def _names(value: Any, count: int | None = None) -> bool:
    """A non-empty list of strings (of ``count`` of them, when given)."""
    return isinstance(value, list) and bool(value) and all(isinstance(v, str) for v in value) \
        and (count is None or len(value) == count)


def _fail(path: Path, table: str, key: str, what: str) -> DataError:
    return DataError(f"{path}: [{table}] {key} {what} (docs/marker-sets.md)", path=str(path), key=f"{table}.{key}")


def _check_frame(path: Path, name: str, spec: Any) -> None:
    table = f"frames.{name}"
    if not isinstance(spec, Mapping):
        raise _fail(path, "frames", name, "must be a table with two of forward, left, up")
    if "origin" in spec and not _names(spec["origin"]):
        raise _fail(path, table, "origin", "must be a list of marker labels, e.g. origin = [\"LASI\", \"RASI\"]")
    axes = [a for a in AXES if a in spec]
    if len(axes) < 2:
        raise _fail(path, table, "axes", f"are {axes or 'none'}: give two of forward, left, up, each "
                    "{ from = [...], to = [...] }")
    for axis in axes:
        value = spec[axis]
        if not (isinstance(value, Mapping) and _names(value.get("from")) and _names(value.get("to"))):
            raise _fail(path, table, axis, f"= {value!r} must be {{ from = [...], to = [...] }} (marker labels or "
                        "earlier keypoints: the direction from the mean of from to the mean of to)")
    if "rigid" in spec and not isinstance(spec["rigid"], bool):
        raise _fail(path, table, "rigid", f"= {spec['rigid']!r} must be true or false")


def _check_keypoint(path: Path, name: str, spec: Any) -> None:
    table = f"keypoints.{name}"
    if not isinstance(spec, Mapping):
        raise _fail(path, "keypoints", name, "must be a table with markers = [...]")
    if not _names(spec.get("markers")):
        given = f"= {spec['markers']!r}" if "markers" in spec else "is missing; it"
        raise _fail(path, table, "markers", f"{given} must be a list of marker labels or earlier keypoints (averaged), "
                    "e.g. markers = [\"LHEE\"]")
    offset = spec.get("offset", [0.0, 0.0, 0.0])
    if not (isinstance(offset, list) and len(offset) == 3
            and all(isinstance(v, int | float) and not isinstance(v, bool) for v in offset)):
        raise _fail(path, table, "offset", f"= {offset!r} must be three numbers [m], [x, y, z] in the axes of frame")
    if "frame" in spec and not isinstance(spec["frame"], str):
        raise _fail(path, table, "frame", f"= {spec['frame']!r} must be a [frames.*] name or \"world\"")
    if "scale" in spec and not _names(spec["scale"], 2):
        raise _fail(path, table, "scale", f"= {spec['scale']!r} must be two marker labels, [\"A\", \"B\"]")
    if "optional" in spec and not isinstance(spec["optional"], bool):
        raise _fail(path, table, "optional", f"= {spec['optional']!r} must be true or false")


def check_tables(path: Path, raw: Mapping[str, Any]) -> None:
    """Raise a DataError for the first table of ``raw`` (the parsed file at ``path``) whose shape is wrong."""
    frames, keypoints = raw.get("frames", {}), raw.get("keypoints", {})
    if not isinstance(frames, Mapping) or not isinstance(keypoints, Mapping):
        raise DataError(f"{path}: frames and keypoints must be tables ([frames.NAME], [keypoints.NAME]; "
                        "docs/marker-sets.md)", path=str(path))
    for name, spec in frames.items():
        _check_frame(path, name, spec)
    for name, spec in keypoints.items():
        _check_keypoint(path, name, spec)
    clusters = raw.get("clusters", [])
    if not (isinstance(clusters, list) and all(_names(c) for c in clusters)):
        raise DataError(f"{path}: clusters = {clusters!r} must be a list of marker-label lists, e.g. "
                        "clusters = [[\"A\", \"B\", \"C\"]] (docs/marker-sets.md)", path=str(path), key="clusters")
