"""riley's acceleration options (issue #19, "speed that the robot can follow"): on the Plug-in Gait walk the
per-frame IK at its defaults flips joints between about ±4.9 rad/s from one frame to the next (980 rad/s²);
``acceleration_limit`` removes it. The time scale the clip needs for torque came mostly from elsewhere (the stance
handling, tests/plugins/test_riley_touchdown.py): the bound no longer lowers it."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ConfigError
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip
from .test_riley_retarget import ingest

LIMIT = 200.0  # [rad/s²]


def _peak_acceleration(traj) -> float:
    """[rad/s²] the largest second difference of the joint angles over the clip."""
    return float(np.abs(np.diff(traj.joint_pos, 2, axis=0)).max() * traj.rate**2)


@pytest.fixture(scope="module")
def walks():
    motion = ingest(clip("btk_pig_fullbody_walk.c3d"))
    return {limit: RileyRetargeter(RileyConfig(plot=False, acceleration_limit=limit)).retarget(motion, StageContext())
            for limit in (0.0, LIMIT)}


def test_the_default_has_the_spike(walks):
    assert _peak_acceleration(walks[0.0]) > 3 * LIMIT  # measured 980 rad/s²


def test_the_report_gives_the_peak_acceleration(walks):
    for traj in walks.values():
        report = traj.report
        assert report["joint_acceleration_peak_rad_s2"] == pytest.approx(_peak_acceleration(traj))
        t, j = report["joint_acceleration_peak_frame"], traj.joint_names.index(report["joint_acceleration_peak_joint"])
        second = traj.joint_pos[t + 1, j] - 2 * traj.joint_pos[t, j] + traj.joint_pos[t - 1, j]
        assert abs(second) * traj.rate**2 == pytest.approx(report["joint_acceleration_peak_rad_s2"])


def test_acceleration_limit_removes_the_spike(walks):
    """The bound holds; it no longer lowers the time scale: since the touchdown lead and the released box step
    (tests/plugins/test_riley_touchdown.py) the default needs 3.21 (7.23 before), the bound 4.60 (4.93 before)."""
    off, on = walks[0.0].report, walks[LIMIT].report
    # the bound holds but where a joint reaches a position limit faster than it can brake (measured 242 rad/s²)
    assert _peak_acceleration(walks[LIMIT]) < 1.5 * LIMIT
    assert off["time_scale_needed"] < 4.0 < on["time_scale_needed"]
    assert on["joint_limit_violations"] == 0 and on["penetration_max_mm"] <= 2.0
    assert on["foot_skate_mean_mm"] <= 5.0
    assert on["keypoint_rms_m"] <= off["keypoint_rms_m"] + 0.001  # measured 1.179 cm from 1.123 cm


@pytest.mark.parametrize("option", ["acceleration", "acceleration_limit"])
def test_negative_values_are_refused_with_the_option_named(option):
    with pytest.raises(ConfigError, match=option):
        RileyConfig(**{option: -1.0})
