"""The squat's ``xi_gain = "auto"``: robot.toml ``[tasks.squat] xi_gain`` where the robot states it, else 0.

HOAP-2 and kid state none (ξ = 0, the dissertation's headline: their squat figures are those of test_squat.py,
test_squat_groups.py and test_squat_kid.py, unchanged); G1 states 5 (its squat at the defaults:
test_squat_g1.py). A bad value, in robot.toml or as an option, is one line naming the file or the key.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from pipeline.config import parse_config
from pipeline.errors import ConfigError, RobotError
from pipeline.plugins import get_registry
from pipeline.robot import load_robot
from pipeline.robot.description import load_description
from pipeline.robot.model import Robot
from pipeline.stages import StageContext
from plugins.squat import SquatExecutor, SquatExecutorConfig
from plugins.squat._xi_gain import squat_xi_gain

from ..robot._edited import edited_robot_folder

SQUAT_TABLE = "[tasks.squat]\n"


def kid_stating(tmp_path: Path, line: str) -> Path:
    """A copy of models/kid whose robot.toml ``[tasks.squat]`` starts with ``line``."""
    return edited_robot_folder(tmp_path, "kid", SQUAT_TABLE, SQUAT_TABLE + line + "\n")


def test_auto_reads_the_bundled_robots_robot_toml() -> None:
    assert SquatExecutorConfig().xi_gain == "auto"
    assert squat_xi_gain(load_robot("g1"), "auto") == (5.0, "g1's robot.toml [tasks.squat] xi_gain")
    for name in ("hoap2", "kid"):
        assert squat_xi_gain(load_robot(name), "auto") == (
            0.0, f"the default: {name}'s robot.toml [tasks.squat] states no xi_gain")
    assert squat_xi_gain(load_robot("g1"), 0.0) == (0.0, "the option xi_gain")  # a number given is kept
    assert squat_xi_gain(load_robot("hoap2"), 5) == (5.0, "the option xi_gain")


def test_auto_reads_a_robot_toml_that_states_a_gain(tmp_path: Path) -> None:
    robot = Robot(load_description(kid_stating(tmp_path, "xi_gain = 2.5")))
    assert squat_xi_gain(robot, "auto") == (2.5, "kid's robot.toml [tasks.squat] xi_gain")
    assert squat_xi_gain(robot, 1.0)[0] == 1.0
    zero = Robot(load_description(kid_stating(tmp_path / "zero", "xi_gain = 0")))
    assert squat_xi_gain(zero, "auto") == (0.0, "kid's robot.toml [tasks.squat] xi_gain")


@pytest.mark.parametrize("bad", ['"fast"', "-1.0", "true", "nan", "[5]"])
def test_a_bad_robot_toml_gain_is_one_line_naming_the_file_and_the_key(tmp_path: Path, bad: str) -> None:
    folder = kid_stating(tmp_path, f"xi_gain = {bad}")
    robot = Robot(load_description(folder))
    with pytest.raises(RobotError) as info:
        squat_xi_gain(robot, "auto")
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{folder / 'robot.toml'}: [tasks.squat] xi_gain = ")
    assert "must be a number >= 0" in message and info.value.evidence["key"] == "tasks.squat.xi_gain"
    assert squat_xi_gain(robot, 0.0) == (0.0, "the option xi_gain")  # an option given does not read it
    # the executor refuses it before planning anything (the minimum-norm squat needs no feature space)
    with pytest.raises(RobotError, match=r"\[tasks.squat\] xi_gain = "):
        SquatExecutor(SquatExecutorConfig(mode="joint", plot=False)).execute(
            None, StageContext(robot_name=str(folder), show_progress=False))


@pytest.mark.parametrize(("value", "message"), [
    (-1.0, r'^\[execute\] xi_gain = -1\.0: must be a number >= 0 \(0: no null-space pull\) or "auto"'),
    ("fast", r"^\[execute\] xi_gain must be float \| 'auto', got str 'fast'$"),
    (True, r"^\[execute\] xi_gain must be float \| 'auto', got bool True$"),
])
def test_a_bad_option_is_one_config_error_naming_the_key(value: object, message: str) -> None:
    with pytest.raises(ConfigError, match=message) as info:
        parse_config({"execute": {"plugin": "squat", "mode": "joint", "xi_gain": value}}, get_registry())
    assert "\n" not in str(info.value)
    for good in (0, 5.0, "auto"):
        cfg = parse_config({"execute": {"plugin": "squat", "mode": "joint", "xi_gain": good}}, get_registry())
        assert cfg.stages["execute"].options.xi_gain == good


def test_the_cli_refuses_a_bad_gain_in_one_line_exit_2_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "runs" / "squat"
    bad_toml = kid_stating(tmp_path, 'xi_gain = "fast"')
    for args, message in ((["--set", "xi_gain=-1"], "[execute] xi_gain = -1.0: must be a number >= 0"),
                          (["--robot", str(bad_toml)], f"{bad_toml / 'robot.toml'}: [tasks.squat] xi_gain = 'fast'")):
        proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "execute", "--plugin", "squat", "--set",
                               "mode=joint", *args, "--out", str(out)], capture_output=True, text=True)
        lines = [line for line in proc.stderr.splitlines() if not line.startswith("synergy: warning: ")]
        assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert message in lines[0], proc.stderr
    assert not out.exists()
