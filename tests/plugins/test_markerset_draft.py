"""`synergy markerset draft`: a marker set proposed from a clip's labels retargets with no hand edit on the
shipped CMU and Plug-in Gait C3D files, renamed labels are still found, and what it cannot find is a TODO."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import pytest

from pipeline.cli import main
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.draft import draft
from plugins.riley.markerset import load_markerset

from ..conftest import clip
from .test_riley_retarget import ingest

C3D = {"cmu_basketball_dribble_shoot.c3d": "cmu41", "cmu_135_02_karate_empi.c3d": "cmu41",
       "cmu_85_02_jumptwist.c3d": "cmu41", "cmu_85_12_breakdance_sequence.c3d": "cmu41",
       "btk_pig_fullbody_walk.c3d": "plugin_gait"}
OTHER = {"addbiomech_subject4_squats1.trc": "addbiomech", "cmu_12_01_walk.bvh": "bvh_cmu"}
"""The shared clips that are not C3D: their drafts need no edit either."""


def _retarget_short(motion, marker_set: Path):
    short = dataclasses.replace(motion, markers=motion.markers[:60], valid=motion.valid[:60])
    return RileyRetargeter(RileyConfig(plot=False, marker_set=str(marker_set))).retarget(
        short, StageContext(show_progress=False))


@pytest.mark.parametrize("name", list(C3D) + list(OTHER))
def test_draft_of_each_shared_clip_retargets_without_edits(name, tmp_path):
    out = tmp_path / "my_set.toml"
    assert main(["markerset", "draft", str(clip(name)), "--out", str(out)]) == 0
    text = out.read_text()
    assert f"'{({**C3D, **OTHER})[name]}'" in text and "TODO_" not in text
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the draft is in the current format
        assert load_markerset(str(out)).version == 2
    traj = _retarget_short(ingest(clip(name)), out)
    assert traj.report["joint_limit_violations"] == 0
    assert traj.report["keypoint_rms_m"] < 0.03


def test_renamed_labels_are_guessed_and_commented_and_missing_ones_left_todo(tmp_path):
    motion = ingest(clip("btk_pig_fullbody_walk.c3d"))
    spelled = {"L": "Left_", "R": "Right_"}
    renamed = tuple(spelled[lab[0]] + lab[1:] if lab[0] in spelled and lab != "RBAK" else lab
                    for lab in motion.labels)
    keep = [k for k, lab in enumerate(renamed) if lab != "Left_HEE"]
    user = dataclasses.replace(motion, labels=tuple(renamed[k] for k in keep), markers=motion.markers[:, keep],
                               valid=motion.valid[:, keep])
    result = draft(user)
    assert result.template == "plugin_gait"
    assert result.guesses["LASI"][0] == "Left_ASI" and result.guesses["RKNE"][0] == "Right_KNE"
    assert "# guessed: Left_ASI for plugin_gait's LASI" in result.text
    assert "LHEE" in result.todo and '"TODO_LHEE"' in result.text
    out = tmp_path / "user.toml"
    out.write_text(result.text.replace("TODO_LHEE", "Left_ANK"))  # the documented one-line edit
    assert _retarget_short(user, out).report["joint_limit_violations"] == 0


def test_errors_point_to_set_marker_set(tmp_path, capsys):
    assert main(["markerset", "draft", str(tmp_path / "nope.c3d"), "--out", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nope.c3d: no such file" in err
    motion = ingest(clip("cmu_basketball_dribble_shoot.c3d"))
    keep = [k for k, lab in enumerate(motion.labels) if lab != "LKNE"]
    cut = dataclasses.replace(motion, markers=motion.markers[:, keep], valid=motion.valid[:, keep],
                              labels=tuple(motion.labels[k] for k in keep))
    with pytest.raises(Exception, match=r"--set marker_set=my_set.toml"):
        RileyRetargeter(RileyConfig(plot=False)).retarget(cut, StageContext(show_progress=False))


def test_an_existing_out_file_is_kept_unless_forced_and_a_retargeter_without_marker_sets_refuses(tmp_path, capsys):
    src = clip("btk_pig_fullbody_walk.c3d")
    out = tmp_path / "mine.toml"
    out.write_text("# my edits\n")
    assert main(["markerset", "draft", str(src), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists" in err and "--force" in err
    assert out.read_text() == "# my edits\n"
    assert main(["markerset", "draft", str(src), "--out", str(tmp_path / "new.toml"), "--retargeter", "joints"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "'joints' maps no marker sets" in err
    assert main(["markerset", "draft", str(src), "--out", str(out), "--force"]) == 0
    assert load_markerset(str(out)).keypoints and out.read_text() != "# my edits\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]  # no temporary, nothing for joints


def test_a_sparser_lab_drafts_without_todo_and_no_label_is_used_twice(tmp_path):
    motion = ingest(clip("cmu_basketball_dribble_shoot.c3d"))
    gone = {"LFHD", "RFHD", "LBHD", "RBHD", "T10", "STRN", "RBAC", "LTHI", "RTHI", "LWRB"}  # 10 fewer markers
    keep = [k for k, lab in enumerate(motion.labels) if lab not in gone]
    sparse = dataclasses.replace(motion, labels=tuple("Lab07:" + motion.labels[k] for k in keep),
                                 markers=motion.markers[:, keep], valid=motion.valid[:, keep])
    result = draft(sparse)
    assert result.todo == [] and "TODO_" not in result.text
    labels = [g[0] for g in result.guesses.values()]
    assert len(labels) == len(set(labels))  # before: LWRB guessed as Lab07:LWRA, the hand's other marker
    assert "LWRB" not in result.guesses
    assert "# CHECK: no label resembles LWRB; averaged over the other markers" in result.text
    assert "# keypoints.head (optional) left out" in result.text
    out = tmp_path / "sparse.toml"
    out.write_text(result.text)
    ms = load_markerset(str(out))
    assert ms.keypoints["left_hand"]["markers"] == ["Lab07:LWRA"] and "head" not in ms.keypoints
    traj = _retarget_short(sparse, out)
    assert traj.report["joint_limit_violations"] == 0 and traj.report["keypoint_rms_m"] < 0.03


def test_anatomical_words_of_another_vendor_are_read_as_the_abbreviations(tmp_path):
    motion = ingest(clip("btk_pig_fullbody_walk.c3d"))
    words = {"ASI": "Waist{s}Front", "PSI": "Waist{s}Back", "KNE": "{s}KneeOut", "ANK": "{s}AnkleOut",
             "HEE": "{s}Heel", "TOE": "{s}ToeIn", "SHO": "{s}ShoulderTop", "ELB": "{s}ElbowOut",
             "WRA": "{s}WristOut", "WRB": "{s}WristIn"}  # OptiTrack Motive's way of naming them
    motive = tuple({"C7": "BackTop", "CLAV": "Chest"}.get(lab, words[lab[1:]].format(s=lab[0]) if lab[1:] in words
                                                          and lab[0] in "LR" else lab) for lab in motion.labels)
    assert "WaistLFront" in motive and "RKneeOut" in motive and "BackTop" in motive
    user = dataclasses.replace(motion, labels=motive)
    result = draft(user)
    assert result.todo == [] and "TODO_" not in result.text
    assert result.guesses["LKNE"][0] == "LKneeOut" and result.guesses["C7"][0] == "BackTop"
    hip = result.guesses.get("LASI", result.guesses.get("LFWT"))  # the PiG or the CMU template: the same regression
    assert hip is not None and hip[0] == "WaistLFront"
    out = tmp_path / "motive.toml"
    out.write_text(result.text)
    traj = _retarget_short(user, out)
    assert traj.report["joint_limit_violations"] == 0 and traj.report["keypoint_rms_m"] < 0.03
