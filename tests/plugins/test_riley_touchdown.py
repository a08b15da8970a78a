"""Riley's stance handling against the torque spikes (issue #19, "speed that the robot can follow"): a sole that
touches down is led onto its locked pose over ``touchdown_time`` (plugins/riley/touchdown.py) and the IK's box
step releases bounds where soles are held (pipeline/robot/ik/solver.py ``release``). Real clips, short windows."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pinocchio as pin
import pytest

from pipeline.errors import ConfigError
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.touchdown import TouchdownBlend

from ..conftest import clip
from .test_riley_retarget import ingest


def _window(name: str, start: int, stop: int):
    motion = ingest(clip(name))
    return dataclasses.replace(motion, markers=motion.markers[start:stop], valid=motion.valid[start:stop])


def _retarget(motion, **cfg):
    return RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(motion, StageContext(show_progress=False))


def test_a_touchdown_is_led_from_the_soles_pose_to_the_locked_one():
    grounded = np.zeros((20, 2), bool)
    grounded[5:, 0] = True  # sole 0 touches down at frame 5; sole 1 never does
    blend = TouchdownBlend(grounded, frames=4)
    locked_p = np.array([[0.1, 0.0, 0.0], [0.3, 0.2, 0.05]])
    locked_r = np.stack([np.eye(3), np.eye(3)])
    start_r = pin.exp3(np.array([0.0, 0.3, 0.2]))  # tilted and turned at touchdown
    calls = []

    def now():
        calls.append(1)
        return np.array([[0.1, 0.03, 0.012], [9.0, 9.0, 9.0]]), np.stack([start_r, np.eye(3)])

    gap, angle = [], []
    for t in range(20):
        pos, rot = blend.lead(t, (locked_p, locked_r), now)
        np.testing.assert_array_equal(pos[1], locked_p[1])  # the other sole is left alone
        gap.append(np.linalg.norm(pos[0] - locked_p[0]))
        angle.append(np.linalg.norm(pin.log3(rot[0].T @ locked_r[0])))
    assert len(calls) == 1  # the poses are asked for at the touchdown only
    assert gap[5] == pytest.approx(np.linalg.norm([0.0, 0.03, 0.012]) * (1 - 0.104), rel=1e-6)  # smoothstep(1/5)
    assert all(a > b for a, b in itertools.pairwise(gap[5:10]))  # closer every frame ...
    assert max(gap[:5] + gap[9:]) == 0.0 and max(angle[:5] + angle[9:]) < 1e-12  # ... locked from frame 9 on
    assert angle[5] == pytest.approx((1 - 0.104) * np.linalg.norm([0.0, 0.3, 0.2]), rel=1e-6)  # on the geodesic


def test_no_lead_returns_the_locked_targets_themselves():
    grounded = np.ones((5, 1), bool)
    grounded[:2] = False
    locked = (np.zeros((1, 3)), np.eye(3)[None])
    blend = TouchdownBlend(grounded, frames=0)
    assert all(blend.lead(t, locked, lambda: pytest.fail("no lead: no pose needed")) is locked for t in range(5))


def test_leading_the_touchdown_halves_the_karate_time_scale():
    """Karate frames 1100-1250 (a kick and its landing): pinned at once, the landing sole's equality is broken
    and the robot is raised off the floor in one frame (base vertical acceleration measured 231 m/s², time scale
    14.2); led over 0.1 s, 69 m/s² and 6.9. Measured without limb_reach (which takes the snapped one's to 8.3 and
    leaves the led one's at 6.7): the lead alone."""
    motion = _window("cmu_135_02_karate_empi.c3d", 1100, 1250)
    # the landing's floor-clamped swing frames held too (hold_floor_targets, riley's rule until 440eb00): the pin
    # that the lead leads onto begins there
    led = _retarget(motion, limb_reach=0.0, hold_floor_targets=True)
    snapped = _retarget(motion, touchdown_time=0.0, limb_reach=0.0, hold_floor_targets=True)

    def base_z_acceleration(traj) -> float:
        return float(np.abs(np.diff(traj.base_pos[:, 2], 2)).max() * traj.rate**2)

    assert base_z_acceleration(led) < 0.5 * base_z_acceleration(snapped)
    assert led.report["time_scale_needed"] < 0.6 * snapped.report["time_scale_needed"]
    assert led.report["keypoint_rms_m"] <= snapped.report["keypoint_rms_m"] + 0.0005
    for traj in (led, snapped):
        assert traj.report["penetration_max_mm"] <= 2.0 and traj.report["joint_limit_violations"] == 0
        assert traj.report["foot_skate_mean_mm"] <= 5.0


def test_a_squat_held_on_both_soles_does_not_flip_its_joints():
    """Squat frames 640-720, both soles pinned: the plain box step broke the stance equalities by 3 mm every
    other frame and every joint flipped between ± its velocity bound (980 rad/s², time scale 6.3); with the
    release the squat needs a time scale of 1.23."""
    traj = _retarget(_window("addbiomech_subject4_squats1.trc", 640, 720))
    v = np.diff(traj.joint_pos, axis=0) * traj.rate
    vmax = 0.9 * 4.9
    flips = (v[:-1] >= vmax) & (v[1:] <= -vmax) | (v[:-1] <= -vmax) & (v[1:] >= vmax)
    assert not flips.any()
    assert traj.report["time_scale_needed"] < 1.5
    assert traj.report["foot_skate_mean_mm"] < 0.1 and traj.report["penetration_max_mm"] <= 2.0


def test_touchdown_time_is_validated():
    with pytest.raises(ConfigError, match="touchdown_time"):
        RileyConfig(touchdown_time=-0.1)
