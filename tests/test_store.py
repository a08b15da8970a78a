from __future__ import annotations

import io
import json
import os
import threading
import zipfile
from pathlib import Path

import numpy as np
import pytest

from pipeline.artifacts import Motion, Policy
from pipeline.errors import ArtifactError, OutputError
from pipeline.store import (
    Provenance,
    atomic_file,
    atomic_folder,
    content_hash,
    load_artifact,
    save_artifact,
    write_text_atomic,
)

from .conftest import sample_artifacts

PROV = Provenance(stage="ingest", plugin="c3d", plugin_version="0.1.0", config_hash="abc",
                  input_hashes={"source": "123"})


def test_meta_records_schema_plugin_and_hashes(tmp_path):
    motion = sample_artifacts()[0]
    meta = save_artifact(motion, tmp_path / "a", PROV)
    on_disk = json.loads((tmp_path / "a" / "meta.json").read_text())
    assert on_disk == meta
    assert on_disk["schema"] == "synergy.artifact/1" and on_disk["kind"] == "motion"
    assert on_disk["schema_version"] == 1 and on_disk["plugin"] == "c3d" and on_disk["plugin_version"] == "0.1.0"
    assert on_disk["config_hash"] == "abc" and on_disk["input_hashes"] == {"source": "123"}
    assert on_disk["content_hash"] == content_hash(motion)
    assert on_disk["arrays"]["markers"]["unit"] == "m"


def test_same_artifact_gives_the_same_bytes(tmp_path):
    motion = sample_artifacts()[0]
    save_artifact(motion, tmp_path / "a", PROV)
    save_artifact(motion, tmp_path / "b", PROV)
    for name in ("arrays.npz", "meta.json"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_npz_loads_without_pickle(tmp_path):
    save_artifact(sample_artifacts()[4], tmp_path / "p", PROV)
    with np.load(tmp_path / "p" / "arrays.npz", allow_pickle=False) as npz:
        assert set(npz.files) == {"theta", "learning_curve"}


def test_failed_write_keeps_the_earlier_folder(tmp_path):
    target = tmp_path / "stage"
    save_artifact(sample_artifacts()[0], target, PROV)
    before = (target / "arrays.npz").read_bytes()
    with pytest.raises(RuntimeError), atomic_folder(target) as tmp:
        (tmp / "arrays.npz").write_bytes(b"partial")
        raise RuntimeError("stage crashed")
    assert (target / "arrays.npz").read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["stage"]


def test_load_errors_name_the_folder_and_fix(tmp_path):
    with pytest.raises(ArtifactError, match=r"no meta.json; expected an artifact folder"):
        load_artifact(tmp_path)
    save_artifact(sample_artifacts()[0], tmp_path / "m", PROV)
    with pytest.raises(ArtifactError, match=r"holds a motion; this stage needs a policy"):
        load_artifact(tmp_path / "m", Policy)
    (tmp_path / "m" / "arrays.npz").write_bytes(b"not a zip")
    with pytest.raises(ArtifactError, match=r"arrays.npz: cannot be read"):
        load_artifact(tmp_path / "m", Motion)


def test_load_rejects_a_newer_schema(tmp_path):
    save_artifact(sample_artifacts()[0], tmp_path / "m", PROV)
    meta = json.loads((tmp_path / "m" / "meta.json").read_text())
    meta["schema_version"] = 99
    (tmp_path / "m" / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match=r"schema version 99"):
        load_artifact(tmp_path / "m")


def test_tampered_array_is_validated_on_load(tmp_path):
    save_artifact(sample_artifacts()[1], tmp_path / "t", PROV)
    with np.load(tmp_path / "t" / "arrays.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["joint_pos"] = arrays["joint_pos"][:, :1]
    np.savez(tmp_path / "t" / "arrays.npz", **arrays)
    with pytest.raises(ArtifactError, match=r"joint_pos has n = 1 but other fields have n = 2"):
        load_artifact(tmp_path / "t")


# -- hostile artifacts and hostile folders (issue #16) ----------------------------------------------------------
def _saved_motion(tmp_path: Path) -> Path:
    folder = tmp_path / "m"
    save_artifact(sample_artifacts()[0], folder, PROV)
    return folder


def _edit_meta(folder: Path, edit) -> None:
    meta = json.loads((folder / "meta.json").read_text())
    (folder / "meta.json").write_text(json.dumps(edit(meta)))


BAD_META = {
    "missing fields": (lambda m: {k: v for k, v in m.items() if k != "fields"},
                       r"meta.json: 'fields' is missing, expected a dict"),
    "string rate": (lambda m: {**m, "fields": {**m["fields"], "rate": "fast"}},
                    r"meta.json: fields.rate is str 'fast', expected float"),
    "a list": (lambda m: [m], r"meta.json: holds a JSON list, expected an object"),
    "deep nesting": (None, r"meta.json: JSON nested too deeply"),
    "kind not a string": (lambda m: {**m, "kind": ["motion"]}, r"meta.json: 'kind' is a list, expected a str"),
    "labels not names": (lambda m: {**m, "fields": {**m["fields"], "labels": {"A": 1}}},
                         r"fields.labels is dict, expected a list of names"),
}


def _break_meta(folder: Path, case: str) -> None:
    edit, _ = BAD_META[case]
    if edit is None:
        (folder / "meta.json").write_text("[" * 200_000 + "]" * 200_000)
    else:
        _edit_meta(folder, edit)


@pytest.mark.parametrize("case", sorted(BAD_META))
def test_malformed_meta_is_one_artifact_error_naming_the_file(tmp_path, case):
    folder = _saved_motion(tmp_path)
    _break_meta(folder, case)
    with pytest.raises(ArtifactError, match=BAD_META[case][1]) as info:
        load_artifact(folder)
    assert str(folder / "meta.json") in str(info.value) and "\n" not in str(info.value)


def _npy(shape: tuple[int, ...], data: bytes) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": shape})
    return buf.getvalue() + data


def _write_npz(path: Path, members: dict[str, bytes]) -> None:
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)


def test_npy_header_lying_about_its_size_is_refused_before_reading(tmp_path):
    folder = _saved_motion(tmp_path)
    _write_npz(folder / "arrays.npz", {"markers.npy": _npy((10**12,), b"\0" * 16)})
    with pytest.raises(ArtifactError, match=r"arrays.npz member markers.npy: the npy header says shape "
                                            r"\(1000000000000,\) of float64 \(8000000000000 bytes\) but the "
                                            r"entry holds 16 bytes"):
        load_artifact(folder)


def test_object_arrays_are_never_unpickled(tmp_path):
    folder = _saved_motion(tmp_path)
    buf = io.BytesIO()
    np.save(buf, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    _write_npz(folder / "arrays.npz", {"markers.npy": buf.getvalue()})
    with pytest.raises(ArtifactError, match=r"markers.npy: holds Python objects"):
        load_artifact(folder)


def write_zip_bomb(path: Path, nbytes: int = (1 << 30) + (64 << 20)) -> None:
    """An npz whose one member inflates to ``nbytes`` of zeros (about 1 MB on disk) behind a true header."""
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf, \
            zf.open("markers.npy", "w", force_zip64=True) as fh:
        fh.write(_npy((nbytes // 8,), b""))
        chunk = bytes(1 << 22)
        for _ in range(nbytes // len(chunk)):
            fh.write(chunk)


def test_zip_bomb_is_refused_from_its_declared_size(tmp_path):
    folder = _saved_motion(tmp_path)
    write_zip_bomb(folder / "arrays.npz")
    assert (folder / "arrays.npz").stat().st_size < 2_000_000
    with pytest.raises(ArtifactError, match=r"arrays.npz: its arrays declare 1140850816 bytes, more than the "
                                            r"1024 MiB an artifact may hold; rerun the stage"):
        load_artifact(folder)


def test_edited_arrays_or_fields_are_caught_by_the_content_hash(tmp_path):
    folder = _saved_motion(tmp_path)
    with np.load(folder / "arrays.npz") as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["markers"] = arrays["markers"] + 0.001
    np.savez(folder / "arrays.npz", **arrays)
    with pytest.raises(ArtifactError, match=r"m: was modified after it was written \(content hash [0-9a-f]{12}\.\.\., "
                                            r"meta.json records [0-9a-f]{12}\.\.\.\); rerun the stage that wrote it "
                                            r"with --force"):
        load_artifact(folder)
    folder = tmp_path / "again"
    save_artifact(sample_artifacts()[0], folder, PROV)
    _edit_meta(folder, lambda m: {**m, "fields": {**m["fields"], "rate": 100.0}})
    with pytest.raises(ArtifactError, match=r"was modified after it was written"):
        load_artifact(folder)


def test_every_kind_round_trips_through_the_hash_check(tmp_path):
    for i, artifact in enumerate(sample_artifacts()):
        save_artifact(artifact, tmp_path / str(i), PROV)
        assert content_hash(load_artifact(tmp_path / str(i))) == content_hash(artifact)


def test_concurrent_saves_of_one_folder_all_succeed_and_leave_no_temporaries(tmp_path):
    artifacts = sample_artifacts()
    target = tmp_path / "stage"
    errors: list[BaseException] = []

    def hammer(k: int) -> None:
        try:
            for _ in range(15):
                save_artifact(artifacts[k % 2], target, PROV)
        except BaseException as exc:  # any error at all fails the test below
            errors.append(exc)

    threads = [threading.Thread(target=hammer, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    assert [p.name for p in tmp_path.iterdir()] == ["stage"]
    assert sorted(p.name for p in target.iterdir()) == ["arrays.npz", "meta.json"]
    assert load_artifact(target).KIND in ("motion", "robot_trajectory")


def test_temporaries_are_unpredictable_and_never_follow_planted_links(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / f".config.toml.tmp-{os.getpid()}").symlink_to(victim)  # the name the old code used
    (out / "config.toml").symlink_to(victim)
    write_text_atomic(out / "config.toml", "new")
    assert victim.read_text() == "precious"
    assert not (out / "config.toml").is_symlink() and (out / "config.toml").read_text() == "new"
    victim_dir = tmp_path / "victim_dir"
    victim_dir.mkdir()
    (victim_dir / "keep").write_text("x")
    (out / "stage").symlink_to(victim_dir, target_is_directory=True)
    save_artifact(sample_artifacts()[0], out / "stage", PROV)
    assert sorted(p.name for p in victim_dir.iterdir()) == ["keep"]
    assert not (out / "stage").is_symlink() and load_artifact(out / "stage").KIND == "motion"
    names = set()
    for _ in range(2):
        with atomic_file(out / "x.txt"):
            names |= {p.name for p in out.iterdir() if p.name.startswith(".x.txt.")}
    assert len(names) == 2 and all(n.startswith(".x.txt.tmp-") for n in names)


def test_os_errors_become_one_line_naming_the_path(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(OutputError, match=rf"^cannot write {blocker}\S*: (File exists|Not a directory); free disk"):
        save_artifact(sample_artifacts()[0], blocker / "stage", PROV)
    with pytest.raises(OutputError, match=rf"^cannot write {blocker}\S*: Not a directory; free disk space"):
        write_text_atomic(blocker / "run.json", "{}")


def test_an_oversized_meta_json_is_refused_without_parsing_it(tmp_path):
    folder = _saved_motion(tmp_path)
    with (folder / "meta.json").open("w") as fh:
        fh.write('{"schema": "' + "x" * (17 << 20) + '"}')
    with pytest.raises(ArtifactError, match=r"meta.json: larger than 16 MiB, not a synergy meta.json"):
        load_artifact(folder)
