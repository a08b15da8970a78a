"""retarget.mp4 as a user configures it: size and frame rate from [retarget], the scaled human beside the robot."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import imageio.v2 as iio
import numpy as np
import pytest

from pipeline.config import parse_config
from pipeline.errors import ConfigError
from pipeline.plugins import get_registry
from pipeline.runner import Runner

from .conftest import clip
from .test_render import figure_pixels, marker_pixels

CLIP = clip("cmu_basketball_dribble_shoot.c3d")


def config(out: Path, **retarget: Any) -> dict[str, Any]:
    return {"run": {"name": "video", "output": str(out)},
            "ingest": {"plugin": "c3d", "source": str(CLIP), "plot": False},
            "retarget": {"plugin": "riley", "iterations": 1, "plot": False, "video": True, **retarget}}


def test_retarget_video_has_the_configured_size_rate_and_the_human_beside(tmp_path: Path) -> None:
    raw = config(tmp_path, video_width=240, video_height=180, video_fps=10.0)
    run = Runner(parse_config(raw, get_registry()), show_progress=False, log=lambda line: None).run()
    video = run.run_dir / "02_retarget" / "retarget.mp4"
    reader: Any = iio.get_reader(video, format="FFMPEG")
    with reader:
        fps = float(reader.get_meta_data()["fps"])
        frames = [np.asarray(f) for f in reader]
    assert frames[0].shape == (180, 240, 3)
    assert fps <= 10.0 + 1e-6 and fps > 5.0, fps
    assert figure_pixels(frames[0]) > 40, "the scaled human is drawn as a green stick figure"
    assert marker_pixels(frames[0]) > 5, "the keypoint targets stay on the robot"


@pytest.mark.parametrize(("key", "value", "match"), [
    ("video_width", 321, r"\[retarget\] video_width = 321; it must be an even number of pixels"),
    ("video_height", 8, r"video_height = 8"),
    ("video_fps", 0.0, r"video_fps = 0.0; it must be a positive frame rate"),
])
def test_bad_video_options_are_config_errors(tmp_path: Path, key: str, value: Any, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_config(config(tmp_path, **{key: value}), get_registry())
    assert not any(tmp_path.iterdir())
