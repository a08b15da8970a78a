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
    foot rests; the thigh and shank ratios differ), a swing before and after it."""
    ankle = np.zeros((n, 3))
    ankle[:, 0] = np.linspace(-0.2, 0.2, n)
    ankle[start:stop, 0] = np.linspace(0.0, 0.02, stop - start)
    ankle[:, 2] = 0.05
    heading = np.zeros(n)
    heading[start:stop] = np.linspace(0.0, 0.2, stop - start)
    stance = np.zeros(n, bool)
    stance[start:stop] = True
    return ankle, heading, stance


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
    yaw_m = np.arctan2(rot_m[10:30, 1, 0], rot_m[10:30, 0, 0])
    np.testing.assert_allclose(yaw_m, np.median(heading[10:30]), atol=1e-12)
    np.testing.assert_allclose(np.arctan2(rot_s[10:30, 1, 0], rot_s[10:30, 0, 0]), 0.0, atol=1e-12)
    # the median pin is nearer the scaled sole over the stance than the first frame's
    assert np.mean(np.abs(pos_m[10:30, 0] - sole[10:30])) < 0.6 * np.mean(np.abs(pos_s[10:30, 0] - sole[10:30]))


def test_the_median_lock_is_led_onto_before_touchdown_and_off_after_liftoff():
    ankle, heading, stance = _drifting_stance()
    pos_m, _ = sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="median")
    pos_s, _ = sole_targets(ankle, heading, stance, OFFSET, blend=5, lock="start")
    np.testing.assert_array_equal(pos_m[:5], pos_s[:5])  # beyond the lead: the swing target itself
    step = np.abs(np.diff(pos_m[:, 0]))
    jump_at_touchdown = abs(pos_m[10, 0] - pos_s[9, 0])  # what an unled median pin would jump by
    assert jump_at_touchdown > 0.009
    assert step[4:10].max() < 0.5 * jump_at_touchdown + 0.011  # the gap closes over the lead frames
    # after lift-off it blends to the swing target as the start lock does (steps as large, within the pins' gap)
    assert np.abs(np.diff(pos_m[29:36, 0])).max() <= np.abs(np.diff(pos_s[29:36, 0])).max() + 0.002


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
