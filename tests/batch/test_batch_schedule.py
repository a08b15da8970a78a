"""The longest-first schedule (issue #24): with 2+ workers the clips go to the workers largest first by their size
in bytes (no read of the clip), so that the last clips to finish are short ones; unreadable clips go last."""

from __future__ import annotations

from pathlib import Path

from pipeline.batch import find_clips
from pipeline.batch.clips import clip_bytes
from pipeline.batch.driver import schedule_by_size
from pipeline.batch.executors import Task, by_size
from pipeline.batch.worker import registry_for

from .conftest import cheap_config


def test_clips_are_handed_out_largest_first_and_missing_ones_last(human_dirs: list[Path], tmp_path: Path) -> None:
    config = cheap_config()
    clips = find_clips(human_dirs, registry_for(config))
    tasks = [Task(clip_id=c.id, clip_path=str(c.path), config=config, out_dir=str(tmp_path)) for c in clips]
    gone = Task(clip_id="gone", clip_path=str(tmp_path / "gone.c3d"), config=config, out_dir=str(tmp_path))
    ordered = schedule_by_size([gone, *tasks], 2)
    assert sorted(t.clip_id for t in ordered) == sorted(t.clip_id for t in [gone, *tasks])
    assert ordered[-1] is gone and clip_bytes(gone.clip_path) is None
    sizes = [clip_bytes(t.clip_path) for t in ordered[:-1]]
    assert sizes == sorted(sizes, reverse=True)  # type: ignore[type-var]
    assert sizes[0] == max(Path(c.path).stat().st_size for c in clips)
    assert ordered[:-1] != tasks  # the dataset's clips are not already in that order: the schedule changed it
    assert schedule_by_size([gone, *tasks], 1) == [gone, *tasks]  # one worker: every order takes as long
    assert not list(tmp_path.iterdir())  # ordering reads nothing and writes nothing


def test_a_bag_folder_counts_the_bytes_of_its_files(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    (bag / "sub").mkdir(parents=True)
    (bag / "metadata.yaml").write_bytes(b"x" * 10)
    (bag / "sub" / "a.db3").write_bytes(b"y" * 32)
    assert clip_bytes(bag) == 42 and clip_bytes(str(bag / "metadata.yaml")) == 10


def test_by_size_is_decreasing_with_ties_and_unknown_sizes_in_their_order(tmp_path: Path) -> None:
    tasks = [Task(clip_id=name, clip_path=name, config={}, out_dir=str(tmp_path)) for name in "abcdef"]
    ordered = by_size(tasks, [10, None, 30, 10, None, 20])
    assert [t.clip_id for t in ordered] == ["c", "f", "a", "d", "b", "e"]
