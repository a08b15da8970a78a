"""Marker-set format 2 (issue #19): limb offsets in the segment's own frame (thigh, shank, thorax built from markers
and the joint centres above), the old pelvis-frame form still read with a warning that says what to convert, and
bad frame references named. Real CMU markers from the repository's basketball clip."""

from __future__ import annotations

import dataclasses
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from pipeline.errors import DataError
from plugins.riley.dropouts import clusters_of
from plugins.riley.markerset import (
    MARKERSET_DIR,
    MarkerSetFormatWarning,
    available_markersets,
    compute_keypoints,
    load_markerset,
    segment_frame,
)

from ..conftest import clip
from .test_riley_retarget import ingest


@pytest.fixture(scope="module")
def motion():
    m = ingest(clip("cmu_basketball_dribble_shoot.c3d"))
    return dataclasses.replace(m, markers=m.markers[:200], valid=m.valid[:200])


def _format_1(tmp_path: Path) -> Path:
    """cmu41 as it was written before format 2: no version, knee/ankle/shoulder offsets in the pelvis frame."""
    text = (MARKERSET_DIR / "cmu41.toml").read_text().replace("version = 2\n", "")
    text = re.sub(r'frame = "(left|right)_(thigh|shank)"|frame = "thorax"', 'frame = "pelvis"', text)
    path = tmp_path / "cmu41_v1.toml"
    path.write_text(text)
    return path


def test_shipped_sets_are_format_2_and_load_without_a_warning():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in available_markersets():
            assert load_markerset(name).version == 2


def test_a_knee_offset_is_perpendicular_to_the_thigh(motion):
    ms = load_markerset("cmu41")
    points, _ = compute_keypoints(motion, ms)
    cols = {lab: motion.markers[:, k] for k, lab in enumerate(motion.labels)}
    for side, marker in (("left", "LKNE"), ("right", "RKNE")):
        shift = points[f"{side}_knee"] - cols[marker]
        thigh = points[f"{side}_hip"] - cols[marker]
        assert np.allclose(np.linalg.norm(shift, axis=1), 0.05)
        cos = np.einsum("ij,ij->i", shift, thigh) / np.linalg.norm(thigh, axis=1) / 0.05
        assert np.abs(cos).max() < 1e-9  # along the thigh's medial-lateral axis, never along the thigh
        # medially: towards the other side of the body
        other = points[f"{'right' if side == 'left' else 'left'}_hip"] - points[f"{side}_hip"]
        assert np.all(np.einsum("ij,ij->i", shift, other) > 0)
        ankle = points[f"{side}_ankle"] - cols[marker.replace("KNE", "ANK")]
        shank = points[f"{side}_knee"] - cols[marker.replace("KNE", "ANK")]
        assert np.abs(np.einsum("ij,ij->i", ankle, shank)).max() < 1e-9


def test_the_thigh_frame_keeps_its_long_axis_and_is_right_handed(motion):
    ms = load_markerset("cmu41")
    points, _ = compute_keypoints(motion, ms)
    cols = {lab: motion.markers[:, k] for k, lab in enumerate(motion.labels)}
    rot = segment_frame(ms.frames["left_thigh"], {**cols, **points})
    up = points["left_hip"] - cols["LKNE"]
    assert np.allclose(rot[:, :, 2], up / np.linalg.norm(up, axis=1, keepdims=True))
    assert np.allclose(np.linalg.det(rot), 1.0)
    assert np.allclose(np.einsum("tji,tjk->tik", rot, rot), np.eye(3))


def test_format_1_is_read_as_written_with_a_warning_naming_the_limb_offsets(tmp_path, motion):
    path = _format_1(tmp_path)
    with pytest.warns(MarkerSetFormatWarning, match=r"cmu41_v1.toml: marker-set format 1 .*left_knee, right_knee, "
                                                     r"left_ankle, right_ankle, left_shoulder, right_shoulder.* "
                                                     r"add version = 2"):
        old = load_markerset(str(path))
    assert old.version == 1
    points, _ = compute_keypoints(motion, old)
    cols = {lab: motion.markers[:, k] for k, lab in enumerate(motion.labels)}
    pelvis = segment_frame(old.frames["pelvis"], cols)
    assert np.allclose(points["left_knee"], cols["LKNE"] + pelvis @ np.array([0.0, -0.05, 0.0]))
    new, _ = compute_keypoints(motion, load_markerset("cmu41"))
    assert np.allclose(points["left_hip"], new["left_hip"]) and not np.allclose(points["left_knee"], new["left_knee"])


def test_an_unknown_version_and_bad_frame_references_are_named(tmp_path, motion):
    text = (MARKERSET_DIR / "cmu41.toml").read_text()
    bad = tmp_path / "v3.toml"
    bad.write_text(text.replace("version = 2", "version = 3"))
    with pytest.raises(DataError, match=r"v3.toml: version = 3 is no marker-set format .* use version = 2"):
        load_markerset(str(bad))
    later = tmp_path / "later.toml"  # the shank frame uses left_knee, but left_knee is the first to need it
    later.write_text(text.replace('frame = "left_thigh"', 'frame = "left_shank"'))
    with pytest.raises(DataError, match=r"\[frames.left_shank\] uses keypoints \['left_knee'\], not defined "
                                        r"before keypoint 'left_knee', which needs the frame"):
        compute_keypoints(motion, load_markerset(str(later)))
    missing = tmp_path / "missing.toml"
    missing.write_text(text.replace('frame = "left_thigh"', 'frame = "thigh"'))
    with pytest.raises(DataError, match=r"keypoint 'left_knee' has frame = 'thigh', which is no \[frames.\*\] table"):
        compute_keypoints(motion, load_markerset(str(missing)))


def test_only_rigid_frames_are_dropout_clusters(motion):
    ms = load_markerset("cmu41")
    assert ms.rigid_frames() == ["pelvis"]  # thighs and shanks use keypoints; the thorax says rigid = false
    labels = list(motion.labels)
    clusters = [{labels[c] for c in cols} for cols in clusters_of(ms, labels)]
    assert {"LFWT", "RFWT", "LBWT", "RBWT"} in clusters
    assert not any({"LKNE", "C7", "LSHO"} & c for c in clusters)


def _head_in_a_frame(tmp_path: Path, optional: bool) -> Path:
    """cmu41 with its head keypoint offset in a head frame built from a marker this clip lacks (``XHEAD``)."""
    text = (MARKERSET_DIR / "cmu41.toml").read_text()
    if not optional:
        text = text.replace("optional = true\n", "")
    text += ('offset = [0.0, 0.0, 0.05]\nframe = "head"\n\n[frames.head]\nup = { from = ["C7"], to = ["XHEAD"] }\n'
             'left = { from = ["RFHD"], to = ["LFHD"] }\n')
    path = tmp_path / f"head_{optional}.toml"
    path.write_text(text)
    return path


def test_an_optional_keypoint_whose_frame_lacks_markers_is_left_out(tmp_path, motion):
    """The frame's markers are the keypoint's too: absent, the optional keypoint is left out, and the set still
    fits the clip (before: KeyError 'XHEAD' from compute_keypoints, and the set counted XHEAD as missing)."""
    ms = load_markerset(str(_head_in_a_frame(tmp_path, optional=True)))
    assert ms.missing(set(motion.labels)) == [] and "XHEAD" in ms.labels_needed(include_optional=True)
    points, _ = compute_keypoints(motion, ms)
    assert "head" not in points and "left_knee" in points


def test_a_required_keypoint_whose_frame_lacks_markers_names_them_and_the_fix(tmp_path, motion):
    ms = load_markerset(str(_head_in_a_frame(tmp_path, optional=False)))
    assert ms.missing(set(motion.labels)) == ["XHEAD"]
    with pytest.raises(DataError, match=r"keypoint 'head' of marker set .*head_False.toml needs \['XHEAD'\] \(its "
                                        r"frame 'head' included\), which the motion lacks; .*--set marker_set="):
        compute_keypoints(motion, ms)


def test_a_draft_from_a_format_1_template_is_written_in_the_current_format(tmp_path, motion):
    """The draft copies its template's frames and offsets; from a format-1 template it says version = 2 (read the
    same way) and marks each limb offset still in the pelvis frame, instead of writing version = 1."""
    from plugins.riley.draft import _write

    with pytest.warns(MarkerSetFormatWarning):
        old = load_markerset(str(_format_1(tmp_path)))
    text, _ = _write(old, {}, [], {}, "clip.c3d", 0)
    assert "\nversion = 2\n" in text and "version = 1" not in text
    assert text.count("CHECK: the template (cmu41, format 1) gives this limb offset in the pelvis frame") >= 2
    path = tmp_path / "draft.toml"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        again = load_markerset(str(path))
    assert again.version == 2 and again.keypoints["left_knee"] == {
        k: [f"TODO_{m}" for m in v] if k == "markers" else v for k, v in old.keypoints["left_knee"].items()}
