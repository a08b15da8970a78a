"""Reading an artifact folder's two files defensively: bounded memory, one ArtifactError naming the file.

``meta.json`` is read only up to :data:`MAX_META_BYTES` and must be a JSON object (deeply nested or
otherwise unparsable text is an error, not a RecursionError). ``arrays.npz`` members are checked before a
byte of array data is read: the zip entry's declared size, the npy header (no object dtype, a shape whose
byte count is what the entry holds) and a total budget of :data:`MAX_ARRAY_BYTES`; the data are then read
with the entry's own size as the limit, so a zip bomb or a header lying about its shape never allocates
more than the budget.
"""

from __future__ import annotations

import json
import math
import zipfile
import zlib
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.errors import ArtifactError

MAX_META_BYTES = 16 << 20
"""meta.json larger than this (16 MiB; a real one is a few kB) is refused."""
MAX_ARRAY_BYTES = 1 << 30
"""The arrays of one artifact may hold at most this many bytes (1 GiB) once decompressed."""

_FIX = "rerun the stage that wrote it (synergy run ... --force)"


def _bad(path: Path, problem: str) -> ArtifactError:
    return ArtifactError(f"{path}: {problem}; {_FIX}", path=str(path))


def read_json_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path`` (at most MAX_META_BYTES); ArtifactError for anything else."""
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_META_BYTES + 1)
    except OSError as exc:
        raise ArtifactError(f"{path}: cannot be read ({exc.strerror or exc}); check the file",
                            path=str(path)) from None
    if len(data) > MAX_META_BYTES:
        raise _bad(path, f"larger than {MAX_META_BYTES >> 20} MiB, not a synergy meta.json")
    try:
        value = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise _bad(path, f"not valid JSON ({' '.join(str(exc).split())[:200]})") from None
    except RecursionError:
        raise _bad(path, "JSON nested too deeply") from None
    if not isinstance(value, dict):
        raise _bad(path, f"holds a JSON {type(value).__name__}, expected an object")
    return value


def _member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, path: Path, budget: int) -> np.ndarray:
    where = f"{path} member {info.filename}"
    if info.file_size > budget:
        raise _bad(path, f"member {info.filename} declares {info.file_size} bytes, more than the "
                   f"{MAX_ARRAY_BYTES >> 20} MiB an artifact may hold")
    with zf.open(info) as fh:
        try:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"npy format version {version}")
        except (ValueError, SyntaxError, TypeError) as exc:
            raise ArtifactError(f"{where}: not a valid npy header ({exc}); {_FIX}", path=str(path)) from None
        if dtype.hasobject:
            raise ArtifactError(f"{where}: holds Python objects (pickled data are never loaded); {_FIX}",
                                path=str(path))
        nbytes = math.prod(shape) * dtype.itemsize
        held = info.file_size - fh.tell()
        if nbytes != held:
            raise ArtifactError(f"{where}: the npy header says shape {shape} of {dtype} ({nbytes} bytes) but "
                                f"the entry holds {held} bytes; {_FIX}", path=str(path))
        data = fh.read(nbytes)
    if len(data) != nbytes:
        raise ArtifactError(f"{where}: truncated ({len(data)} of {nbytes} bytes); {_FIX}", path=str(path))
    arr = np.frombuffer(data, dtype=dtype).reshape(shape, order="F" if fortran else "C")
    return arr.copy()


def read_arrays(path: Path, names: Collection[str]) -> dict[str, np.ndarray]:
    """The members ``<name>.npy`` of the npz at ``path`` for each of ``names`` present (others ignored)."""
    try:
        with zipfile.ZipFile(path) as zf:
            infos = {i.filename: i for i in zf.infolist()}
            wanted = [infos[f"{n}.npy"] for n in names if f"{n}.npy" in infos]
            total = sum(i.file_size for i in wanted)
            if total > MAX_ARRAY_BYTES:
                raise _bad(path, f"its arrays declare {total} bytes, more than the {MAX_ARRAY_BYTES >> 20} "
                           "MiB an artifact may hold")
            out: dict[str, np.ndarray] = {}
            budget = MAX_ARRAY_BYTES
            for info in wanted:
                out[info.filename[:-4]] = _member(zf, info, path, budget)
                budget -= info.file_size
            return out
    except ArtifactError:
        raise
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, NotImplementedError, RuntimeError,
            zlib.error) as exc:
        detail = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise ArtifactError(f"{path}: cannot be read ({detail}); {_FIX}", path=str(path)) from None
