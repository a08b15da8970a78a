"""A hand-edited marker set with a table of the wrong shape is refused when it is loaded, in one DataError naming the
file, the table and the key (plugins/riley/markerset_check.py), not with a KeyError or a NumPy shape error from the
keypoint computation; riley's config naming it is refused before anything runs. Each case is one edit of the
shipped cmu41 set."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from pipeline.errors import DataError
from plugins.riley import RileyConfig
from plugins.riley.markerset import MARKERSET_DIR, load_markerset

THIGH_UP = 'up = { from = ["LKNE"], to = ["left_hip"] }'
EDITS = {
    "an axis without to": (THIGH_UP, 'up = { from = ["LKNE"] }',
                           r"\[frames.left_thigh\] up = \{'from': \['LKNE'\]\} must be \{ from = \[...\], to = "),
    "an axis as a string": (THIGH_UP, 'up = "LKNE"', r"\[frames.left_thigh\] up = 'LKNE' must be \{ from = "),
    "one axis": (THIGH_UP + "\n", "", r"\[frames.left_thigh\] axes are \['left'\]: give two of forward, left, up"),
    "an offset of two numbers": ("offset = [-0.19, 0.36, -0.30]", "offset = [-0.19, 0.36]",
                                 r"\[keypoints.left_hip\] offset = \[-0.19, 0.36\] must be three numbers"),
    "a keypoint without markers": ('[keypoints.left_heel]\nmarkers', '[keypoints.left_heel]\nmarker',
                                   r"\[keypoints.left_heel\] markers is missing; it must be a list of marker labels"),
    "a scale of one marker": ('scale = ["LFWT", "RFWT"]', 'scale = ["LFWT"]',
                              r"\[keypoints.left_hip\] scale = \['LFWT'\] must be two marker labels"),
    "rigid as a string": ('[frames.left_thigh]\n', '[frames.left_thigh]\nrigid = "no"\n',
                          r"\[frames.left_thigh\] rigid = 'no' must be true or false"),
    "version = true": ("version = 2", "version = true", r"version = True is no marker-set format"),
    "broken TOML": ("[frames.pelvis]", "[frames.pelvis", r"not valid TOML \(.*line \d+"),
}


def _edited(tmp_path: Path, old: str, new: str) -> Path:
    text = (MARKERSET_DIR / "cmu41.toml").read_text()
    assert old in text  # the edit applies to the shipped file as it is
    path = tmp_path / "edited.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("case", list(EDITS))
def test_a_table_of_the_wrong_shape_is_one_error_naming_the_file_table_and_key(tmp_path: Path, case: str) -> None:
    old, new, message = EDITS[case]
    path = _edited(tmp_path, old, new)
    with pytest.raises(DataError, match=re.escape(str(path)) + r": .*" + message):
        load_markerset(str(path))


def test_the_shipped_sets_pass_the_check() -> None:
    for name in ("addbiomech", "bvh_cmu", "cmu41", "plugin_gait"):
        assert load_markerset(name).keypoints


def test_a_retarget_config_naming_a_bad_set_is_refused_before_anything_runs(tmp_path: Path) -> None:
    path = _edited(tmp_path, *EDITS["an axis without to"][:2])
    with pytest.raises(DataError, match=r"\[frames.left_thigh\] up = "):
        RileyConfig(marker_set=str(path))
