"""Marker dropouts (issue #19): a waist marker lost for 200 frames of a real CMU clip is rebuilt from the rest
of the pelvis cluster, a lone knee or wrist marker lost for 300 frames from the markers the clip shows keep their
distance to it, short random gaps are filled, the retarget stays within its targets, and the report lists the
frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.dropouts import clusters_of, companions, fill_dropouts, kabsch, kabsch_batch
from plugins.riley.markerset import load_markerset

from ..conftest import clip
from .test_riley_retarget import ingest

LOST = slice(100, 300)


@pytest.fixture(scope="module")
def clips():
    motion = ingest(clip("cmu_basketball_dribble_shoot.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[:360], valid=motion.valid[:360])
    k = motion.labels.index("RFWT")
    markers, valid = np.array(motion.markers), np.array(motion.valid)
    markers[LOST, k] = np.nan
    valid[LOST, k] = False
    return motion, dataclasses.replace(motion, markers=markers, valid=valid), k


def test_kabsch_recovers_a_rigid_motion():
    rng = np.random.default_rng(3)
    src = rng.normal(size=(5, 3))
    angle = 0.7
    rot = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    r, t = kabsch(src, src @ rot.T + [0.1, -0.2, 0.3])
    assert np.allclose(r, rot) and np.allclose(t, [0.1, -0.2, 0.3])


def test_lost_waist_marker_is_rebuilt_near_where_it_was(clips):
    intact, dropped, k = clips
    ms = load_markerset("cmu41")
    assert any(k in c for c in clusters_of(ms, intact.labels))
    filled, report = fill_dropouts(dropped, ms)
    assert filled.valid[LOST, k].all()
    err = np.linalg.norm(filled.markers[LOST, k] - intact.markers[LOST, k], axis=-1)
    held = np.linalg.norm(intact.markers[LOST.start - 1, k] - intact.markers[LOST, k], axis=-1)  # the old fill
    assert err.mean() < 0.015 and err.mean() < held.mean() / 5  # soft tissue deforms the cluster by 1-2 cm
    assert report["RFWT"] == {"frames_missing": 200, "frames_rebuilt": 200, "frames_interpolated": 0,
                              "ranges": [[100, 299]]}


def test_retarget_with_the_dropout_keeps_its_targets_and_reports_the_frames(clips):
    intact, dropped, _ = clips

    def run(m):
        return RileyRetargeter(RileyConfig(plot=False)).retarget(m, StageContext(show_progress=False)).report

    base, hole = run(intact), run(dropped)
    assert hole["marker_dropouts"]["RFWT"]["ranges"] == [[100, 299]]
    assert hole["keypoint_invalid_frames"] == {}
    assert hole["keypoint_rms_m"] <= 0.015 and hole["keypoint_rms_m"] <= base["keypoint_rms_m"] + 0.001
    for side in ("left_hip", "right_hip"):
        assert hole["keypoint_rms_by_name_m"][side] <= base["keypoint_rms_by_name_m"][side] + 0.002


def test_batched_kabsch_matches_the_single_one():
    rng = np.random.default_rng(4)
    src, dst = rng.normal(size=(2, 3, 5, 3)), rng.normal(size=(2, 3, 5, 3))
    rot, shift = kabsch_batch(src, dst)
    for a in range(2):
        for b in range(3):
            r, t = kabsch(src[a, b], dst[a, b])
            assert np.allclose(rot[a, b], r) and np.allclose(shift[a, b], t)


def _lose(motion, labels, frames):
    markers, valid = np.array(motion.markers), np.array(motion.valid)
    for lab in labels:
        k = motion.labels.index(lab)
        markers[frames, k], valid[frames, k] = np.nan, False
    return dataclasses.replace(motion, markers=markers, valid=valid)


@pytest.mark.parametrize("label", ["LKNE", "LWRA"])
def test_a_lone_marker_is_rebuilt_from_the_markers_that_keep_their_distance(clips, label):
    intact, _, _ = clips
    k = intact.labels.index(label)  # a single-marker knee, one of the hand's two: no cluster of the set holds it
    assert not any(k in c for c in clusters_of(load_markerset("cmu41"), intact.labels))
    lost = slice(30, 330)
    hole = _lose(intact, [label], lost)
    found = {intact.labels[c] for c in companions(hole.markers, hole.valid, k)}
    assert found <= {"LTHI", "LSHN", "LANK", "LFWT", "LHEE", "LWRB", "LFIN", "LFRM", "LELB"} and len(found) >= 3
    filled, report = fill_dropouts(hole, load_markerset("cmu41"))
    assert report[label]["frames_rebuilt"] == 300 and report[label]["frames_interpolated"] == 0
    err = np.linalg.norm(filled.markers[lost, k] - intact.markers[lost, k], axis=-1)
    assert err.mean() < 0.015  # held at frame 29 it is off by far more
    assert np.linalg.norm(intact.markers[29, k] - intact.markers[lost, k], axis=-1).mean() > 3 * err.mean()


def test_retarget_with_a_lost_knee_marker_keeps_its_targets(clips):
    intact, _, _ = clips
    run = RileyRetargeter(RileyConfig(plot=False)).retarget
    base = run(intact, StageContext(show_progress=False)).report
    hole = run(_lose(intact, ["LKNE"], slice(30, 330)), StageContext(show_progress=False)).report
    assert hole["keypoint_invalid_frames"] == {}  # before: left knee and ankle zero-weighted for 300 frames
    assert hole["keypoint_rms_m"] <= base["keypoint_rms_m"] + 0.002
    assert hole["foot_skate_mean_mm"] <= 5.0 and hole["penetration_max_mm"] <= 2.0
    assert hole["time_scale_needed"] <= base["time_scale_needed"] * 1.2


def test_short_random_gaps_are_filled(clips):
    intact, _, _ = clips
    rng = np.random.default_rng(0)
    markers, valid = np.array(intact.markers), np.array(intact.valid)
    for k in range(len(intact.labels)):
        for _ in range(2):
            start, length = int(rng.integers(0, 340)), int(rng.integers(5, 21))
            markers[start:start + length, k], valid[start:start + length, k] = np.nan, False
    filled, report = fill_dropouts(dataclasses.replace(intact, markers=markers, valid=valid), load_markerset("cmu41"))
    assert filled.valid.all()
    assert sum(r["frames_rebuilt"] for r in report.values()) == int((~valid).sum())
    err = np.linalg.norm(filled.markers - intact.markers, axis=-1)[~valid]
    assert err.mean() < 0.008


def test_a_marker_that_cannot_be_rebuilt_is_reported_per_keypoint(clips):
    intact, _, _ = clips
    # every marker lost for 0.25 s: no cluster sees three, and the gap is longer than an interpolated one
    report = RileyRetargeter(RileyConfig(plot=False)).retarget(
        _lose(intact, intact.labels, slice(50, 80)), StageContext(show_progress=False)).report
    assert report["marker_dropouts"]["LKNE"]["frames_rebuilt"] == 0
    assert report["keypoint_invalid_frames"]["left_knee"] == {"frames": 30, "ranges": [[50, 79]]}


def test_two_markers_of_one_cluster_lost_together_are_both_rebuilt():
    motion = ingest(clip("cmu_135_02_karate_empi.c3d"))
    intact = dataclasses.replace(motion, markers=motion.markers[:1500], valid=motion.valid[:1500])
    lost = slice(100, 500)
    hole = _lose(intact, ["LFWT", "LBWT"], lost)  # the pelvis cluster keeps two of its four markers
    filled, report = fill_dropouts(hole, load_markerset("cmu41"))
    assert report["LFWT"]["frames_rebuilt"] == 400 and report["LBWT"]["frames_rebuilt"] == 400
    for label in ("LFWT", "LBWT"):  # LBWT from the markers that keep their distance, then LFWT from the cluster
        k = intact.labels.index(label)
        assert np.linalg.norm(filled.markers[lost, k] - intact.markers[lost, k], axis=-1).mean() < 0.025
