"""Saving and loading artifacts: ``arrays.npz`` + ``meta.json`` in one folder, written atomically.

The npz is written with fixed zip timestamps so that the same artifact gives the same bytes; the
``content_hash`` in ``meta.json`` is the sha256 of the arrays and the value fields (not where an input file lay),
and is what later stages record as their input hash.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import io
import json
import os
import shutil
import tempfile
import types
import typing
import uuid
import zipfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from pipeline.artifact_files import read_arrays, read_json_object
from pipeline.artifacts import ARTIFACT_KINDS, Artifact
from pipeline.errors import ArtifactError, OutputError
from pipeline.locks import folder_lock

META_SCHEMA = "synergy.artifact/1"
ARRAYS_FILE = "arrays.npz"
META_FILE = "meta.json"


@dataclass(frozen=True)
class Provenance:
    """Who made an artifact from what: plugin, its version, the config hash and the input hashes."""

    stage: str
    plugin: str
    plugin_version: str
    config_hash: str = ""
    input_hashes: Mapping[str, str] = field(default_factory=dict)
    extra: Mapping[str, Any] = field(default_factory=dict)


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no whitespace: the text that hashes are taken of."""
    return json.dumps(_jsonable(value), sort_keys=True, separators=(",", ":"), allow_nan=False)


def hash_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def file_sha256(path: Path) -> str:
    """sha256 of a file, or of a folder's files (relative names and bytes, in sorted order)."""
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for file in files:
        if path.is_dir():
            digest.update(str(file.relative_to(path)).encode())
        with file.open("rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
    return digest.hexdigest()


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)
    return value


def npz_bytes(arrays: Mapping[str, np.ndarray]) -> bytes:
    """An npz archive of ``arrays`` whose bytes depend only on the arrays (fixed timestamps)."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            inner = io.BytesIO()
            np.lib.format.write_array(inner, np.ascontiguousarray(arrays[name]), allow_pickle=False)
            zf.writestr(info, inner.getvalue())
    return buf.getvalue()


def artifact_arrays(artifact: Artifact) -> dict[str, np.ndarray]:
    return {f.name: getattr(artifact, f.name) for f in artifact.array_fields()
            if getattr(artifact, f.name) is not None}


def artifact_values(artifact: Artifact) -> dict[str, Any]:
    return {f.name: _jsonable(getattr(artifact, f.name)) for f in artifact.value_fields()}


LOCATION_KEYS: Mapping[str, tuple[str, ...]] = {"source": ("file",)}
"""Value fields (mappings) and their keys that say where an input lay, not what it holds: an ingested Motion's
``source["file"]``. They are kept in the artifact and meta.json but left out of the content hash, so one clip at
two paths hashes the same (its bytes are in ``source["sha256"]``)."""


def content_hash(artifact: Artifact, *, with_location: bool = False) -> str:
    """sha256 over the kind, the array bytes and the value fields, without the :data:`LOCATION_KEYS`.

    ``with_location=True`` gives the hash that earlier versions recorded (the input's path included);
    :func:`load_artifact` still accepts it.
    """
    digest = hashlib.sha256(artifact.KIND.encode())
    for name, arr in sorted(artifact_arrays(artifact).items()):
        digest.update(name.encode())
        digest.update(str(arr.dtype).encode() + str(arr.shape).encode())
        digest.update(np.ascontiguousarray(arr).tobytes())
    values = artifact_values(artifact)
    if not with_location:
        values = _without_location(values)
    digest.update(canonical_json(values).encode())
    return digest.hexdigest()


def _without_location(values: dict[str, Any]) -> dict[str, Any]:
    out = dict(values)
    for name, keys in LOCATION_KEYS.items():
        if isinstance(out.get(name), Mapping):
            out[name] = {k: v for k, v in out[name].items() if k not in keys}
    return out


def _tmp_prefix(target: Path, what: str) -> str:
    return f".{target.name}.{what}-"


def _remove(path: Path) -> None:
    """Remove a folder tree, or a link or file, without following links."""
    if path.is_symlink() or path.is_file():
        path.unlink(missing_ok=True)
    else:
        shutil.rmtree(path, ignore_errors=True)


def _swap_in(tmp: Path, target: Path) -> None:
    """Replace ``target`` by ``tmp`` (two renames under the folder's lock); put the old one back on failure."""
    with folder_lock(target.parent / f".{target.name}.lock", wait=True, what=f"artifact folder {target}"):
        old = None
        if target.exists() or target.is_symlink():
            old = target.parent / f"{_tmp_prefix(target, 'old')}{uuid.uuid4().hex}"
            os.replace(target, old)
        try:
            os.replace(tmp, target)
        except OSError:
            if old is not None:
                os.replace(old, target)
            raise
    if old is not None:
        _remove(old)


@contextlib.contextmanager
def atomic_folder(target: Path) -> Iterator[Path]:
    """Yield a new, private temporary folder beside ``target``; on success it replaces ``target``.

    The temporary folder has an unpredictable name and is created exclusively (``mkdtemp``); the swap
    is two renames under a lock beside ``target``, so concurrent saves of one folder follow each other.
    On an exception the temporary folder is removed and ``target`` (if any) is left as it was; OS errors
    (read-only or full disk) become one-line OutputErrors naming the path.
    """
    target = Path(target)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=_tmp_prefix(target, "tmp")))
    except OSError as exc:
        raise OutputError.from_os(exc, target.parent) from None
    try:
        yield tmp
        os.chmod(tmp, 0o755)
        _swap_in(tmp, target)
    except OSError as exc:
        _remove(tmp)
        raise OutputError.from_os(exc, target) from None
    except BaseException:
        _remove(tmp)
        raise


def is_stale_temp(name: str) -> bool:
    """True for the names :func:`atomic_folder` and :func:`atomic_file` give their temporaries."""
    return name.startswith(".") and (".tmp-" in name or ".old-" in name)


@contextlib.contextmanager
def atomic_file(path: Path) -> Iterator[BinaryIO]:
    """Yield a binary file that replaces ``path`` in one rename when the block ends without an error.

    The temporary file is created exclusively with an unpredictable name (``mkstemp``: O_EXCL, no link
    followed); the rename replaces a link planted at ``path`` instead of writing through it.
    """
    path = Path(path)
    try:
        fd, name = tempfile.mkstemp(dir=path.parent, prefix=_tmp_prefix(path, "tmp"))
    except OSError as exc:
        raise OutputError.from_os(exc, path) from None
    try:
        with os.fdopen(fd, "wb") as fh:
            yield fh
        os.chmod(name, 0o644)
        os.replace(name, path)
    except OSError as exc:
        Path(name).unlink(missing_ok=True)
        raise OutputError.from_os(exc, path) from None
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_file`)."""
    with atomic_file(path) as fh:
        fh.write(text.encode())


def write_artifact_files(artifact: Artifact, folder: Path, provenance: Provenance) -> dict[str, Any]:
    """Write the two files into an existing (temporary) folder; return the meta written."""
    arrays = artifact_arrays(artifact)
    meta: dict[str, Any] = {
        "schema": META_SCHEMA,
        "kind": artifact.KIND,
        "schema_version": artifact.SCHEMA_VERSION,
        "stage": provenance.stage,
        "plugin": provenance.plugin,
        "plugin_version": provenance.plugin_version,
        "config_hash": provenance.config_hash,
        "input_hashes": dict(provenance.input_hashes),
        "content_hash": content_hash(artifact),
        "arrays": {
            f.name: {"shape": list(arrays[f.name].shape), "dtype": str(arrays[f.name].dtype),
                     "unit": f.metadata["unit"], "doc": f.metadata["doc"]}
            for f in artifact.array_fields() if f.name in arrays
        },
        "fields": artifact_values(artifact),
        "extra": _jsonable(dict(provenance.extra)),
    }
    with (folder / ARRAYS_FILE).open("xb") as fh:
        fh.write(npz_bytes(arrays))
    with (folder / META_FILE).open("x") as fh:
        fh.write(json.dumps(meta, indent=2, sort_keys=True, allow_nan=False) + "\n")
    return meta


def save_artifact(artifact: Artifact, folder: Path, provenance: Provenance) -> dict[str, Any]:
    """Save ``artifact`` to ``folder`` atomically (replacing it); return the meta written."""
    with atomic_folder(Path(folder)) as tmp:
        meta = write_artifact_files(artifact, tmp, provenance)
    return meta


def read_meta(folder: Path) -> dict[str, Any]:
    """The checked ``meta.json`` of an artifact folder: a JSON object with this schema, a kind, a
    schema_version, a ``fields`` object and a content_hash; ArtifactError naming the file otherwise."""
    folder = Path(folder)
    meta_path = folder / META_FILE
    if not meta_path.is_file():
        raise ArtifactError(
            f"{folder}: no {META_FILE}; expected an artifact folder written by synergy "
            "(arrays.npz + meta.json) — point at a stage folder such as runs/demo/01_ingest",
            path=str(folder))
    meta = read_json_object(meta_path)
    if meta.get("schema") != META_SCHEMA:
        raise ArtifactError(f"{meta_path}: schema {str(meta.get('schema'))[:80]!r}, expected {META_SCHEMA!r}",
                            path=str(meta_path))
    for key, kind in (("kind", str), ("schema_version", int), ("fields", dict), ("content_hash", str)):
        value = meta.get(key)
        if not isinstance(value, kind) or isinstance(value, bool):
            got = "missing" if key not in meta else f"a {type(value).__name__}"
            raise ArtifactError(f"{meta_path}: {key!r} is {got}, expected a {kind.__name__}; rerun the stage "
                                "that wrote it (--force)", path=str(meta_path), key=key)
    return meta


def load_artifact(folder: Path, expect: type[Artifact] | tuple[type[Artifact], ...] | None = None
                  ) -> Artifact:
    """Load the artifact in ``folder``; check its kind against ``expect`` when given.

    Every problem is one ArtifactError naming the file: a malformed meta.json, a value of the wrong type,
    an unreadable or oversized arrays.npz, arrays that fail the artifact's checks, and an artifact whose
    content hash differs from the one recorded when it was written (a file edited afterwards).
    """
    folder = Path(folder)
    meta = read_meta(folder)
    kind = meta["kind"]
    cls = ARTIFACT_KINDS.get(kind)
    if cls is None:
        raise ArtifactError(f"{folder}: unknown artifact kind {kind[:80]!r}; known kinds: "
                            f"{', '.join(sorted(ARTIFACT_KINDS))}", path=str(folder))
    if meta["schema_version"] != cls.SCHEMA_VERSION:
        raise ArtifactError(f"{folder}: {kind} schema version {meta['schema_version']}, this synergy "
                            f"reads version {cls.SCHEMA_VERSION}; rerun the stage", path=str(folder))
    if expect is not None:
        wanted = expect if isinstance(expect, tuple) else (expect,)
        if cls not in wanted:
            names = " or ".join(w.KIND for w in wanted)
            raise ArtifactError(f"{folder} holds a {kind}; this stage needs a {names}", path=str(folder))
    arrays = read_arrays(folder / ARRAYS_FILE, [f.name for f in cls.array_fields()])
    hints = typing.get_type_hints(cls)
    meta_path = folder / META_FILE
    values: dict[str, Any] = {}
    for f in cls.value_fields():
        if f.name in meta["fields"]:
            values[f.name] = _from_json(meta["fields"][f.name], hints.get(f.name), f"{meta_path}: fields.{f.name}")
    kwargs = {**values, **arrays}
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in kwargs
               and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if missing:
        raise ArtifactError(f"{folder}: {kind} lacks {', '.join(missing)}; rerun the stage that wrote it",
                            path=str(folder), missing=missing)
    try:
        artifact = cls(**kwargs)
    except (TypeError, ValueError) as exc:
        raise ArtifactError(f"{folder}: {exc}", path=str(folder)) from None
    actual = content_hash(artifact)
    if actual != meta["content_hash"] and content_hash(artifact, with_location=True) != meta["content_hash"]:
        raise ArtifactError(
            f"{folder}: was modified after it was written (content hash {actual[:12]}..., meta.json records "
            f"{meta['content_hash'][:12]}...); rerun the stage that wrote it with --force to rebuild it",
            path=str(folder), expected=meta["content_hash"], actual=actual)
    return artifact


_JSON_TYPES: dict[Any, tuple[type, ...]] = {float: (int, float), int: (int,), str: (str,), bool: (bool,)}


def _from_json(value: Any, hint: Any, where: str) -> Any:
    """``value`` from meta.json as the field's type ``hint``; ArtifactError (naming ``where``) if it is not."""
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None and len(args) < len(typing.get_args(hint)):
            return None
        hint, origin = args[0], typing.get_origin(args[0])
    if hint in _JSON_TYPES:
        if not isinstance(value, _JSON_TYPES[hint]) or (hint is not bool and isinstance(value, bool)):
            raise ArtifactError(f"{where} is {type(value).__name__} {str(value)[:40]!r}, expected "
                                f"{hint.__name__}; rerun the stage that wrote it (--force)", where=where)
        return float(value) if hint is float and isinstance(value, int | float) else value
    if origin is tuple:
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise ArtifactError(f"{where} is {type(value).__name__}, expected a list of names; rerun the "
                                "stage that wrote it (--force)", where=where)
        return tuple(value)
    if (origin in (Mapping, dict) or hint in (Mapping, dict)) and not isinstance(value, dict):
        raise ArtifactError(f"{where} is {type(value).__name__}, expected an object; rerun the stage "
                            "that wrote it (--force)", where=where)
    return value
