"""Reading what a run or batch folder holds: stage metadata, key numbers, plots and videos."""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.artifact_files import read_arrays, read_json_object
from pipeline.errors import ArtifactError, ConfigError

STAGE_DIR = re.compile(r"^\d\d_[a-z_]+$")
IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif",
               ".svg": "image/svg+xml"}
VIDEO_TYPES = {".mp4": "video/mp4", ".webm": "video/webm"}


@dataclass
class StageInfo:
    """One ``NN_<stage>`` folder: its meta, the run.json entry, key numbers, images and videos."""

    folder: Path
    meta: dict[str, Any]
    run_entry: dict[str, Any]
    numbers: dict[str, Any]
    images: list[Path] = field(default_factory=list)
    videos: list[Path] = field(default_factory=list)


@dataclass
class RunInfo:
    folder: Path
    config_text: str
    run_json: dict[str, Any]
    stages: list[StageInfo]
    manifest: dict[str, Any] | None


def read_json(path: Path) -> dict[str, Any] | None:
    """The JSON object in ``path`` (size- and depth-bounded), or None when it is missing or not one."""
    if not path.is_file():
        return None
    try:
        return read_json_object(path)
    except ArtifactError:
        return None


def is_run_folder(folder: Path) -> bool:
    return (folder / "run.json").is_file() or any(STAGE_DIR.match(p.name) for p in folder.iterdir() if p.is_dir())


def is_batch_folder(folder: Path) -> bool:
    return (folder / "batch.json").is_file() or ((folder / "clips").is_dir() and (folder / "summary.csv").is_file())


def flatten(value: Any, prefix: str = "", out: dict[str, Any] | None = None, depth: int = 0) -> dict[str, Any]:
    """Scalars of a nested mapping as ``a.b`` keys; long lists become a count."""
    out = {} if out is None else out
    if isinstance(value, Mapping):
        for key, item in value.items():
            flatten(item, f"{prefix}.{key}" if prefix else str(key), out, depth + 1)
    elif isinstance(value, list | tuple):
        if len(value) <= 6 and all(isinstance(v, int | float | str | bool) for v in value):
            out[prefix] = list(value)
        else:
            out[prefix] = f"{len(value)} items"
    elif value is None or isinstance(value, int | float | str | bool):
        out[prefix] = value
    return out


def _short_arrays(folder: Path, meta: Mapping[str, Any]) -> dict[str, Any]:
    """Small 1-D arrays (e.g. recon_error per M) as lists; larger ones as their shape."""
    out: dict[str, Any] = {}
    small = [name for name, spec in meta.get("arrays", {}).items() if len(spec.get("shape", [])) == 1
             and spec["shape"][0] <= 40]
    try:  # bounded: member sizes and npy headers are checked before anything is decompressed
        arrays = read_arrays(folder / "arrays.npz", small)
    except ArtifactError:
        arrays = {}
    for name, values in arrays.items():
        if values.ndim == 1 and values.size <= 40 and values.dtype.kind in "biuf":
            out[f"array {name}"] = [round(float(v), 6) for v in values]
    for name, spec in meta.get("arrays", {}).items():
        if name not in small:
            out[f"array {name}"] = "×".join(str(s) for s in spec.get("shape", [])) + f" {spec.get('unit', '')}".rstrip()
    return out


def read_stage(folder: Path, run_entry: dict[str, Any]) -> StageInfo:
    meta = read_json(folder / "meta.json") or {}
    numbers: dict[str, Any] = {}
    if "motion" in run_entry:
        numbers.update(flatten(run_entry["motion"], "motion"))
    numbers.update(flatten(meta.get("fields", {})))
    numbers.update(_short_arrays(folder, meta))
    files = sorted(p for p in folder.iterdir() if p.is_file())
    return StageInfo(folder=folder, meta=meta, run_entry=run_entry, numbers=numbers,
                     images=[p for p in files if p.suffix.lower() in IMAGE_TYPES],
                     videos=[p for p in files if p.suffix.lower() in VIDEO_TYPES])


def read_run(folder: Path) -> RunInfo:
    if not folder.is_dir():
        raise ConfigError(f"report: {folder} is not a folder; pass a run folder (runs/<name>) or a batch folder",
                          path=str(folder))
    run_json = read_json(folder / "run.json") or {}
    entries = {Path(s.get("folder", "")).name: s for s in run_json.get("stages", [])}
    stages = [read_stage(p, entries.get(p.name, {})) for p in sorted(folder.iterdir())
              if p.is_dir() and STAGE_DIR.match(p.name) and (p / "meta.json").is_file()]
    config = folder / "config.toml"
    return RunInfo(folder=folder, config_text=config.read_text() if config.is_file() else "", run_json=run_json,
                   stages=stages, manifest=read_json(folder / "manifest.json"))
