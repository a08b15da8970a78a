"""pipeline.robot.gait_metrics: foot slip over stance intervals, travel, touch-downs (synthetic contacts)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.robot.gait_metrics import foot_slip, touchdowns, travel


def test_foot_slip_is_the_largest_slide_from_touchdown():
    soles = np.zeros((6, 2, 2))
    soles[:, 0, 0] = [0.0, 0.001, 0.003, 0.5, 0.5, 0.502]  # left: two stances, slides 3 mm then 2 mm
    contacts = np.array([[1, 1], [1, 1], [1, 1], [0, 1], [1, 1], [1, 1]], bool)
    worst, mean = foot_slip(soles, contacts)
    assert worst == pytest.approx(0.003)
    assert mean == pytest.approx((0.003 + 0.002 + 0.0) / 3)
    assert foot_slip(soles, np.zeros((6, 2), bool)) == (0.0, 0.0)


def test_touchdowns_ignore_contact_chatter():
    contacts = np.ones((40, 2), bool)
    contacts[5:20, 0] = False  # a 0.15 s swing of the left sole at 100 Hz: one touch-down at frame 20
    contacts[25:27, 1] = False  # a 0.02 s flicker of the right sole: no step
    assert touchdowns(contacts, 100.0) == 1
    assert touchdowns(contacts, 100.0, min_air=0.01) == 2
    contacts[30:, 0] = False  # lifted at the end and never down again: no touch-down
    assert touchdowns(contacts, 100.0) == 1


def test_travel_is_the_horizontal_displacement_from_first_to_last_sample():
    base = np.array([[0.1, 0.2, 0.3], [5.0, 5.0, 5.0], [0.4, -0.2, 0.0]])
    np.testing.assert_allclose(travel(base), [0.3, -0.4])
