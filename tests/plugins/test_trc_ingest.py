"""The trc ingester on the AddBiomechanics squats (OpenSim TRC, metres, y up) and on damaged copies."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import DataError
from pipeline.stages import StageContext
from pipeline.testing import check_deterministic, check_plugin_class
from plugins.trc_ingest import TrcIngester, TrcIngesterConfig

from ..conftest import clip

ROW0 = 6  # index in the line list of frame row 0 (file line 7; line 6 is blank)


def ingest(path, **cfg):
    return TrcIngester(TrcIngesterConfig(plot=False, **cfg)).ingest(path, StageContext())


@pytest.fixture(scope="module")
def squats_path():
    return clip("addbiomech_subject4_squats1.trc")


@pytest.fixture(scope="module")
def squats(squats_path):
    return ingest(squats_path)


@pytest.fixture(scope="module")
def squats_lines(squats_path):
    return squats_path.read_text().splitlines()


def write(tmp_path, lines, name="bad.trc"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def set_cell(lines, index, column, value):
    cells = lines[index].split("\t")
    cells[column] = value
    return [*lines[:index], "\t".join(cells), *lines[index + 1:]]


def test_squats_counts_rate_first_frame_and_labels_match_provenance(squats):
    # PROVENANCE.md: 51 markers, 1346 frames @ 100 Hz = 13.46 s, units m
    assert squats.markers.shape == (1346, 51, 3) and squats.rate == 100.0 and squats.first_frame == 1
    assert squats.labels[:3] == ("C7", "L.ASIS", "L.PSIS") and squats.labels[-1] == "r_toe"
    assert np.isclose(squats.duration, 13.45) and squats.valid.all()
    assert squats.source["units"] == "m" and squats.source["scale_to_m"] == 1.0
    assert squats.source["up_axis"] == "y" and squats.source["up_axis_detected"]


def test_heights_are_metres_z_up_and_the_subject_squats(squats, squats_path):
    z = squats.markers[..., 2]
    lab = squats.labels.index
    ankles = (z[:, lab("L_ankle")] + z[:, lab("r_ankle")]) / 2
    assert 1.2 < np.median(z[:, lab("C7")] - ankles) < 2.0  # C7 is the topmost marker (no head markers)
    assert np.median(ankles) < 0.2 and np.nanmin(z) > -0.05
    pelvis = z[:, lab("L.ASIS")]
    assert pelvis.max() - pelvis.min() > 0.25  # squat depth
    assert np.array_equal(ingest(squats_path, up_axis="y").markers, squats.markers)


def test_header_units_and_config_units_are_applied(squats, squats_lines, tmp_path):
    lines = list(squats_lines)
    lines[2] = lines[2].replace("\tm\t", "\tmm\t")
    mm = ingest(write(tmp_path, lines, "mm.trc"), up_axis="y")
    assert mm.source["units"] == "mm" and np.allclose(mm.markers * 1000, squats.markers)
    assert ingest(write(tmp_path, lines, "mm.trc"), up_axis="y", units="m").source["units"] == "m"


def test_empty_cells_and_nan_are_masked_not_dropped(squats_lines, tmp_path):
    lines = list(squats_lines)
    for f in range(10, 14):  # C7 missing in frames 10-13 (file frames 11-14)
        for c in (2, 3, 4):
            lines = set_cell(lines, ROW0 + f, c, "")
    lines = set_cell(lines, ROW0 + 20, 5, "NaN")  # L.ASIS x
    path = write(tmp_path, lines, "gaps.trc")
    m = ingest(path)
    assert m.markers.shape == (1346, 51, 3) and (~m.valid).sum() == 5
    assert not m.valid[10:14, 0].any() and not m.valid[20, 1] and np.isnan(m.markers[~m.valid]).all()
    read = TrcIngester(TrcIngesterConfig(plot=False)).read(path, StageContext())
    assert read.repairs["gaps"] == {"C7": [[11, 14]], "L.ASIS": [[21, 21]]}


def test_plot_written_to_extras(squats_path, tmp_path):
    TrcIngester(TrcIngesterConfig(plot=True)).ingest(squats_path, StageContext(extras_dir=tmp_path))
    assert (tmp_path / "markers.png").stat().st_size > 0


def test_conformance_and_determinism(squats_path):
    check_plugin_class(TrcIngester)
    check_deterministic(lambda: ingest(squats_path))


@pytest.mark.parametrize(("edit", "message"), [
    (lambda ls: [], r"bad.trc: the file is empty; re-export"),
    (lambda ls: ["Frame#\tTime", *ls[1:]], r"bad.trc: line 1 reads 'Frame#\\tTime', not 'PathFileType \.\.\.'; "
                                           r"is this really an OpenSim TRC file"),
    (lambda ls: ls[:3], r"bad.trc: truncated: only 3 lines, the TRC header needs 5"),
    (lambda ls: [ls[0], ls[1].replace("NumMarkers", "Markers"), *ls[2:]],
     r"bad.trc: header lines 2-3 lack NumMarkers; write the standard TRC header"),
    (lambda ls: [ls[0], ls[1], ls[2].replace("\t51\t", "\t50\t"), *ls[3:]],
     r"bad.trc: NumMarkers is 50 but line 4 names 51 markers; correct NumMarkers or the marker-name row"),
    (lambda ls: [ls[0], ls[1], ls[2].replace("100", "fast", 1), *ls[3:]], r"bad.trc: line 3: DataRate is 'fast'"),
    (lambda ls: [ls[0], ls[1], ls[2].replace("\tm\t", "\tinches\t"), *ls[3:]],
     r"bad.trc: line 3: Units is 'inches'; set \[ingest\] units to one of mm, cm, m"),
    (lambda ls: [*ls[:3], ls[3].replace("Frame#", "Frame"), *ls[4:]], r"bad.trc: line 4 starts 'Frame"),
    (lambda ls: [*ls[:3], ls[3].replace("L_toe", "C7"), *ls[4:]], r"bad.trc: line 4 names markers \['C7'\] more"),
    (lambda ls: [*ls[:ROW0 + 7], ls[ROW0 + 7].rsplit("\t", 1)[0], *ls[ROW0 + 8:]],
     r"bad.trc: frame row 7 \(line 14\) has 154 columns, expected 155 \(Frame#, Time and x y z for 51 markers\); "
     r"fix or remove that row"),
    (lambda ls: [*ls[:ROW0 + 7], ls[ROW0 + 7] + "\t1.0", *ls[ROW0 + 8:]], r"bad.trc: frame row 7 \(line 14\) has 156"),
    (lambda ls: [*ls[:-1], ls[-1][:200]],
     r"bad.trc: frame row 1345 \(line 1352\) has \d+ columns, expected 155 .*; the file is truncated: re-export"),
    (lambda ls: ls[:-46], r"bad.trc: truncated: header says NumFrames 1346 but the file holds 1300 frame rows; "
                          r"re-export or re-copy the file, or correct NumFrames"),
    (lambda ls: ls[:ROW0], r"bad.trc: truncated: header says NumFrames 1346 but the file holds 0 frame rows"),
    (lambda ls: set_cell(ls, ROW0 + 3, 8, "1.2.3"),
     r"bad.trc: frame row 3 \(line 10\) has non-numeric value '1.2.3' in column L.PSIS X; fix the value"),
    (lambda ls: set_cell(ls, ROW0 + 5, 0, "9"), r"bad.trc: Frame# at line 12 is '9', not the previous Frame# \+ 1; "
                                               r"Motion frames must be evenly spaced"),
])
def test_errors_name_the_file_the_place_and_the_fix(squats_lines, tmp_path, edit, message):
    with pytest.raises(DataError, match=message):
        ingest(write(tmp_path, edit(list(squats_lines))))
