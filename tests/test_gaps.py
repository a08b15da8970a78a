"""Gaps in mocap (pipeline.gaps): found as frame ranges, reported, failed on, or filled by a spline."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import Motion
from pipeline.errors import DataError
from pipeline.gaps import GapOptions, apply_gap_policy, find_gaps, gap_table, motion_summary

RATE = 100.0
FIRST = 10  # file frame number of the first sample


def smooth_motion(gaps: dict[int, list[tuple[int, int]]], frames: int = 200) -> tuple[Motion, np.ndarray]:
    """Three markers on smooth (cubic) paths; ``gaps`` marker index -> half-open frame ranges made invalid (NaN).

    Returns the motion and the true positions (what a fill should recover)."""
    t = np.arange(frames) / RATE
    truth = np.stack([np.stack([0.1 * k + 0.3 * t, 0.2 * t**2, 1.0 + 0.05 * t**3], axis=-1) for k in range(3)], axis=1)
    markers, valid = truth.copy(), np.ones((frames, 3), bool)
    for k, runs in gaps.items():
        for a, b in runs:
            markers[a:b, k], valid[a:b, k] = np.nan, False
    motion = Motion(markers=markers, valid=valid, labels=("LASI", "RASI", "C7"), rate=RATE, first_frame=FIRST,
                    source={"file": "walk.c3d", "units": "mm", "up_axis": "y", "format": "c3d"})
    return motion, truth


def test_find_gaps_returns_half_open_runs_of_invalid_samples() -> None:
    valid = np.array([0, 1, 1, 0, 0, 1, 0], bool)
    assert find_gaps(valid) == [(0, 1), (3, 5), (6, 7)]
    assert find_gaps(np.ones(5, bool)) == []
    assert find_gaps(np.zeros(3, bool)) == [(0, 3)]
    assert find_gaps(np.zeros(0, bool)) == []


def test_gap_table_uses_inclusive_file_frame_numbers() -> None:
    motion, _ = smooth_motion({0: [(5, 8)], 2: [(0, 2), (50, 51)]})
    assert gap_table(motion) == {"LASI": [[FIRST + 5, FIRST + 7]], "C7": [[FIRST, FIRST + 1], [FIRST + 50, FIRST + 50]]}


def test_mask_keeps_gaps_invalid_and_lists_them() -> None:
    motion, _ = smooth_motion({1: [(20, 25)]})
    out = apply_gap_policy(motion, GapOptions())
    np.testing.assert_array_equal(out.valid, motion.valid)
    assert np.isnan(out.markers[20:25, 1]).all()
    assert out.repairs["gap_policy"] == "mask" and out.repairs["gaps"] == {"RASI": [[FIRST + 20, FIRST + 24]]}


def test_error_names_the_file_markers_and_frames_and_the_fix() -> None:
    motion, _ = smooth_motion({0: [(5, 8)], 2: [(30, 31)]})
    with pytest.raises(DataError) as info:
        apply_gap_policy(motion, GapOptions(gaps="error"))
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("walk.c3d: gaps in 2 markers: LASI (frames 15-17); C7 (frames 40)")
    assert 'gaps = "fill"' in message and 'gaps = "mask"' in message


def test_error_message_shortens_many_gaps() -> None:
    motion, _ = smooth_motion({0: [(5, 6), (10, 11), (20, 21), (30, 31)]})
    with pytest.raises(DataError) as info:
        apply_gap_policy(motion, GapOptions(gaps="error"))
    message = str(info.value)
    assert "LASI (frames 15, 20, 30, ...)" in message


def test_fill_recovers_a_smooth_path_in_short_interior_gaps() -> None:
    motion, truth = smooth_motion({0: [(40, 45)], 1: [(100, 103)]})
    out = apply_gap_policy(motion, GapOptions(gaps="fill", max_gap=0.1))
    assert out.valid.all()
    np.testing.assert_allclose(out.markers, truth, atol=1e-9)  # a cubic spline reproduces a cubic path
    assert out.repairs["filled"] == {"LASI": [[FIRST + 40, FIRST + 44]], "RASI": [[FIRST + 100, FIRST + 102]]}
    assert out.repairs["gaps"] == {} and out.repairs["gap_policy"] == "fill" and out.repairs["max_gap_s"] == 0.1


def test_fill_leaves_long_and_edge_gaps_masked_and_says_so() -> None:
    motion, _ = smooth_motion({0: [(40, 60)], 1: [(0, 3)], 2: [(195, 200)]})  # 0.2 s > max_gap; at both ends
    out = apply_gap_policy(motion, GapOptions(gaps="fill", max_gap=0.1))
    np.testing.assert_array_equal(out.valid, motion.valid)
    assert out.repairs["filled"] == {}
    assert out.repairs["gaps"] == gap_table(motion)


def test_fill_never_invents_a_marker_with_fewer_than_four_samples() -> None:
    motion, _ = smooth_motion({0: [(0, 1), (2, 197), (198, 200)]})  # LASI is valid in frames 1 and 197 only
    out = apply_gap_policy(motion, GapOptions(gaps="fill", max_gap=10.0))
    assert out.valid[:, 0].sum() == 2 and "LASI" not in out.repairs["filled"]


def test_without_gaps_the_motion_is_unchanged_and_the_policy_recorded() -> None:
    motion, _ = smooth_motion({})
    for policy in ("mask", "error", "fill"):
        out = apply_gap_policy(motion, GapOptions(gaps=policy))  # type: ignore[arg-type]
        np.testing.assert_array_equal(out.markers, motion.markers)
        assert out.repairs == {"gaps": {}, "gap_policy": policy}


def test_options_without_gap_fields_mean_mask() -> None:
    motion, _ = smooth_motion({2: [(3, 4)]})
    assert apply_gap_policy(motion, object()).repairs["gap_policy"] == "mask"


def test_motion_summary_counts_gaps_per_marker() -> None:
    motion, _ = smooth_motion({0: [(5, 8), (50, 52)], 2: [(7, 8)]})
    summary = motion_summary(motion)
    assert summary["points"] == 3 and summary["frames"] == 200 and summary["rate_hz"] == RATE
    assert summary["duration_s"] == pytest.approx(1.99) and summary["first_frame"] == FIRST
    assert summary["valid_fraction"] == pytest.approx(1.0 - 6 / 600)
    assert summary["gaps_per_marker"] == {"LASI": 2, "C7": 1}
    assert (summary["units"], summary["up_axis"], summary["format"]) == ("mm", "y", "c3d")
