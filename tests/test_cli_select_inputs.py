"""``synergy select FEATURES`` finds the retarget folder(s) the features were fitted on from their meta.json."""

from __future__ import annotations

import json
import shutil

import pytest

from pipeline.cli import main

from .conftest import clip


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """A run with ingest -> retarget -> features, and a features stage run alone on its retarget folder."""
    root = tmp_path_factory.mktemp("select")
    cfg = root / "run.toml"
    cfg.write_text(f'[run]\nname = "chain"\noutput = "{root}"\n'
                   f'[ingest]\nplugin = "c3d"\nsource = "{clip("cmu_basketball_dribble_shoot.c3d")}"\n'
                   '[retarget]\nplugin = "riley"\nplot = false\n[features]\nplugin = "pca"\n')
    assert main(["run", str(cfg)]) == 0
    assert main(["features", str(root / "chain" / "02_retarget"), "--out", str(root / "alone")]) == 0
    return root


def _select(features, out, capsys, *more: str) -> tuple[int, str, str]:
    code = main(["select", str(features), *more, "--set", "plot=false", "--set", "frames=5", "--out", str(out),
                 "--json"])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_select_finds_the_retarget_folder_of_the_same_run(chain, tmp_path, capsys):
    code, out, err = _select(chain / "chain" / "03_features", tmp_path / "s", capsys)
    assert code == 0, err
    retarget = chain / "chain" / "02_retarget"
    assert f"fitted on {retarget}" in err
    meta = json.loads((tmp_path / "s" / "04_select" / "meta.json").read_text())
    assert meta["extra"]["inputs"] == [str(chain / "chain" / "03_features"), str(retarget)]
    assert meta["input_hashes"]["trajectory_0"] == json.loads((retarget / "meta.json").read_text())["content_hash"]
    assert json.loads(out)["stages"][0]["figures"]["chosen_dims"] == meta["fields"]["dims"]


def test_select_finds_the_input_folders_a_features_stage_was_given(chain, tmp_path, capsys):
    code, _, err = _select(chain / "alone" / "03_features", tmp_path / "s", capsys)
    assert code == 0, err
    meta = json.loads((tmp_path / "s" / "04_select" / "meta.json").read_text())
    assert meta["extra"]["inputs"][1] == str(chain / "chain" / "02_retarget")


def test_a_moved_features_folder_says_what_to_pass(chain, tmp_path, capsys):
    moved = tmp_path / "elsewhere" / "03_features"
    shutil.copytree(chain / "chain" / "03_features", moved)
    code, out, err = _select(moved, tmp_path / "s", capsys)
    assert code == 2 and err.count("\n") == 1
    assert f"was fitted on {tmp_path / 'elsewhere' / '02_retarget'}, which is not there" in err
    assert f"`synergy select {moved} RETARGET_FOLDER...`" in err
    assert json.loads(out)["ok"] is False and not (tmp_path / "s").exists()
    code, _, err = _select(moved, tmp_path / "s2", capsys, str(chain / "chain" / "02_retarget"))
    assert code == 0, err  # given explicitly, nothing is looked up
