"""pipeline.planning.footstep_gait on hand-made footsteps: retiming, swing paths, contacts, reference ZMP."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.planning.footstep_gait import build_gait, reference_zmp, retime
from pipeline.planning.footsteps import Footstep

RATE = 100.0


def walk() -> list[Footstep]:
    """Left stands 0–1 s, right steps 0.2 m forward during 0.3–0.7 s (a 0.05 s double support at 0.25–0.3 s)."""
    return [Footstep(side=0, x=0.0, y=0.05, yaw=0.0, start=0.0, end=1.0),
            Footstep(side=1, x=0.0, y=-0.05, yaw=0.0, start=0.0, end=0.3),
            Footstep(side=1, x=0.2, y=-0.05, yaw=0.2, start=0.7, end=1.0)]


def test_retime_scales_shifts_and_reaches_the_plan_ends():
    steps = retime(walk(), time_scale=2.0, lead_in=0.5, duration=1.0, min_double_support=0.1)
    total = 0.5 + 2.0 + 0.5
    right = [f for f in steps if f.side == 1]
    assert [(f.start, f.end) for f in right] == [(0.0, pytest.approx(1.1)), (pytest.approx(1.9), total)]
    assert [(f.start, f.end) for f in steps if f.side == 0] == [(0.0, total)]


def test_a_swing_too_short_for_the_double_supports_is_refused_with_the_fix():
    with pytest.raises(InputError, match=r"right sole's swing .* shorter than twice min_double_support"):
        retime(walk(), time_scale=1.0, lead_in=0.0, duration=1.0, min_double_support=0.3)


def test_swing_peaks_at_the_clearance_mid_swing_and_lands_on_the_next_footstep():
    steps = retime(walk(), time_scale=1.0, lead_in=0.0, duration=1.0, min_double_support=0.0)
    gait = build_gait(steps, RATE, clearance=0.03, rest=0.1)
    t = gait.time
    swing = (t > 0.3 + 1e-9) & (t < 0.7 - 1e-9)
    assert not gait.contacts[swing, 1].any() and gait.contacts[:, 0].all()
    mid = int(np.argmin(np.abs(t - 0.5)))
    assert gait.sole_pos[mid, 1, 2] == pytest.approx(0.03)  # 64 s³ (1 − s)³ = 1 at s = 1/2
    assert gait.sole_pos[mid, 1, 0] == pytest.approx(0.1)  # the quintic is halfway
    np.testing.assert_allclose(gait.sole_pos[-1, 1], [0.2, -0.05, 0.0])
    assert gait.sole_yaw[-1, 1] == pytest.approx(0.2) and np.all(gait.sole_pitch == 0.0)
    np.testing.assert_allclose(gait.sole_pos[:, 0], np.tile([0.0, 0.05, 0.0], (len(t), 1)))  # stance stays put


def test_reference_zmp_rests_between_the_feet_and_sits_on_the_stance_sole():
    steps = retime(walk(), time_scale=1.0, lead_in=0.0, duration=1.0, min_double_support=0.0)
    gait = build_gait(steps, RATE, clearance=0.03, rest=0.1)
    np.testing.assert_allclose(gait.zmp[0], [0.0, 0.0], atol=1e-12)  # midpoint of the two soles
    np.testing.assert_allclose(gait.zmp[-1], [0.1, 0.0], atol=1e-12)
    single = (gait.time > 0.3 + 1e-9) & (gait.time < 0.7 - 1e-9)
    np.testing.assert_allclose(gait.zmp[single], np.tile([0.0, 0.05], (single.sum(), 1)), atol=1e-12)
    with pytest.raises(InputError, match="overlaps the first or last single support"):
        reference_zmp(gait.time, gait.sole_pos, gait.contacts, rest=0.45)


def test_a_retimed_walk_ending_between_two_frames_keeps_both_soles_down_to_its_last_frame() -> None:
    """time_scale 1.257: the plan ends at 2.257 s, 0.7 frames past 2.25 s; the frame grid stops at or before
    the end (rounding had put a last frame at 2.26 s, after every sole's last footstep: "no sole on the
    ground", which refused G1's shared walks at time_scale 0.8 and 1.25)."""
    steps = retime(walk(), time_scale=1.257, lead_in=0.5, duration=1.0, min_double_support=0.1)
    gait = build_gait(steps, RATE, clearance=0.03, rest=0.25)
    assert gait.time[-1] == pytest.approx(2.25) and gait.contacts[-1].all()
