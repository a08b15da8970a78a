"""riley's trunk-limit iterations (plugins/riley/trunk_limit.py, issue #19): a frame whose warm start has a trunk
joint at a position limit gets more Gauss–Newton steps, so the joint the damped steps' lag took to its limit leaves
it when its optimum does. Real HOAP-2 model, the repository's real squat clip played twice as fast."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.errors import ConfigError, SynergyError
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter, robot_option
from plugins.riley.reach import chains
from plugins.riley.trunk_limit import ITERATIONS, TrunkLimit

from ..conftest import clip
from ..robot._edited import edited_robot_folder
from .test_riley_retarget import ingest


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


def _trunk(robot) -> tuple[int, ...]:
    return chains(robot, ["pelvis", "chest"])["chest"].joints


def test_a_warm_start_with_a_trunk_joint_at_a_limit_gets_the_iterations(robot):
    trunk = _trunk(robot)
    assert trunk  # HOAP-2 bends its trunk
    limit = TrunkLimit(robot, trunk, 6)
    q = robot.pose_q("stand")
    assert limit.iterations_for(q, 2) == 2 and limit.frames == 0  # the stand pose: inside the range
    at_low, at_high = q.copy(), q.copy()
    at_low[7 + trunk[0]] = robot.lower[trunk[0]]
    at_high[7 + trunk[0]] = robot.upper[trunk[0]]
    assert limit.iterations_for(at_low, 2) == 6
    assert limit.iterations_for(at_high, 2) == 6
    assert limit.iterations_for(at_low, 8) == 8  # never fewer than the frame would get
    assert limit.report() == {"iterations": 6, "frames": 2}
    legs_only = q.copy()
    legs_only[7:] = robot.lower  # every joint at its lower limit but the trunk's ...
    legs_only[[7 + j for j in trunk]] = q[[7 + j for j in trunk]]
    assert limit.iterations_for(legs_only, 2) == 2  # ... is not the trunk at a limit
    assert TrunkLimit(robot, (), 6).iterations_for(at_low, 2) == 2  # a robot with no trunk joint


@pytest.mark.parametrize("bad", [-1, 2.5, True, "six"])
def test_a_bad_count_is_refused_with_its_name(bad):
    with pytest.raises(ConfigError, match="trunk_limit_iterations"):
        RileyConfig(trunk_limit_iterations=bad)


def test_auto_count_comes_from_robot_toml(robot, tmp_path):
    """"auto" (the default) reads robot.toml [retarget] trunk_limit_iterations; HOAP-2 and G1 leave it off (HOAP-2:
    its extra steps cost 29 % of the karate retarget's CPU; G1: its jump twist is found slower,
    docs/results/squat2x_waist_limit_3455309.md); a robot that states it gets it."""
    assert RileyConfig().trunk_limit_iterations == "auto"
    assert robot_option(robot, "trunk_limit_iterations", "auto") == 0
    assert robot_option(load_robot("g1"), "trunk_limit_iterations", "auto") == 0
    stated = f"[retarget]\ntrunk_limit_iterations = {ITERATIONS}\n# "
    folder = edited_robot_folder(tmp_path, "hoap2", "[retarget] ", stated)
    assert robot_option(load_robot(str(folder)), "trunk_limit_iterations", "auto") == ITERATIONS == 6
    window = _squat_2x()
    window = dataclasses.replace(window, markers=window.markers[:120], valid=window.valid[:120])
    report = _retarget(window, time_scale=1.2, trunk_limit_iterations=ITERATIONS).report  # the waist reaches its limit
    assert report["trunk_limit"]["iterations"] == 6 and report["trunk_limit"]["frames"] > 0


def _retarget(motion, **cfg):
    config = RileyConfig(plot=False, torque_relief="on", **cfg)
    return RileyRetargeter(config).retarget(motion, StageContext(robot_name="hoap2", show_progress=False))


def _squat_2x():
    motion = ingest(clip("addbiomech_subject4_squats1.trc"))
    n = len(motion.markers)
    t = np.arange(0.0, n - 1, 2.0).astype(int)  # every second sample: played twice as fast at the same rate
    return dataclasses.replace(motion, markers=motion.markers[t], valid=motion.valid[t] & motion.valid[t + 1])


def test_the_2x_squats_waist_leaves_its_limit_sooner(robot):
    motion = _squat_2x()
    trunk = list(_trunk(robot))
    at_limit, reports = [], []
    for count in (0, ITERATIONS):
        traj = _retarget(motion, time_scale=1.2, trunk_limit_iterations=count)
        joints = traj.joint_pos[:, trunk]
        at = (joints <= robot.lower[trunk] + 1e-6) | (joints >= robot.upper[trunk] - 1e-6)
        at_limit.append(at.any(axis=1))
        reports.append(traj.report)
    assert "trunk_limit" not in reports[0]
    assert reports[1]["trunk_limit"]["frames"] > 0
    before, after = at_limit
    assert before.sum() > 0.1 * len(before)  # the waist rests at its limit in the descents ...
    assert after.sum() < before.sum()  # ... in fewer frames with the iterations there
    assert not (after & ~before).any()  # the stretches at the limit only shrink: the joint leaves it sooner
    share = [r["joint_limit_human"][robot.joint_names[trunk[0]]] for r in reports]
    assert share[1]["at_limit"] < share[0]["at_limit"]


@pytest.mark.parametrize("bad", ["2.5", "-1"])
def test_a_bad_count_in_robot_toml_is_one_error_naming_the_file_and_key(tmp_path, bad):
    folder = edited_robot_folder(tmp_path, "hoap2", "[retarget] ", f"[retarget]\ntrunk_limit_iterations = {bad}\n# ")
    motion = ingest(clip("addbiomech_subject4_squats1.trc"))
    motion = dataclasses.replace(motion, markers=motion.markers[:5], valid=motion.valid[:5])
    with pytest.raises(SynergyError, match=r"robot\.toml.*trunk_limit_iterations") as err:
        RileyRetargeter(RileyConfig(plot=False)).retarget(
            motion, StageContext(robot_name=str(folder), show_progress=False))
    assert "\n" not in str(err.value)
