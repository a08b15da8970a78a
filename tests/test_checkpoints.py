"""pipeline.checkpoints on its own: the file names a stage may use, the key that ties a checkpoint to its config,
moving another config's checkpoint aside (never deleting it). Through the runner and the punch learner:
tests/test_runner_checkpoints.py."""

from __future__ import annotations

import pytest

from pipeline.checkpoints import StageCheckpoint, checkpoint_folder


def test_checkpoint_file_names_and_keys(tmp_path):
    assert checkpoint_folder(tmp_path / "05_learn") == tmp_path / "05_learn.checkpoint"
    key = {"stage": "learn", "config_hash": "abc", "input_hashes": {}}
    ckpt = StageCheckpoint.beside(tmp_path / "05_learn", key)
    assert ckpt.prepare(use=True) is None and not ckpt.folder.exists()  # nothing there: nothing to do
    for bad in ("checkpoint.json", "meta.json", "arrays.npz", "a/b.npz", "x.tmp.npz", ".hidden", ""):
        with pytest.raises(ValueError, match="plain file name"):
            ckpt.path(bad)
    path = ckpt.path("state.npz")
    assert path == tmp_path / "05_learn.checkpoint" / "state.npz" and ckpt.matches() and ckpt.files() == []
    path.write_bytes(b"progress")
    (ckpt.folder / "state.npz.tmp.npz").write_bytes(b"half written")
    assert ckpt.files() == [path]  # a killed writer's temporary is no progress
    ckpt.remove_if_empty()
    assert path.is_file()
    other = StageCheckpoint.beside(tmp_path / "05_learn", {**key, "config_hash": "def"})
    assert not other.matches() and other.prepare(use=True) == tmp_path / "05_learn.checkpoint-abc"
    assert (tmp_path / "05_learn.checkpoint-abc" / "state.npz").read_bytes() == b"progress"
    dest = tmp_path / "stage_tmp"
    dest.mkdir()
    moved = StageCheckpoint(tmp_path / "05_learn.checkpoint-abc", key)
    moved.copy_into(dest)
    assert sorted(p.name for p in dest.iterdir()) == ["state.npz"]


def test_a_second_checkpoint_of_the_same_old_config_is_kept_beside_the_first(tmp_path):
    old = {"stage": "learn", "config_hash": "abc", "input_hashes": {}}
    new = StageCheckpoint.beside(tmp_path / "05_learn", {**old, "config_hash": "def"})
    for text in (b"first", b"second"):
        StageCheckpoint.beside(tmp_path / "05_learn", old).path("state.npz").write_bytes(text)
        assert new.prepare(use=False) is not None
    assert (tmp_path / "05_learn.checkpoint-abc" / "state.npz").read_bytes() == b"first"
    assert (tmp_path / "05_learn.checkpoint-abc-2" / "state.npz").read_bytes() == b"second"
    assert StageCheckpoint.beside(tmp_path / "05_learn", old).prepare(use=False) is None  # nothing left there


def test_a_checkpoint_folder_the_stage_saved_nothing_in_is_removed(tmp_path):
    ckpt = StageCheckpoint.beside(tmp_path / "05_learn", {"config_hash": "abc"})
    ckpt.path("state.npz")
    assert ckpt.folder.is_dir()
    ckpt.remove_if_empty()
    assert not ckpt.folder.exists()
