"""The bvh ingester on the CMU walk (cgspeed BVH), on small hand-written files, and on damaged copies."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pipeline.errors import DataError
from pipeline.stages import StageContext
from pipeline.testing import check_deterministic, check_plugin_class
from plugins.bvh_ingest import UNIT_SCALE, BvhIngester, BvhIngesterConfig, _rate, choose_scale

from ..conftest import clip

ROW0 = 187  # index in the line list of frame 0 (file line 188; MOTION is line 185)


def ingest(path, **cfg):
    return BvhIngester(BvhIngesterConfig(plot=False, **cfg)).ingest(path, StageContext())


@pytest.fixture(scope="module")
def walk_path():
    return clip("cmu_12_01_walk.bvh")


@pytest.fixture(scope="module")
def walk(walk_path):
    return ingest(walk_path)


@pytest.fixture(scope="module")
def walk_lines(walk_path):
    return walk_path.read_text().splitlines()


def write(tmp_path, lines, name="bad.bvh"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def test_cmu_walk_counts_rate_and_labels_match_provenance(walk):
    # PROVENANCE.md: root Hips, 31 joints (+7 end sites), 96 channels, 524 frames, 120 Hz
    assert walk.markers.shape == (524, 38, 3) and walk.rate == 120.0 and walk.first_frame == 0
    assert walk.source["joints"] == 31 and walk.source["end_sites"] == 7 and walk.source["channels"] == 96
    assert walk.labels[0] == "Hips" and {"Head", "LeftFoot", "RightFoot", "Head_end", "LThumb_end"} <= set(walk.labels)
    assert walk.valid.all() and np.isfinite(walk.markers).all()
    assert walk.source["format"] == "bvh" and walk.source["up_axis"] == "y"


def test_cgspeed_units_are_detected_and_heights_are_metres_z_up(walk):
    assert walk.source["units"] == "cmu" and math.isclose(walk.source["scale_to_m"], 0.0254 / 0.45)
    z = walk.markers[..., 2]
    lab = walk.labels.index
    ankles = (z[:, lab("LeftFoot")] + z[:, lab("RightFoot")]) / 2
    assert 1.2 < np.median(z[:, lab("Head")] - ankles) < 2.0
    assert 0.8 < np.median(z[:, lab("Hips")]) < 1.0  # hips ≈ 16 cgspeed units
    assert -0.1 < np.median(z.min(axis=1)) < 0.1  # the lowest point of each frame is at the floor


def test_walk_hips_move_forward_a_few_metres(walk):
    hips = walk.markers[:, walk.labels.index("Hips")]
    travel = hips[-1, :2] - hips[0, :2]
    assert 3.0 < np.linalg.norm(travel) < 5.0
    assert abs(hips[-1, 2] - hips[0, 2]) < 0.1
    left = walk.markers[0, walk.labels.index("LeftUpLeg")] - walk.markers[0, walk.labels.index("RightUpLeg")]
    facing = np.cross(left, [0.0, 0.0, 1.0])[:2]  # forward = left x up in a right-handed, z-up frame
    assert travel @ facing / (np.linalg.norm(travel) * np.linalg.norm(facing)) > 0.9  # walks forwards


def test_bone_lengths_are_rigid(walk):
    lab = walk.labels.index
    d = np.linalg.norm(walk.markers[:, lab("LeftLeg")] - walk.markers[:, lab("LeftFoot")], axis=1)
    offset = np.array([2.74354, -7.53782, 0.0])  # OFFSET of LeftFoot in the file
    assert np.allclose(d, np.linalg.norm(offset) * UNIT_SCALE["cmu"], atol=1e-9)


def test_end_sites_option_and_auto_up_axis(walk, walk_path):
    joints = ingest(walk_path, end_sites=False)
    assert len(joints.labels) == 31 and not any(lab.endswith("_end") for lab in joints.labels)
    keep = [walk.labels.index(lab) for lab in joints.labels]
    assert np.array_equal(joints.markers, walk.markers[:, keep])
    auto = ingest(walk_path, up_axis="auto")
    assert auto.source["up_axis"] == "y" and auto.source["up_axis_detected"]
    assert np.array_equal(auto.markers, walk.markers)


def test_forward_kinematics_matches_scipy_with_any_channel_and_rotation_order(tmp_path):
    text = [
        "HIERARCHY", "ROOT root", "{", "  OFFSET 1 2 3",
        "  CHANNELS 6 Xrotation Zposition Yrotation Xposition Zrotation Yposition",
        "  JOINT arm { OFFSET 0 0 10 CHANNELS 2 xrotation YROTATION", "    End Site", "    {",
        "      OFFSET 5 0 0", "    }", "  }", "}", "MOTION", "Frames: 2", "Frame Time: 0.01",
        "0 0 0 0 0 0 0 0", "10 7 20 5 30 6 40 50",
    ]
    m = ingest(write(tmp_path, text, "tiny.bvh"), units="m", up_axis="z")
    assert m.labels == ("root", "arm", "arm_end") and m.rate == 100.0
    assert np.allclose(m.markers[0], [[1, 2, 3], [1, 2, 13], [6, 2, 13]])
    r_root = Rotation.from_euler("XYZ", [10, 20, 30], degrees=True)  # intrinsic, listed order
    r_arm = r_root * Rotation.from_euler("XY", [40, 50], degrees=True)
    root = np.array([1 + 5, 2 + 6, 3 + 7])
    arm = root + r_root.apply([0, 0, 10])
    assert np.allclose(m.markers[1], [root, arm, arm + r_arm.apply([5, 0, 0])])


def test_unit_choice():
    assert choose_scale(24.18, "auto", 1.7)[0] == "cmu"
    assert choose_scale(1.5, "auto", 1.7) == ("m", 1.0)
    assert choose_scale(150.0, "auto", 1.7) == ("cm", 0.01)
    assert choose_scale(1600.0, "auto", 1.7) == ("mm", 0.001)
    assert choose_scale(62.0, "auto", 1.7) == ("inch", 0.0254)
    units, scale = choose_scale(5.0, "auto", 1.7)  # no unit fits: scale the skeleton to the height
    assert units == "height" and math.isclose(scale, 1.7 / 5.0)
    assert choose_scale(24.18, "cm", 1.7) == ("cm", 0.01)


def test_units_options_on_the_walk(walk, walk_path):
    raw = ingest(walk_path, units="m")
    assert np.allclose(raw.markers * UNIT_SCALE["cmu"], walk.markers)
    fitted = ingest(walk_path, units="height", height=1.8)
    assert fitted.source["units"] == "height" and math.isclose(fitted.source["rest_height_m"], 1.8)


def test_rate_is_snapped_only_when_the_frame_time_is_a_rounded_whole_rate():
    assert _rate(".0083333") == 120.0 and _rate("0.033333") == 30.0 and _rate("0.01") == 100.0
    assert math.isclose(_rate("0.0333667"), 1 / 0.0333667)


def test_plot_written_to_extras(walk_path, tmp_path):
    BvhIngester(BvhIngesterConfig(plot=True)).ingest(walk_path, StageContext(extras_dir=tmp_path))
    assert (tmp_path / "markers.png").stat().st_size > 0


def test_conformance_and_determinism(walk_path):
    check_plugin_class(BvhIngester)
    check_deterministic(lambda: ingest(walk_path))


def test_nan_is_an_error_or_masks_the_dependent_points(walk_lines, tmp_path):
    lines = list(walk_lines)
    row = lines[ROW0 + 4].split()
    row[9] = "nan"  # channel 9: LeftUpLeg Zrotation (Hips 6, LHipJoint 3)
    lines[ROW0 + 4] = " ".join(row)
    bad = write(tmp_path, lines)
    with pytest.raises(DataError, match=r"bad.bvh: 1 non-finite channel values, first at frame 4 \(LeftUpLeg "
                       r"Zrotation\); repair the file, or set allow_nan = true"):
        ingest(bad)
    m = ingest(bad, allow_nan=True)
    invalid = {m.labels[k] for k in np.flatnonzero(~m.valid[4])}
    assert invalid == {"LeftLeg", "LeftFoot", "LeftToeBase", "LeftToeBase_end"} and m.valid[[3, 5]].all()
    assert np.isnan(m.markers[~m.valid]).all()


@pytest.mark.parametrize(("edit", "message"), [
    (lambda ls: [], r"bad.bvh: the file is empty; re-export"),
    (lambda ls: ["", "   "], r"bad.bvh: the file is empty"),
    (lambda ls: ["HIERARCH", *ls[1:]], r"bad.bvh: missing HIERARCHY \(first line\) \(line 1 reads 'HIERARCH'\)"),
    (lambda ls: ls[:184], r"bad.bvh: missing MOTION section .*is this really a BVH file"),
    (lambda ls: ls[:186] + ls[187:], r"bad.bvh: lines after MOTION \(line 186\) must be 'Frames: <n>' and "
                                     r"'Frame Time: <s>'"),
    (lambda ls: [*ls[:ROW0 + 10], ls[ROW0 + 10] + " 0", *ls[ROW0 + 11:]],
     r"bad.bvh: frame 10 \(line 198\) has 97 values, expected 96 \(one per channel of the HIERARCHY\); fix or "
     r"remove that row"),
    (lambda ls: [*ls[:-1], ls[-1][:40]],
     r"bad.bvh: frame 523 \(line 711\) has \d+ values, expected 96 .*the file is truncated: re-export or re-copy"),
    (lambda ls: ls[:-10], r"bad.bvh: truncated: header says Frames: 524 but the file holds 514 frame rows; "
                          r"re-export or re-copy the file, or correct the Frames: line"),
    (lambda ls: [*ls, ls[-1]], r"bad.bvh: header says Frames: 524 but the file holds 525 frame rows"),
    (lambda ls: [ls[0], *(s.replace("Xrotation", "Wrotation") if n == 9 else s for n, s in enumerate(ls[1:], 2))],
     r"bad.bvh: line 9: unknown channel name 'Wrotation'; use Xposition, Yposition"),
    (lambda ls: [*ls[:ROW0 + 2], ls[ROW0 + 2].replace("0", "x", 1), *ls[ROW0 + 3:]],
     r"bad.bvh: frame 2 \(line 190\) has non-numeric value .*x.* for channel Hips \w+; fix the value"),
    (lambda ls: [*ls[:186], "Frame Time: 0", *ls[187:]], r"bad.bvh: Frame Time is '0'; write the seconds per frame"),
    (lambda ls: [*ls[:182], *ls[183:]], r"bad.bvh: HIERARCHY is incomplete: 'Hips' \(line 2\) is never closed"),
    (lambda ls: [*ls[:4], "\tBONE x", *ls[4:]], r"bad.bvh: line 5: unexpected 'BONE' in HIERARCHY; check the braces"),
    (lambda ls: [*ls[:5], "\tJOINT LHipJoint { }", *ls[5:]],
     r"bad.bvh: line 7: joint name 'LHipJoint' is used twice; rename one"),
    (lambda ls: [ls[0], "JOINT Hips", *ls[2:]], r"bad.bvh: line 2: JOINT is not allowed here"),
    (lambda ls: [s.replace("End Site", "End Sight", 1) for s in ls], r"bad.bvh: line 26: 'End Sight' should read"),
])
def test_errors_name_the_file_the_place_and_the_fix(walk_lines, tmp_path, edit, message):
    with pytest.raises(DataError, match=message):
        ingest(write(tmp_path, edit(list(walk_lines))))
