"""The c3d ingester on the real files of data/ and tests/data/."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.axes import to_z_up
from pipeline.errors import DataError
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig

from ..conftest import clip


def ingest(path, **cfg):
    return C3dIngester(C3dIngesterConfig(plot=False, **cfg)).ingest(path, StageContext())


def test_cmu_clip_in_metres_z_up_prefix_stripped_first_frame_kept():
    m = ingest(clip("cmu_basketball_dribble_shoot.c3d"))
    assert m.markers.shape == (494, 41, 3) and m.rate == 120.0 and m.first_frame == 187
    assert "LFHD" in m.labels and not any(":" in lab for lab in m.labels)
    head = m.markers[:, m.labels.index("LFHD"), 2]
    ankle = m.markers[:, m.labels.index("LANK"), 2]
    assert 1.4 < np.median(head) < 2.0 and np.median(ankle) < 0.2  # metres, z up
    assert m.source["units"] == "mm" and m.source["up_axis"] == "z"
    assert m.valid.all()


def test_plug_in_gait_model_outputs_are_filtered_and_invalid_samples_masked():
    m = ingest(clip("btk_pig_fullbody_walk.c3d"))
    assert "LHipAngles" not in m.labels and "LGroundReactionForce" not in m.labels
    assert "LASI" in m.labels and m.first_frame == 148 and m.rate == 100.0
    assert 0.5 < m.valid.mean() < 1.0
    assert np.all(np.isnan(m.markers[~m.valid]))


def test_y_up_rotation_is_proper():
    pts = np.array([[1.0, 2.0, 3.0]])
    out = to_z_up(pts, "y")
    assert out[0, 2] == 2.0 and np.isclose(np.linalg.norm(out), np.linalg.norm(pts))


def test_truncated_file_is_one_clear_error(tmp_path):
    data = clip("cmu_85_02_jumptwist.c3d").read_bytes()
    bad = tmp_path / "cut.c3d"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match=r"cut.c3d: truncated: header promises 810 frames, file holds"):
        ingest(bad)
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(b"\x00" * 100)
    with pytest.raises(DataError, match=r"junk.c3d: not a readable C3D file"):
        ingest(junk)


def test_empty_and_renamed_files(tmp_path):
    empty = tmp_path / "empty.c3d"
    empty.write_bytes(b"")
    with pytest.raises(DataError, match=r"empty.c3d: not a readable C3D file"):
        ingest(empty)
    text = tmp_path / "notes.c3d"
    text.write_text("this is a text file renamed to .c3d\n" * 40)
    with pytest.raises(DataError, match=r"notes.c3d: not a readable C3D file .* check that the file is complete"):
        ingest(text)


def test_gap_policies():
    path = clip("btk_pig_fullbody_walk.c3d")
    masked = C3dIngester(C3dIngesterConfig(plot=False)).read(path, StageContext())
    assert masked.repairs["gaps"] == {"LFHD": [[148, 177]]}
    with pytest.raises(DataError, match=r"gaps in 1 markers: LFHD \(frames 148-177\); set \[ingest\] gaps"):
        C3dIngester(C3dIngesterConfig(plot=False, gaps="error")).read(path, StageContext())


def test_cli_bad_file_exits_2_and_writes_nothing(tmp_path):
    import subprocess
    import sys

    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"\x01\x50" + b"\x00" * 600)
    out = tmp_path / "runs" / "x"
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "ingest", str(bad), "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("synergy: error: ") and "bad.c3d" in proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("name", ["cmu_basketball_dribble_shoot.c3d", "btk_pig_fullbody_walk.c3d",
                                  "cmu_85_02_jumptwist.c3d"])
def test_vectorised_point_read_equals_the_c3d_reader(name):
    import warnings

    import c3d

    from plugins.c3d_ingest._points import read_points

    path = clip(name)
    with path.open("rb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(fh)
        frames = np.array([p.copy() for _, p, _ in reader.read_frames(copy=False)])
        xyz, valid, promised = read_points(reader, fh)
    assert promised == len(frames) == len(xyz)
    assert np.array_equal(valid, frames[..., 3] >= 0)
    assert np.array_equal(xyz[valid], frames[..., :3][valid].astype(np.float64))


@pytest.mark.parametrize(("name", "points", "frames", "rate", "first"), [
    ("btk_pig_fullbody_walk.c3d", 35, 315, 100.0, 148),
    ("cmu_135_02_karate_empi.c3d", 41, 5202, 120.0, 1),
    ("cmu_85_02_jumptwist.c3d", 41, 810, 120.0, 1),
    ("cmu_85_12_breakdance_sequence.c3d", 41, 4499, 120.0, 1),
    ("cmu_basketball_dribble_shoot.c3d", 41, 494, 120.0, 187),
])
def test_every_shared_c3d_matches_provenance_with_the_head_above_the_ankles(name, points, frames, rate,
                                                                           first):
    m = ingest(clip(name))
    assert (len(m.labels), m.markers.shape[0], m.rate, m.first_frame) == (points, frames, rate, first)
    head = np.nanmean([m.markers[:, m.labels.index(lab), 2] for lab in ("LBHD", "RBHD", "RFHD")], axis=0)
    ankles = np.nanmean([m.markers[:, m.labels.index(lab), 2] for lab in ("LANK", "RANK")], axis=0)
    # 90th percentile: the breakdance spends much of its time on the floor
    assert 1.2 <= np.nanpercentile(head - ankles, 90) <= 2.0
