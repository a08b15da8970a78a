"""Riley's plot and video are rendered once per retarget: a ``time_scale = 0`` search solves several times and
renders only the output it keeps (plugins/riley/__init__.py). A real short clip, a real context that records
which extra files the stage asked for."""

from __future__ import annotations

import dataclasses
from collections import Counter
from pathlib import Path

import pytest

from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip
from .test_riley_retarget import ingest


@dataclasses.dataclass
class RecordingContext(StageContext):
    """A StageContext that counts the extra files asked for by name."""

    asked: Counter[str] = dataclasses.field(default_factory=Counter)

    def extra_path(self, name: str) -> Path | None:
        self.asked[name] += 1
        return super().extra_path(name)


def test_a_time_scale_search_renders_the_plot_and_video_once_for_the_output_it_keeps(tmp_path: Path) -> None:
    motion = ingest(clip("cmu_12_01_walk.bvh"))
    motion = dataclasses.replace(motion, markers=motion.markers[:60], valid=motion.valid[:60])
    ctx = RecordingContext(show_progress=False, extras_dir=tmp_path)
    cfg = RileyConfig(time_scale=0.0, plot=True, video=True, video_width=64, video_height=48, video_fps=10.0)
    found = RileyRetargeter(cfg).retarget(motion, ctx)
    search = found.report["time_scale_search"]
    assert len(search) >= 2  # measured: 1.0 (needs 4.57), then 4.6 (passes), then the bisection's tries
    assert ctx.asked["retarget_speed.json"] == len(search)  # every try solved ...
    assert ctx.asked["retarget_quality.png"] == 1 and ctx.asked["retarget.mp4"] == 1  # ... one rendered
    assert (tmp_path / "retarget_quality.png").stat().st_size > 0
    # the one rendered is the output kept, the lowest passing try, which need not be the last (a bisection try
    # that failed below it may follow)
    passing = [t["time_scale"] for t in search if t["feasible"] is True]
    assert "video" in found.report and found.report["time_scale"] == min(passing)
    assert found.rate == pytest.approx(motion.rate / min(passing))


def test_a_fixed_time_scale_renders_once_too(tmp_path: Path) -> None:
    motion = ingest(clip("cmu_12_01_walk.bvh"))
    motion = dataclasses.replace(motion, markers=motion.markers[:30], valid=motion.valid[:30])
    ctx = RecordingContext(show_progress=False, extras_dir=tmp_path)
    found = RileyRetargeter(RileyConfig(time_scale=2.0)).retarget(motion, ctx)
    assert ctx.asked == Counter({"retarget_speed.json": 1, "retarget_quality.png": 1})
    assert "time_scale_search" not in found.report and "video" not in found.report
