"""Marker dropouts (issue #19): a waist marker lost for 200 frames of a real CMU clip is rebuilt from the rest
of the pelvis cluster, the retarget stays within its targets, and the report lists the frames."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.dropouts import clusters_of, fill_dropouts, kabsch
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
    assert report["RFWT"] == {"frames_missing": 200, "frames_rebuilt": 200, "ranges": [[100, 299]]}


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


def test_a_marker_that_cannot_be_rebuilt_is_reported_per_keypoint(clips):
    intact, _, _ = clips
    k = intact.labels.index("LKNE")  # a single-marker keypoint: no cluster rebuilds it
    markers, valid = np.array(intact.markers), np.array(intact.valid)
    markers[50:80, k], valid[50:80, k] = np.nan, False
    report = RileyRetargeter(RileyConfig(plot=False)).retarget(
        dataclasses.replace(intact, markers=markers, valid=valid), StageContext(show_progress=False)).report
    assert report["marker_dropouts"]["LKNE"]["frames_rebuilt"] == 0
    assert report["keypoint_invalid_frames"]["left_knee"] == {"frames": 30, "ranges": [[50, 79]]}
