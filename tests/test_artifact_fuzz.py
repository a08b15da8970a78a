"""Fuzzed ``meta.json`` and ``arrays.npz`` give the project's own ArtifactError, never another exception (#16).

Deterministic (``derandomize``): the same examples every run.
"""

from __future__ import annotations

import io
import json
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.errors import ArtifactError
from pipeline.store import Provenance, content_hash, load_artifact, save_artifact

from .conftest import sample_artifacts

PROV = Provenance(stage="retarget", plugin="riley", plugin_version="1")
ARTIFACT = sample_artifacts()[1]  # a robot trajectory: arrays, names, a float rate, a mapping
with tempfile.TemporaryDirectory() as _tmp:
    save_artifact(ARTIFACT, Path(_tmp) / "a", PROV)
    META = json.loads((Path(_tmp) / "a" / "meta.json").read_text())
    NPZ = (Path(_tmp) / "a" / "arrays.npz").read_bytes()

FUZZ = settings(max_examples=150, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
JSON = st.recursive(st.none() | st.booleans() | st.integers(-2**70, 2**70) | st.floats(allow_nan=False)
                    | st.text(max_size=8),
                    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
                    max_leaves=12)
KEYS = sorted(META) + [f"fields.{k}" for k in sorted(META["fields"])]


def _load(folder: Path, meta: bytes, npz: bytes) -> None:
    """Write the two files and load them: success must be the original artifact, failure an ArtifactError."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "meta.json").write_bytes(meta)
    (folder / "arrays.npz").write_bytes(npz)
    try:
        loaded = load_artifact(folder)
    except ArtifactError as exc:
        assert str(folder) in str(exc) and "\n" not in str(exc)
    else:
        assert content_hash(loaded) == META["content_hash"]


def _flipped(data: bytes, cut: int, flips: list[tuple[int, int]]) -> bytes:
    out = bytearray(data[:cut])
    for pos, value in flips:
        if out:
            out[pos % len(out)] = value
    return bytes(out)


@FUZZ
@given(key=st.sampled_from(KEYS), value=JSON, delete=st.booleans())
def test_meta_with_any_value_anywhere_is_loaded_or_refused(tmp_path_factory, key: str, value: Any, delete: bool):
    meta = json.loads(json.dumps(META))
    table, name = (meta["fields"], key.split(".", 1)[1]) if key.startswith("fields.") else (meta, key)
    if delete:
        table.pop(name, None)
    else:
        table[name] = value
    _load(Path(tmp_path_factory.mktemp("meta")), json.dumps(meta).encode(), NPZ)


@FUZZ
@given(cut=st.integers(0, 4000), flips=st.lists(st.tuples(st.integers(0, 1 << 16), st.integers(0, 255)), max_size=6))
def test_corrupted_meta_bytes_are_loaded_or_refused(tmp_path_factory, cut: int, flips: list[tuple[int, int]]):
    text = json.dumps(META, indent=2).encode()
    _load(Path(tmp_path_factory.mktemp("metab")), _flipped(text, min(cut, len(text)), flips), NPZ)


@FUZZ
@given(cut=st.integers(0, len(NPZ)), flips=st.lists(st.tuples(st.integers(0, 1 << 16), st.integers(0, 255)),
                                                     max_size=8))
def test_corrupted_npz_bytes_are_loaded_or_refused(tmp_path_factory, cut: int, flips: list[tuple[int, int]]):
    _load(Path(tmp_path_factory.mktemp("npz")), json.dumps(META).encode(), _flipped(NPZ, cut, flips))


@FUZZ
@given(descr=st.sampled_from(["<f8", "<i8", "|b1", "<f4", "|O", "<U3", "V8", "|S2", "<c16"]),
       shape=st.lists(st.integers(0, 2**40), max_size=3), data=st.binary(max_size=256), fortran=st.booleans(),
       member=st.sampled_from(["joint_pos", "base_pos", "base_quat", "fit_error"]))
def test_npy_members_with_any_header_are_loaded_or_refused(tmp_path_factory, descr: str, shape: list[int],
                                                           data: bytes, fortran: bool, member: str):
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": descr, "fortran_order": fortran, "shape": tuple(shape)})
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf, zipfile.ZipFile(io.BytesIO(NPZ)) as original:
        for info in original.infolist():
            if info.filename != f"{member}.npy":
                zf.writestr(info.filename, original.read(info))
        zf.writestr(f"{member}.npy", header.getvalue() + data)
    _load(Path(tmp_path_factory.mktemp("npy")), json.dumps(META).encode(), buf.getvalue())
