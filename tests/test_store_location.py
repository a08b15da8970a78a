"""The content hash (pipeline.store) is of what a clip holds, not of where it lies: one file at two paths gives
one hash (so run folders move and caches hit), a changed byte or option gives another, old folders still load."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

from pipeline.artifacts import Motion
from pipeline.config import RunPlan, parse_config
from pipeline.errors import ArtifactError
from pipeline.plugins import get_registry
from pipeline.runner import Runner
from pipeline.stages import StageContext
from pipeline.store import (
    Provenance,
    artifact_arrays,
    artifact_values,
    canonical_json,
    content_hash,
    load_artifact,
    save_artifact,
)
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig

from .conftest import clip

CLIP = clip("cmu_basketball_dribble_shoot.c3d")
PROV = Provenance(stage="ingest", plugin="c3d", plugin_version="0.1.0")


def _ingest(path: Path, **options: object) -> Motion:
    motion = C3dIngester(C3dIngesterConfig(plot=False, **options)).ingest(path, StageContext())  # type: ignore[arg-type]
    assert isinstance(motion, Motion)
    return motion


def _copies(tmp_path: Path) -> tuple[Path, Path]:
    a, b = tmp_path / "here" / "clip.c3d", tmp_path / "elsewhere" / "deeper" / "renamed.c3d"
    for path in (a, b):
        path.parent.mkdir(parents=True)
        shutil.copyfile(CLIP, path)
    return a, b


def test_one_clip_at_two_paths_hashes_the_same(tmp_path: Path) -> None:
    a, b = _copies(tmp_path)
    ma, mb = _ingest(a), _ingest(b)
    assert ma.source["file"] == str(a) and mb.source["file"] == str(b)  # where it lay is still recorded
    assert content_hash(ma) == content_hash(mb)
    assert content_hash(ma, with_location=True) != content_hash(mb, with_location=True)  # the path was in it
    meta_a = save_artifact(ma, tmp_path / "run_a", PROV)
    meta_b = save_artifact(mb, tmp_path / "run_b", PROV)
    assert meta_a["content_hash"] == meta_b["content_hash"]
    loaded = load_artifact(tmp_path / "run_b")
    assert isinstance(loaded, Motion) and loaded.source["file"] == str(b)


def test_a_changed_byte_or_option_hashes_differently(tmp_path: Path) -> None:
    a, b = _copies(tmp_path)
    data = bytearray(b.read_bytes())
    data[-1] ^= 0x01  # the last byte of the last block
    b.write_bytes(bytes(data))
    ma, mb = _ingest(a), _ingest(b)
    assert ma.source["sha256"] != mb.source["sha256"]
    assert content_hash(ma) != content_hash(mb)
    assert content_hash(_ingest(a, up_axis="x")) != content_hash(ma)  # an option that changes what it holds


def test_two_runs_of_one_clip_at_two_paths_record_one_ingest_hash(tmp_path: Path) -> None:
    a, b = _copies(tmp_path)
    for name, path in (("a", a), ("b", b)):
        raw = {"run": {"name": name, "output": str(tmp_path / "runs")},
               "ingest": {"plugin": "c3d", "source": str(path), "plot": False}}
        Runner(parse_config(raw, get_registry())).run()
    meta = [json.loads((tmp_path / "runs" / n / "01_ingest" / "meta.json").read_text()) for n in "ab"]
    assert meta[0]["content_hash"] == meta[1]["content_hash"]
    assert meta[0]["input_hashes"] == meta[1]["input_hashes"]  # the file's sha256


def test_resuming_with_the_clip_moved_reruns_only_the_ingest(tmp_path: Path) -> None:
    a, b = _copies(tmp_path)

    def config(source: Path) -> RunPlan:
        return parse_config({"run": {"name": "r", "output": str(tmp_path / "runs")},
                             "ingest": {"plugin": "c3d", "source": str(source), "plot": False},
                             "retarget": {"plugin": "riley", "plot": False}}, get_registry())

    first = Runner(config(a)).run()
    moved = Runner(config(b), resume=True).run()
    assert [s.skipped for s in first.stages] == [False, False]
    assert [s.skipped for s in moved.stages] == [False, True]  # the ingest's config names the path; the rest hits
    assert moved.stages[0].content_hash == first.stages[0].content_hash


def _hash_as_before(motion: Motion) -> str:
    """The content hash as earlier versions computed it: every value field, the source's path included."""
    digest = hashlib.sha256(motion.KIND.encode())
    for name, arr in sorted(artifact_arrays(motion).items()):
        digest.update(name.encode())
        digest.update(str(arr.dtype).encode() + str(arr.shape).encode())
        digest.update(arr.tobytes())
    digest.update(canonical_json(artifact_values(motion)).encode())
    return digest.hexdigest()


def test_a_folder_written_with_the_earlier_hash_still_loads(tmp_path: Path) -> None:
    motion = _ingest(_copies(tmp_path)[0])
    folder = tmp_path / "old"
    save_artifact(motion, folder, PROV)
    meta = json.loads((folder / "meta.json").read_text())
    assert meta["content_hash"] != _hash_as_before(motion)
    (folder / "meta.json").write_text(json.dumps({**meta, "content_hash": _hash_as_before(motion)}))
    assert content_hash(load_artifact(folder)) == content_hash(motion)
    (folder / "meta.json").write_text(json.dumps({**meta, "content_hash": "0" * 64}))
    with pytest.raises(ArtifactError, match="was modified after it was written"):
        load_artifact(folder)
