"""The failure classes of issue #18, one C3D written per class (tests/plugins/_c3d_bytes.py, c3d.Writer).

Each test states the expected points, frames, rate, labels and up axis of what it wrote.
"""

from __future__ import annotations

import io
import subprocess
import sys
import warnings
from pathlib import Path

import c3d
import numpy as np
import pytest

from pipeline.axes import detect_up_axis
from pipeline.errors import DataError
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig

from ._c3d_bytes import DEC, INTEL, SGI, C3dSpec, c3d_bytes, standing_subject

LABELS, PTS = standing_subject()  # 15 markers, 60 frames @ 100 Hz, mm, z up


def write(tmp_path: Path, spec: C3dSpec, name: str = "quirk.c3d") -> Path:
    path = tmp_path / name
    path.write_bytes(c3d_bytes(spec))
    return path


def ingest(path: Path, **cfg):
    return C3dIngester(C3dIngesterConfig(plot=False, **cfg)).read(path, StageContext())


def expect(m, points_mm: np.ndarray, labels, *, frames: int = 60, rate: float = 100.0, up: str = "z",
           tol_mm: float = 1e-3) -> None:
    """The motion holds ``points_mm`` (z up, mm) under ``labels``, with the frames, rate and up axis given."""
    assert m.markers.shape == (frames, len(labels), 3)
    assert m.labels == tuple(labels) and m.rate == rate and m.source["up_axis"] == up
    got = m.markers * 1000.0
    assert np.nanmax(np.abs(got - points_mm[:frames])) < tol_mm


def c3d_reader_points(data: bytes) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(io.BytesIO(data))
        return np.array([p[:, :3].copy() for _, p, _ in reader.read_frames()], dtype=np.float64)


@pytest.mark.parametrize("proc", [INTEL, DEC, SGI])
@pytest.mark.parametrize("scale", [-1.0, 0.1])
def test_intel_dec_sgi_float_and_integer_files_read_alike_and_match_the_c3d_package(tmp_path, proc, scale):
    spec = C3dSpec(points=PTS, labels=LABELS, proc=proc, scale=scale, analog_words=4, analog_used=2,
                   analog_rate=200.0)
    path = write(tmp_path, spec)
    m = ingest(path)
    expect(m, PTS, LABELS, tol_mm=2e-4 if scale < 0 else 0.051)  # int16 words of 0.1 mm
    assert np.allclose(m.markers * 1000.0, c3d_reader_points(path.read_bytes()), atol=1e-9, rtol=0)
    assert m.source["processor"] == {INTEL: "Intel", DEC: "DEC", SGI: "SGI/MIPS"}[proc]
    assert any("processor type" in q for q in m.repairs["quirks"]) == (proc != INTEL)


def test_a_file_from_c3d_writer_reads_with_its_screen_axes(tmp_path):
    writer = c3d.Writer(point_rate=100.0)
    writer.set_point_labels(LABELS)
    writer.set_screen_axis("+X", "+Z")
    writer.add_frames([(np.c_[p, np.zeros((len(LABELS), 2))].astype(np.float32), np.zeros((0, 0)))
                       for p in PTS])
    path = tmp_path / "writer.c3d"
    with path.open("wb") as fh, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "No analog data found in file."
        writer.write(fh)
    m = ingest(path)
    expect(m, PTS, LABELS, tol_mm=2e-4)
    assert m.source["up_axis_rule"] == "POINT:Y_SCREEN +Z" and m.first_frame == 1


# 1 -------------------------------------------------------------------------------------------------------
def test_labels_past_point_used_are_stale_and_ignored(tmp_path):
    path = write(tmp_path, C3dSpec(points=PTS, labels=[*LABELS, "0", "0", "STALE"]))
    m = ingest(path)
    expect(m, PTS, LABELS, tol_mm=2e-4)
    assert "18 labels for 15 used points: the labels past POINT:USED are ignored" in m.repairs["quirks"]


def test_more_than_255_points_take_their_labels_from_labels2(tmp_path):
    rng = np.random.default_rng(1)
    extra = PTS[:, :1] + rng.normal(0.0, 300.0, size=(1, 285, 3))  # 285 unlabelled-looking points near the subject
    points = np.concatenate([PTS, extra], axis=1)
    labels = LABELS + [f"M{i:03d}" for i in range(285)]
    m = ingest(write(tmp_path, C3dSpec(points=points, labels=labels)))
    expect(m, points, labels, tol_mm=2e-3)
    assert m.labels[255] == "M240" and m.labels[-1] == "M284"
    assert m.source["up_axis_rule"] == "head above feet (labelled markers)"


def test_more_than_65535_frames_are_counted_by_trial_fields_when_the_header_is_capped(tmp_path):
    frames = 70_000
    t = np.arange(frames)[:, None, None] / 100.0
    points = np.array([[0.0, 0.0, 0.0], [100.0, 0.0, 900.0], [0.0, 100.0, 1700.0]])[None] + np.sin(t) * 10.0
    trial = [("TRIAL", "ACTUAL_START_FIELD", [1, 0]), ("TRIAL", "ACTUAL_END_FIELD", [frames % 65536, 1])]
    spec = C3dSpec(points=points, labels=["A", "B", "C"], header_last=65535, extra=trial)
    m = ingest(write(tmp_path, spec))
    expect(m, points, ["A", "B", "C"], frames=frames, tol_mm=2e-4)
    assert any("TRIAL:ACTUAL_START/END_FIELD gives 70000 frames, the header 65535" in q for q in m.repairs["quirks"])


# 2 -------------------------------------------------------------------------------------------------------
def test_repeated_labels_are_kept_and_renamed_in_a_stated_order(tmp_path):
    labels = list(LABELS)
    labels[2], labels[4] = "LFHD", "LFHD"  # LBHD and C7 written as a second and third LFHD
    m = ingest(write(tmp_path, C3dSpec(points=PTS, labels=labels)))
    want = [*labels[:2], "LFHD#2", labels[3], "LFHD#3", *labels[5:]]
    expect(m, PTS, want, tol_mm=2e-4)
    assert m.source["renamed_duplicates"] == {"LFHD#2": "LFHD", "LFHD#3": "LFHD"}
    assert np.allclose(m.markers[:, m.labels.index("LFHD")] * 1000, PTS[:, 0], atol=2e-4)  # a lookup finds the first
    assert any("2 repeated labels kept and renamed" in q for q in m.repairs["quirks"])


def test_subject_prefixes_that_collide_after_stripping_become_unique(tmp_path):
    labels = [f"{'a' if k < 8 else 'b'}:{'LFHD' if k in (0, 8) else lab}" for k, lab in enumerate(LABELS)]
    m = ingest(write(tmp_path, C3dSpec(points=PTS, labels=labels)))
    assert m.labels[0] == "LFHD" and m.labels[8] == "LFHD#2" and m.markers.shape == (60, 15, 3)


# 3 -------------------------------------------------------------------------------------------------------
def test_a_parameter_written_twice_keeps_the_first_and_the_points_are_read(tmp_path):
    spec = C3dSpec(points=PTS, labels=LABELS, extra=[("SUBJECTS", "BODYMASS", 70.0), ("SUBJECTS", "BODYMASS", 71.0)])
    path = write(tmp_path, spec)
    with pytest.raises(KeyError, match="Parameter already exists"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c3d.Reader(io.BytesIO(path.read_bytes()))  # what made the old ingester refuse the file
    m = ingest(path)
    expect(m, PTS, LABELS, tol_mm=2e-4)
    assert "parameter SUBJECTS:BODYMASS appears 2 times; the first is kept" in m.repairs["quirks"]


# 4 -------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("written", "header", "channels"), [(4, 10, 2), (10, 4, 5), (4, 0, 2)])
def test_an_inconsistent_analog_header_does_not_stop_the_point_read(tmp_path, written, header, channels):
    # ANALOG:USED ``channels`` at 200 Hz (2 samples per frame) and the header's word 3 disagree; ``written``
    # analog words per frame follow each point frame
    spec = C3dSpec(points=PTS, labels=LABELS, analog_words=written, header_analog=header, analog_used=channels,
                   analog_rate=200.0)
    m = ingest(write(tmp_path, spec))
    expect(m, PTS, LABELS, tol_mm=2e-4)
    quirk = next(q for q in m.repairs["quirks"] if q.startswith("header and parameters disagree"))
    assert f"analog words per frame {min(written, header)} or {max(written, header)}: {written} used" in quirk


def test_an_integer_file_with_an_inconsistent_point_count_reads_the_continuous_layout(tmp_path):
    spec = C3dSpec(points=PTS, labels=LABELS, scale=0.1, header_points=16)
    m = ingest(write(tmp_path, spec))
    expect(m, PTS, LABELS, tol_mm=0.051)
    assert any("points per frame 15 or 16: 15 used" in q for q in m.repairs["quirks"])


# 5 -------------------------------------------------------------------------------------------------------
def test_a_file_one_frame_short_is_read_and_reported(tmp_path):
    path = write(tmp_path, C3dSpec(points=PTS, labels=LABELS, frames_written=59, pad=False))
    m = ingest(path)
    expect(m, PTS, LABELS, frames=59, tol_mm=2e-4)
    assert "the file ends 1 frame early: read the 59 of 60 promised frames it holds" in m.repairs["quirks"]
    assert m.source["frames_promised"] == 60
    with pytest.raises(DataError, match=r"quirk.c3d: truncated: header promises 60 frames, file holds 59; "
                                        r"re-export or re-copy the file, or set \[ingest\] truncated = \"read\""):
        ingest(path, truncated="error")


def test_a_file_missing_many_frames_is_refused_unless_the_config_says_read(tmp_path):
    path = write(tmp_path, C3dSpec(points=PTS, labels=LABELS, frames_written=30, pad=False))
    with pytest.raises(DataError, match=r"truncated: header promises 60 frames, file holds 30"):
        ingest(path)
    expect(ingest(path, truncated="read"), PTS, LABELS, frames=30, tol_mm=2e-4)


# 6 -------------------------------------------------------------------------------------------------------
def test_points_without_any_labels_get_generated_names(tmp_path):
    m = ingest(write(tmp_path, C3dSpec(points=PTS, labels=None)))
    expect(m, PTS, [f"P{k:03d}" for k in range(1, 16)], tol_mm=2e-4)
    assert "no POINT:LABELS: the 15 points are named P001..." in m.repairs["quirks"]
    assert m.source["up_axis_rule"] == "largest spread of all points (none is labelled)"


def test_a_file_with_no_points_is_refused_as_such(tmp_path):
    path = write(tmp_path, C3dSpec(points=np.zeros((60, 0, 3)), labels=None, analog_words=4, analog_used=2,
                                   analog_rate=200.0))
    with pytest.raises(DataError, match=r"quirk.c3d: no points \(POINT:USED is 0.*; export the file with its 3D"):
        ingest(path)


# 7 -------------------------------------------------------------------------------------------------------
def test_exact_zero_samples_are_gaps_and_a_file_of_zeros_is_refused(tmp_path):
    pts = PTS.copy()
    pts[10:20, 3] = 0.0  # RBHD drops out for frames 11-20 (first frame 1), written as (0, 0, 0) residual 0
    residual = np.ones(pts.shape[:2])
    residual[10:20, 3] = 0.0
    m = ingest(write(tmp_path, C3dSpec(points=pts, labels=LABELS, residual=residual)))
    expect(m, pts, LABELS, tol_mm=2e-4)
    assert not m.valid[10:20, 3].any() and m.valid.sum() == 60 * 15 - 10
    assert m.repairs["gaps"] == {"RBHD": [[11, 20]]}
    assert "10 samples exactly at (0, 0, 0) treated as gaps (dropouts)" in m.repairs["quirks"]
    kept = ingest(write(tmp_path, C3dSpec(points=pts, labels=LABELS, residual=residual)), zeros="valid")
    assert kept.valid.all() and np.all(kept.markers[10:20, 3] == 0.0)
    zeros = write(tmp_path, C3dSpec(points=np.zeros_like(PTS), labels=LABELS, residual=np.zeros(PTS.shape[:2])),
                  name="zeros.c3d")
    with pytest.raises(DataError, match=r"zeros.c3d: no usable sample: all 900 samples of the 15 markers are "
                                        r"invalid or exactly \(0, 0, 0\); re-export"):
        ingest(zeros)


# 8 -------------------------------------------------------------------------------------------------------
def _with_far_unlabelled(points: np.ndarray) -> tuple[np.ndarray, list[str]]:
    rng = np.random.default_rng(2)
    far = np.zeros((points.shape[0], 6, 3))
    far[..., 0] = points[:, :1, 0] + rng.uniform(-200, 200, size=(1, 6))
    far[..., 1] = rng.uniform(1500, 2400, size=(1, 6)) * np.array([1, -1, 1, -1, 1, -1])  # 1.5-2.4 m aside
    far[..., 2] = rng.uniform(0, 300, size=(1, 6))
    return np.concatenate([points, far], axis=1), [*LABELS, *(f"*{i}" for i in range(6))]


def test_unlabelled_markers_far_away_do_not_decide_the_up_axis(tmp_path):
    points, labels = _with_far_unlabelled(PTS)
    valid = np.ones(points.shape[:2], bool)
    assert detect_up_axis(points / 1000, valid) == "y"  # the old rule, fooled as on the Plug-in Gait files
    by_screen = ingest(write(tmp_path, C3dSpec(points=points, labels=labels, x_screen="+X", y_screen="+Z")))
    expect(by_screen, points, labels, tol_mm=2e-4)
    assert by_screen.source["up_axis_rule"] == "POINT:Y_SCREEN +Z"
    by_anatomy = ingest(write(tmp_path, C3dSpec(points=points, labels=labels)))
    expect(by_anatomy, points, labels, tol_mm=2e-4)
    assert by_anatomy.source["up_axis_rule"] == "head above feet (labelled markers)"


def test_y_up_and_upside_down_files_are_turned_z_up(tmp_path):
    y_up = np.stack([PTS[..., 0], PTS[..., 2], -PTS[..., 1]], axis=-1)  # file y = up, file z = -left
    m = ingest(write(tmp_path, C3dSpec(points=y_up, labels=LABELS, y_screen="+Y")))
    expect(m, PTS, LABELS, up="y", tol_mm=2e-4)
    assert m.source["up_axis_rule"] == "POINT:Y_SCREEN +Y"
    down = PTS * np.array([1.0, -1.0, -1.0])  # z points down
    m = ingest(write(tmp_path, C3dSpec(points=down, labels=LABELS)))
    expect(m, PTS, LABELS, up="-z", tol_mm=2e-4)
    plain = [f"S{k:02d}" for k in range(15)]  # no anatomical names: the spread of the labelled markers decides
    m = ingest(write(tmp_path, C3dSpec(points=y_up, labels=plain)))
    assert m.source["up_axis"] == "y" and m.source["up_axis_rule"] == "largest spread of the labelled markers"


def test_a_screen_axis_with_the_head_below_the_feet_is_overruled_and_a_horizontal_one_trusted(tmp_path):
    m = ingest(write(tmp_path, C3dSpec(points=PTS, labels=LABELS, y_screen="-Z")))
    expect(m, PTS, LABELS, tol_mm=2e-4)
    assert m.source["up_axis_rule"] == "head above feet (labelled markers; POINT:Y_SCREEN overruled)"
    assert "POINT:Y_SCREEN says -Z but the head is above the feet along z; z is used" in m.repairs["quirks"]
    lying = np.stack([PTS[..., 2], PTS[..., 1], PTS[..., 0] * 0.0 + 100.0], axis=-1)  # head-feet along x, z = floor
    m = ingest(write(tmp_path, C3dSpec(points=lying, labels=LABELS, y_screen="+Z")))
    assert m.source["up_axis"] == "z" and m.source["up_axis_rule"] == "POINT:Y_SCREEN +Z"
    assert ingest(write(tmp_path, C3dSpec(points=PTS, labels=LABELS, y_screen="-Z")),
                  up_axis="z").source["up_axis_rule"] == "config up_axis"


# the command line ------------------------------------------------------------------------------------------
def _cli(path: Path, out: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "pipeline.cli", "ingest", str(path), "--out", str(out)],
                          capture_output=True, text=True)


def test_the_cli_prints_the_repairs_and_the_up_axis_rule(tmp_path):
    path = write(tmp_path, C3dSpec(points=PTS, labels=[*LABELS, "0"], proc=DEC, frames_written=59, pad=False))
    proc = _cli(path, tmp_path / "runs" / "ok")
    assert proc.returncode == 0, proc.stderr
    assert "up axis z (head above feet (labelled markers))" in proc.stdout
    assert "repaired: processor type DEC (85): numbers converted; the file ends 1 frame early" in proc.stdout


@pytest.mark.parametrize(("spec", "message"), [
    (C3dSpec(points=np.zeros((60, 0, 3)), labels=None), "no points"),
    (C3dSpec(points=np.zeros_like(PTS), labels=LABELS, residual=np.zeros(PTS.shape[:2])), "no usable sample"),
    (C3dSpec(points=PTS, labels=LABELS, frames_written=20, pad=False), "truncated"),
])
def test_cli_refusals_are_one_line_exit_2_and_write_nothing(tmp_path, spec, message):
    out = tmp_path / "runs" / "bad"
    proc = _cli(write(tmp_path, spec), out)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert proc.stderr.startswith("synergy: error: ") and "quirk.c3d" in proc.stderr and message in proc.stderr
    assert not out.exists()
