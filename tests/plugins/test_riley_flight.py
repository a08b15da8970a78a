"""Riley's soles in flight (issue #19): their flat-foot orientation targets are let go while neither sole is on the
ground and the human's trunk tilts more than ``flight_tilt`` (45°) from the vertical, so a jump's flip is followed;
a clip with a sole on the ground in every frame, or an upright flight, is retargeted exactly as with them held."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ConfigError
from plugins.riley import RileyConfig

from .test_riley_quality import _retarget, _short


def test_the_jumps_flip_is_followed_with_the_soles_free_in_flight():
    motion = _short("cmu_85_02_jumptwist.c3d", 360, 360)  # the take-off, the flip in the air and the landing
    held = _retarget(motion, flight_tilt=180.0)  # never let go: the old behaviour
    free = _retarget(motion)
    assert held.report["reach"]["reachable_error"]["flight_frames"] > 50
    assert free.report["stance_fraction"] == held.report["stance_fraction"]  # the same stance: only the weights in
    # flight differ (the report's flight frames leave out those with a robot sole on the floor: they may differ)
    assert free.report["keypoint_rms_m"] < 0.8 * held.report["keypoint_rms_m"]
    assert free.report["penetration_max_mm"] <= 1e-6 and free.report["joint_limit_violations"] == 0


def test_a_clip_always_on_the_ground_is_unchanged():
    motion = _short("cmu_12_01_walk.bvh", 120)
    a = _retarget(motion)
    assert a.report["reach"]["reachable_error"]["flight_frames"] == 0
    b = _retarget(motion, flight_tilt=180.0)
    np.testing.assert_array_equal(a.joint_pos, b.joint_pos)
    np.testing.assert_array_equal(a.base_pos, b.base_pos)


def test_an_upright_flight_keeps_the_soles_flat():
    """The karate kick of frames 1100-1250 hops (flight frames) with the trunk upright: the same output as with
    the soles held in every flight frame."""
    motion = _short("cmu_135_02_karate_empi.c3d", 150, 1100)
    a = _retarget(motion)
    assert a.report["reach"]["reachable_error"]["flight_frames"] > 0
    b = _retarget(motion, flight_tilt=180.0)
    np.testing.assert_array_equal(a.joint_pos, b.joint_pos)


def test_a_negative_weight_is_refused():
    with pytest.raises(ConfigError, match="flight_tilt"):
        RileyConfig(flight_tilt=-1.0)
