"""Where riley pins a stance's sole (plugins/riley/feet.py ``lock``, riley's ``stance_lock`` option): at the stance's
first frame ("start", the default) or at the median over the stance of where the scaled ankle puts the sole
("median", led onto it over the swing frames before touchdown). Constructed targets, then a real clip."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.errors import ConfigError
from plugins.riley import RileyConfig
from plugins.riley.feet import sole_targets

from ..conftest import clip
from .test_riley_retarget import ingest
from .test_riley_touchdown import _retarget

OFFSET = np.array([0.01, 0.0, -0.03])
"""[m] ankle to sole, in the foot's yaw frame."""


def _drifting_stance(n: int = 40, start: int = 10, stop: int = 30):
    """A scaled ankle that drifts 2 cm forward and turns 0.2 rad during a stance (the knee bends while the human's
    foot rests; the thigh and shank ratios differ), arriving at and leaving it continuously (swing before and after
    at 1 cm a frame, 5 cm up)."""
    ankle = np.zeros((n, 3))
    ankle[:start, 0] = -0.01 * np.arange(start, 0, -1)
    ankle[start:stop, 0] = np.linspace(0.0, 0.02, stop - start)
    ankle[stop:, 0] = 0.02 + 0.01 * np.arange(1, n - stop + 1)
    ankle[:, 2] = 0.05
    heading = np.zeros(n)
    heading[start:stop] = np.linspace(0.0, 0.2, stop - start)
    heading[stop:] = 0.2
    stance = np.zeros(n, bool)
    stance[start:stop] = True
    return ankle, heading, stance


def _yaw(rot):
    return np.arctan2(rot[:, 1, 0], rot[:, 0, 0])


def test_the_start_lock_pins_the_first_frame_and_the_median_lock_the_stances_median():
    ankle, heading, stance = _drifting_stance()
    pos_s, rot_s = sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="start")
    pos_m, rot_m = sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="median")
    sole = ankle[:, 0] + OFFSET[0] * np.cos(heading)  # the sole's x and y where the scaled ankle puts it
    sole_y = OFFSET[0] * np.sin(heading)
    np.testing.assert_allclose(pos_s[10:30], [[sole[10], 0.0, 0.0]] * 20, atol=1e-12)
    np.testing.assert_allclose(pos_m[10:30, 0], np.median(sole[10:30]), atol=1e-12)
    np.testing.assert_allclose(pos_m[10:30, 1], np.median(sole_y[10:30]), atol=1e-12)
    assert np.all(pos_m[10:30, 2] == 0.0)
    np.testing.assert_allclose(_yaw(rot_m[10:30]), np.median(heading[10:30]), atol=1e-12)
    np.testing.assert_allclose(_yaw(rot_s[10:30]), 0.0, atol=1e-12)
    # the median pin is nearer the scaled sole over the stance than the first frame's
    assert np.mean(np.abs(pos_m[10:30, 0] - sole[10:30])) < 0.6 * np.mean(np.abs(pos_s[10:30, 0] - sole[10:30]))


def test_the_median_lock_is_led_onto_before_touchdown_in_position_and_heading_not_height():
    ankle, heading, stance = _drifting_stance()
    pos_m, rot_m = sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="median")
    pos_s, _ = sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="start")
    np.testing.assert_array_equal(pos_m[:5], pos_s[:5])  # beyond the lead: the swing target itself
    np.testing.assert_array_equal(pos_m[:10, 2], pos_s[:10, 2])  # the lead leaves the height alone
    gap = abs(pos_m[10, 0] - pos_s[10, 0])  # the median pin's distance from where the swing arrives
    assert gap > 0.008
    # unled, the target would jump by the gap at touchdown; led over 5 frames, the touchdown step is a fraction of
    # it, and no step is more than the swing's own 1 cm plus a sixth of what the lead closes (the gap and the 5 cm
    # the swing still had to go)
    step = np.abs(np.diff(pos_m[:12, 0]))
    assert step[9] < gap / 2
    assert step.max() <= 0.01 + (gap + 0.05) / 6 + 1e-9
    assert np.abs(np.diff(_yaw(rot_m[:12]))).max() < np.median(heading[10:30]) / 5


def test_a_short_swing_between_two_median_stances_has_no_jump():
    """The touchdown lead of the next stance starts from the previous lift-off's blend (position and heading), and
    shares the frames the swing has (fewer than ``blend``)."""
    n, blend = 60, 12
    ankle = np.zeros((n, 3))
    ankle[:, 0] = np.linspace(0.0, 0.3, n)  # the scaled ankle drifts 5 mm a frame through both stances
    heading = np.linspace(0.0, 0.6, n)
    stance = np.zeros(n, bool)
    stance[5:25] = stance[29:50] = True  # a 4-frame swing between them
    pos, rot = sole_targets(ankle, heading, stance, OFFSET, blend=blend, lock="median")
    pins = pos[5, 0], pos[29, 0]
    yaws = _yaw(rot[[5, 29]])
    dx = np.abs(np.diff(pos[24:31, 0]))
    dyaw = np.abs(np.diff(_yaw(rot[24:31])))
    # from pin to pin in 5 steps (the swing's 4 frames and the touchdown): none more than half the way
    assert dx.max() < 0.5 * (pins[1] - pins[0])
    assert dyaw.max() < 0.5 * (yaws[1] - yaws[0])
    assert np.all(np.diff(pos[24:30, 0]) >= 0) and np.all(np.diff(_yaw(rot[24:30])) >= 0)  # monotone


def test_an_unknown_lock_is_refused():
    ankle, heading, stance = _drifting_stance()
    with pytest.raises(ValueError, match="lock must be one of start, median"):
        sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="middle")
    with pytest.raises(ConfigError, match="stance_lock"):
        RileyConfig(stance_lock="middle")


def test_the_median_lock_on_a_real_walk_holds_the_soles_and_brings_the_keypoints_closer():
    motion = ingest(clip("cmu_12_01_walk.bvh"))
    motion = dataclasses.replace(motion, markers=motion.markers[:240], valid=motion.valid[:240])
    start = _retarget(motion, time_scale=2.8)
    median = _retarget(motion, time_scale=2.8, stance_lock="median")
    for traj in (start, median):
        assert traj.report["penetration_max_mm"] <= 2.0 and traj.report["joint_limit_violations"] == 0
        assert traj.report["foot_skate_mean_mm"] < 1.0
    assert median.report["keypoint_rms_m"] < start.report["keypoint_rms_m"]
