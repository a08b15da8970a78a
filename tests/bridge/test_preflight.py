"""Preflight refuses unsafe trajectories before a single packet is sent; a dry run sends nothing."""

from __future__ import annotations

import time

import numpy as np
import pytest

from pipeline.bridge.preflight import actuated_torques
from pipeline.errors import InputError
from pipeline.robot import load_robot

from .conftest import execute, wave, with_joints


def _refused(emulator, traj, match, **cfg):
    emu = emulator()
    t = time.perf_counter()
    with pytest.raises(InputError, match=match) as info:
        execute(traj, emu, **cfg)
    print(f"\nrefused in {(time.perf_counter() - t) * 1000:.0f} ms: {info.value}")
    assert emu.stats.packets == 0  # nothing reached the robot, not even a HELLO
    return info.value


def test_joint_limit(emulator):
    traj = wave(seconds=0.5, amplitude=0.1)
    q = np.array(traj.joint_pos)
    q[7, 3] = 3.0
    err = _refused(emulator, with_joints(traj, q), r"trajectory frame 7: joint l_knee = 3.0000 rad is outside its "
                                                   r"limits \[-0.0175, 2.2689\]")
    assert err.evidence["limit"] == "position"


def test_velocity_limit(emulator):
    err = _refused(emulator, wave(seconds=0.4, amplitude=0.8), r"frame \d+: joint r_shoulder_roll moves at "
                                                               r"\d+\.\d+ rad/s .* over the velocity limit 5.000")
    assert err.evidence["joint"] == "r_shoulder_roll" and err.evidence["limit"] == "velocity"


def test_torque_limit(emulator):
    # the stand pose holds the upper body with about 1.3 N m at the waist; a 1 N m limit must refuse it
    err = _refused(emulator, wave(seconds=0.5, amplitude=0.1), r"joint waist_pitch needs 1\.\d+ N·m .* over "
                                                               r"the torque limit 1.000 N·m", effort_limit=1.0)
    assert err.evidence["limit"] == "torque" and err.evidence["frame"] >= 0



@pytest.mark.parametrize(("key", "value", "unit"), [("velocity_limit", 6.0, "rad/s"), ("effort_limit", 9.5, "N·m")])
def test_a_config_may_tighten_the_robots_limits_but_never_loosen_them(emulator, key, value, unit):
    """HOAP-2's robot.toml says 5 rad/s and 9 N·m: a config asking for more is refused before any packet."""
    from pipeline.errors import ConfigError

    emu = emulator()
    with pytest.raises(ConfigError, match=rf"{key} = {value:g} {unit} is above hoap2's own limit .* only tighten"):
        execute(wave(seconds=0.4, amplitude=0.1), emu, **{key: value})
    assert emu.stats.packets == 0

def test_torques_are_plausible_for_standing():
    robot = load_robot("hoap2")
    tau = actuated_torques(wave(seconds=0.5, amplitude=0.0), robot)
    # static: the weight (7.2 kg) goes through the legs; the swinging arm joints carry almost nothing
    assert np.all(np.abs(tau) < 2.0) and np.abs(tau).max() > 0.1
    assert np.allclose(tau[0], tau[-1], atol=1e-6)  # no motion, same torques


def test_zmp_leaving_the_support_polygon(emulator):
    robot = load_robot("hoap2")
    traj = wave(seconds=2.0, rate=50.0, amplitude=0.0)
    q = np.array(traj.joint_pos)
    q[:, robot.joint_names.index("waist_pitch")] = np.linspace(0, 1.5, len(q))  # bend far forward, fast
    q[:, robot.joint_names.index("l_shoulder_pitch")] = np.linspace(1.57, -1.5, len(q))
    q[:, robot.joint_names.index("r_shoulder_pitch")] = np.linspace(1.57, -1.5, len(q))
    err = _refused(emulator, with_joints(traj, q), r"trajectory frame \d+: in the preflight simulation .* "
                                                   r"support polygon|no sole touches")
    assert err.evidence["limit"] == "zmp" and 0 < err.evidence["frame"] < len(q)


def test_dry_run_is_the_default_and_sends_nothing(emulator):
    emu = emulator()
    rollout = execute(wave(seconds=1.0), None, port=emu.address[1])
    s = rollout.summary_stats
    assert s["dry_run"] and s["packets_sent"] == 0 and rollout.backend == "hardware-dry-run"
    assert s["preflight"]["min_support_margin_m"] > 0 and s["preflight"]["max_velocity_joint"] == "r_shoulder_roll"
    assert not rollout.fell and len(rollout.time) == 101
    time.sleep(0.02)
    assert emu.stats.packets == 0
