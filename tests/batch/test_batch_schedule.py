"""The local pool's longest-first schedule (issue #24): the workers count each clip's frames (a real ingest read),
and the clips go to the workers longest first, so that the last clips to finish are short ones."""

from __future__ import annotations

import functools
from pathlib import Path

from pipeline.batch import find_clips
from pipeline.batch.driver import longest_first_pays
from pipeline.batch.executors import Task, by_size, longest_first, start_local_pool, stop_local_pool
from pipeline.batch.worker import clip_frames, registry_for, warm_worker

from .conftest import cheap_config


def test_clips_are_handed_out_longest_first_and_unreadable_ones_last(human_dirs: list[Path], corrupt_clip: Path,
                                                                     tmp_path: Path) -> None:
    config = cheap_config()
    config["batch"] = {k: v for k, v in config["batch"].items() if k != "max_frames"}  # every frame counts
    clips = find_clips([*human_dirs, corrupt_clip], registry_for(config))
    tasks = [Task(clip_id=c.id, clip_path=str(c.path), config=config, out_dir=str(tmp_path)) for c in clips]
    pool = start_local_pool(2, functools.partial(warm_worker, config))
    try:
        ordered = longest_first(pool, tasks, clip_frames)
    finally:
        stop_local_pool(pool)
    assert sorted(t.clip_id for t in ordered) == sorted(t.clip_id for t in tasks)
    frames = [clip_frames(t.clip_path, config, tmp_path, clip_id=t.clip_id) for t in ordered]  # here, in-process
    assert frames[-1] is None and ordered[-1].clip_id == "corrupt"
    known = [f for f in frames[:-1] if f is not None]
    assert len(known) == len(frames) - 1 and known == sorted(known, reverse=True)
    assert ordered != tasks  # the dataset's clips are not already in that order: the schedule changed it
    assert not list(tmp_path.iterdir())  # counting frames writes nothing


def test_the_frame_count_is_cut_at_max_frames(human_dirs: list[Path], tmp_path: Path) -> None:
    config = cheap_config()  # [batch] max_frames = 60
    clip = find_clips(human_dirs[:1], registry_for(config))[0]
    assert clip_frames(str(clip.path), config, tmp_path, clip_id=clip.id) == 60
    assert clip_frames(str(tmp_path / "missing.c3d"), config, tmp_path) is None


def test_by_size_is_decreasing_with_ties_and_unknown_sizes_in_their_order(tmp_path: Path) -> None:
    tasks = [Task(clip_id=name, clip_path=name, config={}, out_dir=str(tmp_path)) for name in "abcdef"]
    ordered = by_size(tasks, [10, None, 30, 10, None, 20])
    assert [t.clip_id for t in ordered] == ["c", "f", "a", "d", "b", "e"]


def test_the_longest_first_schedule_is_used_where_it_can_change_the_wall_time() -> None:
    assert not longest_first_pays(1, 50)  # one worker: every order takes as long
    assert not longest_first_pays(2, 2)  # one clip each
    assert longest_first_pays(2, 3) and longest_first_pays(2, 64)
    assert not longest_first_pays(2, 65)  # many clips balance the workers; a read of each is not worth it
