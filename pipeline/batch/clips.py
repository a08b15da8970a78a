"""Finding the clips of a dataset and choosing the ingest plugin of each.

A clip is a file whose suffix an ingest plugin lists in ``suffixes`` (``.c3d``, ``.trc``, ``.bvh``, ``.bag``,
``.mcap``, ...) or a ROS 2 bag folder (a folder holding ``metadata.yaml`` or ``*.db3`` / ``*.mcap`` files,
read as one clip). Folders are searched recursively; a ROS 2 bag folder is not descended into.
"""

from __future__ import annotations

import glob
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from pipeline.errors import ConfigError
from pipeline.plugins import Registry

_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")


@dataclass(frozen=True)
class Clip:
    """One clip of a batch: its id (the name of its run folder), the source and its format suffix."""

    id: str
    path: Path
    suffix: str  # ".c3d", ".db3" for a ROS 2 folder, ...


def safe_clip_id(text: str) -> str:
    """A run folder name from ``text``: unsafe characters as ``_``, no leading or trailing ``-``/``.``
    (so never ``.``, ``..`` or a hidden name), ``clip`` when nothing is left."""
    return _UNSAFE.sub("_", text).strip("-.") or "clip"


def known_suffixes(registry: Registry) -> dict[str, list[str]]:
    """Suffix -> ingest plugin names (sorted) that read it."""
    out: dict[str, list[str]] = {}
    for name in registry.names("ingest"):
        for suffix in getattr(registry.get("ingest", name).cls, "suffixes", ()):
            out.setdefault(suffix.lower(), []).append(name)
    return out


def bag_folder_suffix(path: Path) -> str | None:
    """The suffix a ROS 2 bag folder is read as (".db3" or ".mcap"), or None if ``path`` is not one."""
    if not path.is_dir():
        return None
    if any(path.glob("*.db3")):
        return ".db3"
    if any(path.glob("*.mcap")):
        return ".mcap"
    if (path / "metadata.yaml").is_file():
        return ".db3"
    return None


def clip_suffix(path: Path) -> str:
    return bag_folder_suffix(path) or path.suffix.lower()


def clip_bytes(path: str | Path) -> int | None:
    """The clip's size in bytes (a ROS 2 bag folder: its files together), or None when it cannot be read: the
    local pool's stand-in for its length in the longest-first schedule, known without reading the clip."""
    path = Path(path)
    try:
        if path.is_dir():
            return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
        return path.stat().st_size
    except OSError:
        return None


def _walk(root: Path, suffixes: Iterable[str]) -> list[Path]:
    wanted = set(suffixes)
    if root.is_file():
        return [root] if root.suffix.lower() in wanted else []
    if bag_folder_suffix(root) is not None:
        return [root]
    found: list[Path] = []
    for child in sorted(root.iterdir()):
        if child.name.startswith("."):
            continue
        found.extend(_walk(child, wanted) if child.is_dir() else
                     ([child] if child.suffix.lower() in wanted else []))
    return found


def find_clips(sources: Sequence[str | Path], registry: Registry) -> list[Clip]:
    """Clips under the folders, files or glob patterns in ``sources``, in sorted order, with unique ids.

    The id is the path relative to the folder given (or to the glob's fixed part), without the suffix,
    with separators as ``-`` (see :func:`safe_clip_id`); a second clip with the same id gets its suffix
    appended.
    """
    suffixes = known_suffixes(registry)
    pairs: list[tuple[Path, Path]] = []  # (clip path, base it is named relative to)
    for source in sources:
        text = str(source)
        if glob.has_magic(text):
            matches = sorted(Path(m) for m in glob.glob(text, recursive=True))
            base = Path(_fixed_part(text))
            if not matches:
                raise ConfigError(f"batch: the pattern {text!r} matches nothing; check the path",
                                  pattern=text)
            pairs.extend((p, base) for m in matches for p in _walk(m, suffixes))
        else:
            path = Path(text)
            if not path.exists():
                raise ConfigError(f"batch: {text} does not exist; pass a folder, a file or a glob pattern "
                                  "(quote it so the shell does not expand it)", path=text)
            base = path.parent if path.is_file() or bag_folder_suffix(path) else path
            pairs.extend((p, base) for p in _walk(path, suffixes))
    if not pairs:
        raise ConfigError(f"batch: no clips found in {', '.join(map(str, sources))}; clips are files ending in "
                          f"{', '.join(sorted(suffixes))} or ROS 2 bag folders", sources=[str(s) for s in sources])
    clips: list[Clip] = []
    seen: set[str] = set()
    for path, base in sorted(set(pairs)):
        suffix = clip_suffix(path)
        try:
            rel = path.relative_to(base)
        except ValueError:
            rel = Path(path.name)
        stem = rel.with_suffix("") if path.is_file() else rel
        clip_id = safe_clip_id(str(stem).replace(os.sep, "-"))
        if clip_id in seen:
            clip_id = f"{clip_id}-{suffix.lstrip('.')}"
        n = 2
        while clip_id in seen:
            clip_id, n = f"{clip_id}-{n}", n + 1
        seen.add(clip_id)
        clips.append(Clip(id=clip_id, path=path.resolve(), suffix=suffix))
    return clips


def _fixed_part(pattern: str) -> str:
    parts = Path(pattern).parts
    fixed: list[str] = []
    for part in parts:
        if glob.has_magic(part):
            break
        fixed.append(part)
    return str(Path(*fixed)) if fixed else "."


def choose_ingest(clip_suffix_: str, configured: str | None, registry: Registry) -> str:
    """The config's ingest plugin if it reads this suffix, else the first plugin (by name) that does."""
    readers = known_suffixes(registry).get(clip_suffix_, [])
    if configured is not None and configured in readers:
        return configured
    if not readers:
        raise ConfigError(f"no ingest plugin reads {clip_suffix_!r} files; installed ingest plugins: "
                          f"{', '.join(registry.names('ingest'))}", suffix=clip_suffix_)
    return readers[0]
