"""riley's acceleration options (issue #19, "speed that the robot can follow"): on the Plug-in Gait walk the
per-frame IK at its defaults flips joints between about ±4.9 rad/s from one frame to the next (980 rad/s² at
frame 18), which is what makes the clip need a large time scale for torque; ``acceleration_limit`` removes it."""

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


def test_acceleration_limit_removes_the_spike_and_lowers_the_time_scale(walks):
    off, on = walks[0.0].report, walks[LIMIT].report
    # the bound holds but where a joint reaches a position limit faster than it can brake (measured 289 rad/s²)
    assert _peak_acceleration(walks[LIMIT]) < 1.5 * LIMIT
    assert on["time_scale_needed"] < 0.8 * off["time_scale_needed"]  # measured 4.93 from 7.23 (torque)
    assert on["joint_limit_violations"] == 0 and on["penetration_max_mm"] <= 2.0
    assert on["foot_skate_mean_mm"] <= 5.0
    assert on["keypoint_rms_m"] <= off["keypoint_rms_m"] + 0.0005  # measured 1.114 cm from 1.118 cm


@pytest.mark.parametrize("option", ["acceleration", "acceleration_limit"])
def test_negative_values_are_refused_with_the_option_named(option):
    with pytest.raises(ConfigError, match=option):
        RileyConfig(**{option: -1.0})
