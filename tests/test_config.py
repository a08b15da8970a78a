from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest

from pipeline.cli import main
from pipeline.config import ALLOW_NONFINITE, apply_overrides, build_options, coerce, parse_config
from pipeline.errors import ConfigError
from pipeline.plugins import get_registry

from .conftest import REPO

CLIP = str(REPO / "data" / "cmu_basketball_dribble_shoot.c3d")


def parse(raw):
    return parse_config(raw, get_registry())


def test_valid_config_resolves_defaults():
    cfg = parse({"run": {"name": "x"}, "ingest": {"plugin": "c3d", "source": CLIP, "up_axis": "z"}})
    assert cfg.settings.robot == "hoap2" and cfg.settings.seed == 0
    table = cfg.stages["ingest"].as_table()
    assert table["plugin"] == "c3d" and table["source"] == CLIP and table["up_axis"] == "z"
    assert table["units"] == "auto" and table["strip_prefix"] is True and table["gaps"] == "mask"


@pytest.mark.parametrize(("raw", "message"), [
    ({"ingst": {}}, r"unknown table \[ingst\] \(did you mean 'ingest'\?\); allowed tables: run, ingest, "),
    ({"ingest": {"plugin": "c3dd", "source": CLIP}},
     r"\[ingest\] unknown ingest plugin 'c3dd'; installed ingest plugins: bvh, c3d, rosbag, trc "
     r"\(did you mean 'c3d'\?\)"),
    ({"ingest": {"plugin": "c3d", "source": CLIP, "up_axs": "z"}},
     r"\[ingest\] unknown key 'up_axs' for plugin 'c3d' \(did you mean 'up_axis'\?\); allowed keys: exclude, "
     r"gaps, max_gap, plot, strip_prefix, truncated, units, up_axis, zeros, plugin, source"),
    ({"ingest": {"plugin": "c3d", "source": CLIP, "strip_prefix": "yes"}},
     r"\[ingest\] strip_prefix must be bool, got str 'yes'"),
    ({"ingest": {"plugin": "c3d", "source": CLIP, "up_axis": "w"}},
     r"\[ingest\] up_axis is 'w'; allowed values: 'auto', 'x', 'y', 'z'"),
    ({"ingest": {"plugin": "c3d"}}, r"\[ingest\] needs key 'source'"),
    ({"ingest": {"source": CLIP}}, r"\[ingest\] needs key 'plugin'; installed ingest plugins: bvh, c3d, rosbag, trc"),
    ({"run": {"seed": 1.5}}, r"\[run\] seed must be int, got float 1.5"),
    ({"execute": {"plugin": "mujoco", "duration": "long"}}, r"\[execute\] duration must be float, got str 'long'"),
    ({"execute": {"plugin": "mujoco", "input": 3}}, r"\[execute\] input must be an artifact folder"),
    ({"run": {"robot": "nao"}}, r"\[run\] robot: unknown robot 'nao'; available robots: g1, hoap2, kid"),
    ({"run": {"nmae": "x"}}, r"\[run\] unknown key 'nmae' \(did you mean 'name'\?\); allowed keys: name, output, "
                             r"robot, seed$"),
    ({"retarget": {"plugin": "riley", "marker_set": "nope"}},
     r"\[retarget\] invalid options for plugin 'riley': unknown marker set 'nope'; available: addbiomech"),
])
def test_bad_config_is_one_clear_error(raw, message):
    with pytest.raises(ConfigError, match=message):
        parse(raw)


def test_missing_required_option_names_the_key():
    from dataclasses import dataclass

    from pipeline.config import build_options

    @dataclass
    class Needs:
        gain: float

    with pytest.raises(ConfigError, match=r"\[learn\] plugin 'x' needs key 'gain' \(float\); add `gain = \.\.\.`"):
        build_options(Needs, {}, "learn", "x")


def test_overrides_go_through_the_same_validation():
    raw = apply_overrides({"execute": {"plugin": "mujoco"}}, ["execute.duration=2.5", "run.name=abc"])
    cfg = parse(raw)
    assert cfg.stages["execute"].options.duration == 2.5 and cfg.settings.name == "abc"
    with pytest.raises(ConfigError, match=r"must look like table.key=value"):
        apply_overrides({}, ["duration"])


def test_cli_bad_config_exits_2_without_traceback_and_writes_nothing(tmp_path):
    cfg = tmp_path / "bad.toml"
    out = tmp_path / "runs"
    cfg.write_text(f'[run]\nname = "x"\noutput = "{out}"\n[ingest]\nplugin = "c3d"\nsource = "{CLIP}"\nsmooth = 1\n')
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "run", str(cfg)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0, proc.stderr
    assert proc.stderr.startswith("synergy: error: [ingest] unknown key 'smooth' for plugin 'c3d'")
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert not out.exists()


def test_cli_json_error_is_machine_readable(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[execute]\nplugin = "mujocco"\n')
    assert main(["run", str(cfg), "--json"]) == 2
    out = capsys.readouterr()
    import json

    doc = json.loads(out.out)
    assert doc["ok"] is False and "unknown execute plugin 'mujocco'" in doc["error"]


def test_missing_config_file_and_bad_toml(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[run\n")
    assert main(["run", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err


def test_missing_source_file_writes_nothing(tmp_path, capsys):
    cfg = tmp_path / "c.toml"
    out = tmp_path / "runs"
    cfg.write_text(f'[run]\noutput = "{out}"\n[ingest]\nplugin = "c3d"\nsource = "{tmp_path / "gone.c3d"}"\n')
    assert main(["run", str(cfg)]) == 2
    assert "gone.c3d does not exist" in capsys.readouterr().err
    assert not Path(out).exists()


def _nonfinite_value(hint, bad):
    """A TOML-like value of type ``hint`` that holds the non-finite float ``bad`` (None: no float inside)."""
    origin = typing.get_origin(hint)
    if hint is float:
        return bad
    if origin in (typing.Union, types.UnionType):
        values = [_nonfinite_value(a, bad) for a in typing.get_args(hint)]
        return next((v for v in values if v is not None), None)
    if origin in (tuple, list):
        inner = _nonfinite_value(typing.get_args(hint)[0], bad)
        return None if inner is None else [inner]
    if origin is dict:
        inner = _nonfinite_value(typing.get_args(hint)[1], bad)
        return None if inner is None else {"k": inner}
    return None


def _leaf_options(cls, path=()):
    """(path of sub-tables, field, hint) of every option of ``cls``, sub-tables (dataclass fields) opened."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if isinstance(hints[f.name], type) and dataclasses.is_dataclass(hints[f.name]):
            yield from _leaf_options(hints[f.name], (*path, f.name))
        else:
            yield path, f, hints[f.name]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_every_numeric_plugin_option_refuses_nan_and_infinity(bad):
    checked = nested = 0
    for info in get_registry().all():
        for path, f, hint in _leaf_options(info.cls.Config):
            value = _nonfinite_value(hint, bad)
            if value is None or f.metadata.get(ALLOW_NONFINITE):
                continue
            table = {f.name: value}
            for sub in reversed(path):
                table = {sub: table}
            where = ".".join((info.stage, *path))
            with pytest.raises(ConfigError, match=rf"^\[{re.escape(where)}\] {f.name}\S* is -?{bad}; NaN and "
                                                  r"infinity are not allowed here, set a finite number$"):
                build_options(info.cls.Config, table, info.stage, info.name)
            checked += 1
            nested += bool(path)
    assert checked >= 80  # every float, optional float and list-of-float option of the installed plugins
    assert nested >= 20  # the punch learner's sub-tables among them ([learn.env], [learn.env.ball], [learn.pgpe])


def test_a_field_that_says_so_may_be_nonfinite():
    @dataclass
    class Opts:
        limit: float = field(default=1.0, metadata={ALLOW_NONFINITE: True})
        gain: float = 1.0

    assert build_options(Opts, {"limit": float("inf")}, "learn", "x").limit == float("inf")
    with pytest.raises(ConfigError, match=r"^\[learn\] gain is nan; NaN and infinity are not allowed"):
        build_options(Opts, {"gain": float("nan")}, "learn", "x")
    with pytest.raises(ConfigError, match=r"^\[learn\] extra\.deep\[1\] is inf"):
        coerce({"deep": [1.0, float("inf")]}, dict[str, Any], "[learn] extra")


@pytest.mark.parametrize(("duration", "message"), [
    ("1e300", r"\[execute\] invalid options for plugin 'mujoco': duration = 1e\+300 s is outside \(0, 3600\] s"),
    ("inf", r"\[execute\] duration is inf; NaN and infinity are not allowed here"),
    ("nan", r"\[execute\] duration is nan; NaN and infinity are not allowed here"),
    ("-1", r"duration = -1.0 s is outside \(0, 3600\] s"),
])
def test_cli_refuses_an_unbounded_duration_at_parse_time(tmp_path, duration, message):
    out = tmp_path / "runs"
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "execute", "--on", "mujoco", "--set",
                           f"duration={duration}", "--out", str(out / "hold")], capture_output=True, text=True)
    lines = [line for line in proc.stderr.splitlines() if not line.startswith("synergy: warning: ")]
    assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert re.search(message, lines[0]), proc.stderr
    assert not out.exists()


@pytest.mark.parametrize("name", ["", "../../x", "/abs/x", "..", ".", "a/b", ".hidden", "a\\b"])
def test_run_name_must_stay_inside_the_output_folder(name):
    with pytest.raises(ConfigError, match=r"^\[run\] name .* is not a plain folder name: the run folder is "
                                          r"<output>/<name>"):
        parse({"run": {"name": name}})


def test_cli_run_name_escaping_the_output_writes_nothing(tmp_path):
    out = tmp_path / "deep" / "runs"
    for name in ("../../x", "", str(tmp_path / "abs")):
        cfg = tmp_path / "c.toml"
        cfg.write_text(f'[run]\nname = "{name}"\noutput = "{out}"\n[execute]\nplugin = "mujoco"\nduration = 0.1\n'
                       "plot = false\n")
        proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "run", str(cfg), "--force"],
                              capture_output=True, text=True)
        lines = [line for line in proc.stderr.splitlines() if not line.startswith("synergy: warning: ")]
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert "is not a plain folder name" in proc.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["c.toml"]
