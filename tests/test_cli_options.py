"""``synergy plugins NAME``: every option of a plugin, from its Config dataclass (type, default, unit, doc)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from typing import Literal

from pipeline.cli import main
from pipeline.options import describe_options
from plugins.riley import RileyConfig


def test_plugins_riley_lists_every_option_with_type_default_and_unit(capsys):
    assert main(["plugins", "riley"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("retarget:riley ")
    header = next(i for i, line in enumerate(lines) if line.startswith("option "))
    assert lines[header].split()[:5] == ["option", "type", "default", "unit", "doc"]
    rows = {line.split()[0]: line.split() for line in lines[header + 1:-1]}
    names = [f.name for f in dataclasses.fields(RileyConfig)]
    assert list(rows) == names
    assert rows["marker_set"][1:4] == ["str", '"auto"', "-"]
    assert rows["velocity_limit"][1:4] == ["float", "0.0", "rad/s"]
    assert rows["lock_stance"][1:4] == ["bool", "true", "-"]
    assert rows["foot_weight"][1:3] == ["float", "20.0"]


def test_plugins_name_json_carries_the_same_options(capsys):
    assert main(["plugins", "riley", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is True and doc["plugin"]["stage"] == "retarget"
    options = {o["name"]: o for o in doc["plugin"]["options"]}
    assert list(options) == [f.name for f in dataclasses.fields(RileyConfig)]
    assert options["velocity_limit"] == {
        "name": "velocity_limit", "type": "float", "default": 0.0, "required": False, "unit": "rad/s",
        "allowed": None, "doc": options["velocity_limit"]["doc"]}
    assert options["velocity_limit"]["doc"].startswith("the robot's joint velocity limit; 0 takes it from robot.toml")
    assert options["weights"]["default"] == {} and options["weights"]["type"] == "table of float"
    # every number has a unit ("1" when dimensionless) and every option a one-line doc
    numeric = [o for o in options.values() if o["type"] in ("int", "float")]
    assert numeric and all(o["unit"] for o in numeric), [o["name"] for o in numeric if not o["unit"]]
    assert options["stance_height"]["unit"] == "m" and options["foot_weight"]["unit"] == "1"
    assert all(o["doc"] for o in options.values()), [o["name"] for o in options.values() if not o["doc"]]


def test_literal_options_list_their_allowed_values(capsys):
    assert main(["plugins", "mujoco", "--json"]) == 0
    mode = next(o for o in json.loads(capsys.readouterr().out)["plugin"]["options"] if o["name"] == "mode")
    assert mode["allowed"] == ["dynamic", "kinematic"] and mode["default"] == "dynamic"
    assert main(["plugins", "mujoco"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("mode "))
    assert 'Allowed: "dynamic", "kinematic".' in line


def test_a_name_in_two_stages_is_ambiguous_until_the_stage_is_given(capsys):
    assert main(["plugins", "punch"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "in stages learn, execute" in err and "learn:punch" in err
    assert main(["plugins", "learn:punch", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plugin"]["class"].endswith("PunchLearner")
    assert main(["plugins", "punch", "--stage", "execute", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plugin"]["class"].endswith("PunchExecutor")


def test_an_unknown_name_or_stage_is_one_line_with_a_hint(capsys):
    assert main(["plugins", "rilye"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no plugin is named 'rilye' (did you mean 'riley'?)" in err
    assert main(["plugins", "nope:riley"]) == 2
    assert "unknown stage 'nope'" in capsys.readouterr().err
    assert main(["plugins", "--stage", "retarget", "--json"]) == 2
    assert json.loads(capsys.readouterr().out)["ok"] is False


@dataclass(frozen=True)
class _Demo:
    speed: float = 1.5
    """[m/s] walking speed, written
    over two lines."""
    style: Literal["a", "b"] = "a"
    names: tuple[str, ...] = ("x",)
    count: int = field(default=3, metadata={"unit": "frames", "doc": "from metadata"})
    needed: str = field(default_factory=str)


@dataclass(frozen=True)
class _Derived(_Demo):
    extra: bool = False
    """Inherited fields keep their docs."""


def test_describe_options_reads_docstrings_units_literals_and_metadata():
    opts = {o.name: o for o in describe_options(_Derived)}
    assert list(opts) == ["speed", "style", "names", "count", "needed", "extra"]
    assert (opts["speed"].unit, opts["speed"].doc) == ("m/s", "walking speed, written over two lines.")
    assert opts["style"].allowed == ("a", "b") and opts["style"].doc == ""
    assert opts["names"].default == ["x"] and opts["names"].type == "list of str"
    assert (opts["count"].unit, opts["count"].doc) == ("frames", "from metadata")
    assert opts["needed"].default == "" and opts["extra"].doc == "Inherited fields keep their docs."
