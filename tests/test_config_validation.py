"""Every plugin Config checks its ranges when the run config is read: a bad value is one ConfigError at parse time
that names the table path and the key, before any stage runs (issue #21 problem 4)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from pipeline.config import parse_config
from pipeline.errors import ConfigError
from pipeline.plugins import get_registry


def parse(raw):
    return parse_config(raw, get_registry())


def punch(**table):
    return {"learn": {"plugin": "punch", **table}}


CASES = [
    # the punch learner's nested tables
    (punch(env={"ball": {"gap": -0.01}}), r"^\[learn\.env\.ball\] gap = -0\.01: must be > 0 m \(the ball must not "
                                          r"touch the fist at the start\)$"),
    (punch(env={"ball": {"gap": 0}}), r"^\[learn\.env\.ball\] gap = 0\.0: must be > 0 m"),
    (punch(episodes=3), r"^\[learn\] episodes = 3: pgpe runs episodes in ± pairs; set an even number >= 2$"),
    (punch(episodes=1), r"^\[learn\] episodes = 1: pgpe runs episodes in ± pairs"),
    (punch(episodes=0, algorithm="actor_critic"), r"^\[learn\] episodes = 0: must be >= 1$"),
    (punch(eval_every=-1), r"^\[learn\] eval_every = -1: must be >= 0"),
    (punch(pgpe={"sigma": -1}), r"^\[learn\.pgpe\] sigma = -1\.0: must be > 0 m/s"),
    (punch(pgpe={"sigmaa": 0.1}), r"^\[learn\.pgpe\] unknown key 'sigmaa' \(did you mean 'sigma'\?\); allowed keys: "
                                  r"rate, sigma, sigma_rate, sigma_update$"),
    (punch(actor_critic={"discount": 1.5}), r"^\[learn\.actor_critic\] discount = 1\.5: must be in \[0, 1\]$"),
    (punch(env={"duration": -4.2}), r"^\[learn\.env\] duration = -4\.2: must be > 0$"),
    (punch(env={"control_dt": 0.0007}), r"^\[learn\.env\] control_dt = 0\.0007: must be a whole multiple of "
                                        r"physics_dt = 0\.0005"),
    (punch(env={"zmp_loop": {"zmp_range": 0.0}}), r"^\[learn\.env\.zmp_loop\] zmp_range = 0\.0: must be > 0$"),
    (punch(env={"control": {"com_arm_cost": 0.0}}), r"^\[learn\.env\.control\] com_arm_cost = 0\.0: must be > 0"),
    (punch(env={"motion": {"frequency": 0.0}}), r"^\[learn\.env\.motion\] frequency = 0\.0: must be > 0 Hz$"),
    (punch(env={"ball": 0.02}), r"^\[learn\.env\] ball must be a table"),
    # a flat key of punch learner 0.2 names its new place
    (punch(pgpe_sigma=0.02), r"^\[learn\] pgpe_sigma moved to \[learn\.pgpe\] sigma; write it there"),
    (punch(ball_gap=0.02), r"^\[learn\] ball_gap moved to \[learn\.env\.ball\] gap"),
    (punch(zmp_pole_ratio=2.0), r"^\[learn\] zmp_pole_ratio moved to \[learn\.env\.zmp_loop\] pole_ratio"),
    ({"execute": {"plugin": "punch", "physics_dt": -0.001}}, r"^\[execute\] physics_dt = -0\.001: must be >= 0 s"),
    # mujoco
    ({"execute": {"plugin": "mujoco", "duration": -5}},
     r"^\[execute\] invalid options for plugin 'mujoco': duration = -5\.0 s is outside \(0, 3600\] s"),
    ({"execute": {"plugin": "mujoco", "record_rate": 0}}, r"^\[execute\] record_rate = 0\.0: must be > 0$"),
    ({"execute": {"plugin": "mujoco", "lead_in": -0.5}}, r"^\[execute\] lead_in = -0\.5: must be >= 0$"),
    ({"execute": {"plugin": "mujoco", "time_scale": 0}}, r"^\[execute\] time_scale = 0\.0: must be > 0$"),
    ({"execute": {"plugin": "mujoco", "fall_height_ratio": 1.5}},
     r"^\[execute\] fall_height_ratio = 1\.5: must be in \(0, 1\]$"),
    # squat
    ({"execute": {"plugin": "squat", "depth": 0.8}}, r"^\[execute\] depth = 0\.8: the squat needs 0 < depth < 0\.6"),
    ({"execute": {"plugin": "squat", "control_rate": 0}}, r"^\[execute\] control_rate = 0\.0: must be > 0$"),
    # riley
    ({"retarget": {"plugin": "riley", "iterations": 0}}, r"^\[retarget\] iterations = 0: must be >= 1$"),
    ({"retarget": {"plugin": "riley", "stance_height": -0.01}}, r"^\[retarget\] stance_height = -0\.01: must be > 0$"),
    ({"retarget": {"plugin": "riley", "time_scale": 0.01}}, r"^\[retarget\] time_scale = 0\.01: must be between "
                                                            r"0\.1 and 100"),
    # select
    ({"select": {"plugin": "manipulability", "frames": 0}}, r"^\[select\] frames = 0: must be >= 1$"),
    ({"select": {"plugin": "manipulability", "manipulability_fraction": 1.5}},
     r"^\[select\] manipulability_fraction = 1\.5: must be in \(0, 1\]$"),
    ({"select": {"plugin": "manipulability", "growth_tolerance": 1.0}},
     r"^\[select\] growth_tolerance = 1\.0 but it is a fraction of a direction's full manipulability; use 0 <= "
     r"growth_tolerance < 1"),
    # features
    ({"features": {"plugin": "pca", "max_components": -1}}, r"^\[features\] max_components = -1: must be >= 0$"),
    ({"features": {"plugin": "ica", "max_iter": 0}}, r"^\[features\] max_iter = 0: must be >= 1$"),
    ({"features": {"plugin": "nmf", "tol": -1e-4}}, r"^\[features\] tol = -0\.0001: must be >= 0$"),
    # cpg_biped (a separate distribution, installed beside the core)
    ({"learn": {"plugin": "cpg_biped", "trials": 0}}, r"^\[learn\] trials = 0: must be >= 1$"),
    ({"learn": {"plugin": "cpg_biped", "learn_dt": 0}}, r"^\[learn\] learn_dt = 0\.0: must be > 0$"),
    # hardware (its own range messages, kept)
    ({"execute": {"plugin": "hardware", "heartbeat_period": 0.5, "watchdog_timeout": 0.2}},
     r"^\[execute\] invalid options for plugin 'hardware': heartbeat_period = 0\.5 must be shorter than "
     r"watchdog_timeout"),
]


@pytest.mark.parametrize(("raw", "message"), CASES, ids=[m[3:40] for _, m in CASES])
def test_a_bad_value_fails_when_the_config_is_read_naming_the_key_path(raw, message):
    with pytest.raises(ConfigError, match=message) as info:
        parse(raw)
    assert "\n" not in str(info.value)


def test_the_good_values_next_to_them_parse():
    cfg = parse(punch(episodes=4, env={"ball": {"gap": 0.02}, "com_control": "zmp"}, pgpe={"sigma": 0.01}))
    options = cfg.stages["learn"].options
    assert options.env.ball.gap == 0.02 and options.env.com_control == "zmp" and options.pgpe.sigma == 0.01
    assert options.env.ball.mass == 0.1 and options.pgpe.rate == 0.1  # the rest keeps its defaults
    assert parse(punch(episodes=3, algorithm="actor_critic")).stages["learn"].options.episodes == 3


def test_the_cli_refuses_a_bad_nested_value_in_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "runs"
    for item, message in (("env.ball.gap=-1", "[learn.env.ball] gap = -1.0: must be > 0 m"),
                          ("pgpe_sigma=0.02", "[learn] pgpe_sigma moved to [learn.pgpe] sigma"),
                          ("episodes=5", "[learn] episodes = 5: pgpe runs episodes in ± pairs")):
        proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "learn", "--task", "punch", "--set", item,
                               "--out", str(out / "punch")], capture_output=True, text=True)
        lines = [line for line in proc.stderr.splitlines() if not line.startswith("synergy: warning: ")]
        assert proc.returncode == 2 and len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
        assert message in lines[0], proc.stderr
    assert not out.exists()
