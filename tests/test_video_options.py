"""The video options' checks (pipeline.video_options): even sizes in [16, 4096] px and a positive frame rate."""

from __future__ import annotations

import math

import pytest

from pipeline.errors import ConfigError
from pipeline.video_options import check_video_options


@pytest.mark.parametrize(("width", "height", "fps"), [(16, 16, 1e-3), (640, 480, 30.0), (4096, 4096, 240.0)])
def test_valid_options_pass(width: int, height: int, fps: float) -> None:
    check_video_options("retarget", width, height, fps)


@pytest.mark.parametrize(("width", "height", "key", "value"), [
    (641, 480, "video_width", "641"), (640, 14, "video_height", "14"), (4098, 480, "video_width", "4098"),
    (640.0, 480, "video_width", "640.0"), (True, 480, "video_width", "True"), ("640", 480, "video_width", "'640'"),
])
def test_a_bad_size_names_the_table_the_key_and_the_rule(width: object, height: object, key: str, value: str) -> None:
    with pytest.raises(ConfigError) as info:
        check_video_options("execute", width, height, 30.0)
    assert str(info.value) == (f"[execute] {key} = {value}; it must be an even number of pixels from 16 to 4096 "
                               "(H.264 needs even sizes)")
    assert info.value.exit_code == 2


@pytest.mark.parametrize("fps", [0.0, -30.0, math.nan, math.inf])
def test_a_bad_frame_rate_is_refused(fps: float) -> None:
    with pytest.raises(ConfigError, match=r"^\[retarget\] video_fps = .*; it must be a positive frame rate \[Hz\]$"):
        check_video_options("retarget", 320, 240, fps)
