"""The run's stage graph is checked before anything is written: a stage with no upstream artifact exits 2."""

from __future__ import annotations

import json

import pytest

from pipeline.cli import main
from pipeline.config import parse_config
from pipeline.errors import ConfigError
from pipeline.plugins import get_registry

from .conftest import clip

CLIP = str(clip("cmu_basketball_dribble_shoot.c3d"))


def _write(path, text: str):
    path.write_text(text)
    return str(path)


def test_features_without_retarget_exits_2_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "runs"
    cfg = _write(tmp_path / "run.toml", f'[run]\nname = "x"\noutput = "{out}"\n'
                                        f'[ingest]\nplugin = "c3d"\nsource = "{CLIP}"\n[features]\nplugin = "pca"\n')
    assert main(["run", cfg]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("synergy: error: [features] plugin 'pca' needs a robot_trajectory, "
                                                   "made by [retarget]")
    assert "add a [retarget] table" in err and 'input = "runs/<run>/02_retarget"' in err
    assert not out.exists()
    assert main(["run", cfg, "--json"]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is False and doc["type"] == "ConfigError" and "made by [retarget]" in doc["error"]


def test_a_squat_with_no_select_exits_2_and_keeps_the_earlier_run(tmp_path, capsys):
    out = tmp_path / "runs"
    base = f'[run]\nname = "squat"\noutput = "{out}"\n[ingest]\nplugin = "c3d"\nsource = "{CLIP}"\n'
    assert main(["run", _write(tmp_path / "ok.toml", base)]) == 0
    capsys.readouterr()
    before = sorted(p.name for p in (out / "squat").iterdir())
    bad = _write(tmp_path / "bad.toml", base + '[retarget]\nplugin = "riley"\n[features]\nplugin = "pca"\n'
                                               '[execute]\nplugin = "squat"\n')
    assert main(["run", bad, "--force"]) == 2
    err = capsys.readouterr().err
    assert "[execute] plugin 'squat' needs a feature_space, made by [select]" in err
    assert sorted(p.name for p in (out / "squat").iterdir()) == before  # --force replaced nothing


def _parse(tmp_path, **tables: dict) -> object:
    raw = {"run": {"name": "x", "output": str(tmp_path / "runs")}, **tables}
    return parse_config(raw, get_registry())


@pytest.mark.parametrize(("tables", "needle"), [
    ({"select": {"plugin": "manipulability"}}, "[select] plugin 'manipulability' needs a feature_basis, made by "
                                               "[features]"),
    ({"learn": {"plugin": "punch", "use_space": True}}, "[learn] plugin 'punch' needs a feature_space, made by "
                                                        "[select]"),
    ({"execute": {"plugin": "punch"}}, "[execute] plugin 'punch' needs a policy, made by [learn]"),
    ({"execute": {"plugin": "hardware"}}, "[execute] plugin 'hardware' needs a robot_trajectory, made by [retarget]"),
    ({"retarget": {"plugin": "riley"}}, "[retarget] plugin 'riley' needs a motion, made by [ingest]"),
    ({"features": {"plugin": "pca"}, "select": {"plugin": "manipulability"}},
     "[features] plugin 'pca' needs a robot_trajectory"),
])
def test_each_missing_upstream_stage_is_named(tmp_path, tables, needle):
    with pytest.raises(ConfigError) as caught:
        _parse(tmp_path, **tables)
    assert str(caught.value).startswith(needle)


def test_what_a_plugin_needs_follows_its_options_and_inputs(tmp_path):
    _parse(tmp_path, execute={"plugin": "squat", "mode": "joint"})  # the minimum-norm squat needs no space
    _parse(tmp_path, learn={"plugin": "punch", "use_space": False}, execute={"plugin": "punch"})
    _parse(tmp_path, execute={"plugin": "mujoco"})  # holds the stand pose
    _parse(tmp_path, features={"plugin": "pca", "input": "runs/a/02_retarget"},
           select={"plugin": "manipulability"}, execute={"plugin": "squat"})
    _parse(tmp_path, select={"plugin": "manipulability", "input": ["runs/a/03_features", "runs/a/02_retarget"]})
    with pytest.raises(ConfigError, match=r"needs a policy, made by \[learn\]"):
        _parse(tmp_path, select={"plugin": "manipulability", "input": "f"}, execute={"plugin": "punch"})


def test_the_single_stage_command_is_checked_too(tmp_path, capsys):
    out = tmp_path / "alone"
    assert main(["execute", "--on", "punch", "--out", str(out)]) == 2
    assert "needs a policy, made by [learn]" in capsys.readouterr().err
    assert not out.exists()
