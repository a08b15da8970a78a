"""A robot's fingerprint: one SHA-256 over the files that define it, so a stage's config hash changes when the robot
does.

A stage's result depends on its robot's ``robot.toml`` (limits, targets, defaults such as riley's
``trunk_lean_share`` or the squat's ``xi_gain``) and on its MJCF. Naming the robot alone in the config hash let
``--resume`` (and a batch's reuse of a clip) keep results made with an older robot.toml. The fingerprint covers the
``robot.toml``, the ``mjcf`` and ``scene`` files it names (wherever they lie), every ``*.xml`` beside it, and every
existing file those XML files name in a ``file="..."``
attribute (includes, meshes, textures: relative to the XML's folder, or to its ``meshdir`` / ``texturedir``),
followed once each. Other files in the robot's folder (README, licence, sources, generators, and data such as
HOAP-2's shipped ``punch_policy/``, which the punch executor declares as a file it reads,
:meth:`pipeline.stages.StagePlugin.reads`, hashed into that stage's config hash) do not enter it.
"""

from __future__ import annotations

import hashlib
import re
import tomllib
from pathlib import Path

from pipeline.robot.description import find_robot

_FILE = re.compile(r'\bfile\s*=\s*"([^"]+)"')
_DIRS = re.compile(r'\b(?:meshdir|texturedir|assetdir)\s*=\s*"([^"]+)"')


def robot_files(name_or_path: str | Path) -> list[Path]:
    """The files the fingerprint covers, in the order hashed: robot.toml, its ``mjcf`` and ``scene``, then the XML
    files beside it (sorted), each followed by what it names, depth first."""
    toml = find_robot(name_or_path)
    files: list[Path] = [toml]
    seen = {toml.resolve()}
    try:
        named_by_toml = tomllib.loads(toml.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        named_by_toml = {}  # the robot's own loader reports a bad robot.toml; the fingerprint then covers its bytes
    declared = [toml.parent / str(named_by_toml[k]) for k in ("mjcf", "scene") if isinstance(named_by_toml.get(k), str)]
    pending = [*declared, *sorted(toml.parent.glob("*.xml"))]
    while pending:
        path = pending.pop(0)
        real = path.resolve()
        if real in seen or not path.is_file():
            continue
        seen.add(real)
        files.append(path)
        if path.suffix.lower() != ".xml":
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        roots = [path.parent, *(path.parent / d for d in _DIRS.findall(text))]
        named = [root / name for name in _FILE.findall(text) for root in roots]
        pending[:0] = [p for p in named if p.is_file()]
    return files


def robot_fingerprint(name_or_path: str | Path) -> str:
    """SHA-256 (hex) over :func:`robot_files`: each file's name relative to the robot's folder, then its bytes."""
    files = robot_files(name_or_path)
    base = files[0].parent
    digest = hashlib.sha256()
    for path in files:
        try:
            label = path.resolve().relative_to(base.resolve()).as_posix()
        except ValueError:
            label = path.name
        data = path.read_bytes()
        digest.update(f"{label}\0{len(data)}\0".encode())
        digest.update(data)
    return digest.hexdigest()
