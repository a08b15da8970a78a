"""The hardware executor streams to the MuJoCo robot emulator over loopback and survives link faults."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bridge.bridge import Bridge, LinkConfig, LinkError
from pipeline.bridge.protocol import Status
from pipeline.errors import ConfigError
from pipeline.robot import load_robot
from pipeline.testing import check_artifact_roundtrip, check_plugin_class
from plugins.hardware_execute import HardwareExecutor

from .conftest import TOKEN, execute, wait_for, wave


def test_plugin_classes_conform():
    from plugins.rosbag_execute import RosbagExecutor

    check_plugin_class(HardwareExecutor)
    check_plugin_class(RosbagExecutor)


def test_streams_the_arm_wave_at_rate_and_tracks_it(emulator, tmp_path):
    emu = emulator()
    traj = wave(seconds=1.0, rate=100.0)
    rollout = execute(traj, emu)
    s = rollout.summary_stats
    print(f"\nrate {s['rate_achieved_hz']:.2f} Hz, jitter rms {s['jitter_rms_ms']:.3f} ms max {s['jitter_max_ms']:.3f} "
          f"ms, rtt mean {s['rtt_mean_ms']:.3f} ms, tracking rms {s['tracking_rms_rad']:.4f} rad, final error "
          f"{s['final_error_max_rad']:.4f} rad, preflight {s['preflight']['timings_s']}")
    assert s["stop_reason"] == "completed" and s["frames_sent"] == traj.n_frames == 101
    assert s["rate_achieved_hz"] == pytest.approx(100.0, rel=0.03)
    assert s["jitter_rms_ms"] < 3.0
    assert s["last_acknowledged_frame"] == 100 and s["ack_loss_fraction"] == 0.0
    assert s["tracking_rms_rad"] < 0.03 and s["final_error_max_rad"] < 0.05
    j = traj.joint_names.index("r_shoulder_roll")
    assert rollout.joint_pos[:, j].min() < -0.6  # the emulated arm really moved
    assert rollout.backend == "hardware" and emu.stats.commands == 101 and emu.stats.bad_auth == 0
    check_artifact_roundtrip(rollout, tmp_path / "rollout")


def test_resamples_to_a_configured_rate(emulator):
    emu = emulator()
    rollout = execute(wave(seconds=0.5, rate=50.0, amplitude=0.5), emu, rate=200.0)
    assert rollout.summary_stats["frames_sent"] == 101 and emu.stats.commands == 101
    assert rollout.summary_stats["rate_achieved_hz"] == pytest.approx(200.0, rel=0.05)


def test_emulator_stopping_mid_stream_trips_the_watchdog(emulator):
    emu = emulator(crash_after=40)
    with pytest.raises(LinkError, match=r"last acknowledged frame 39") as info:
        execute(wave(seconds=1.0), emu, watchdog_timeout=0.1)
    ev = info.value.evidence
    latency = ev["stop_latency_s"]
    print(f"\nwatchdog stop latency {latency * 1000:.1f} ms (bound 100 ms + one period)")
    assert ev["stop_reason"] == "watchdog" and ev["last_acked_frame"] == 39
    assert 0.1 <= latency < 0.1 + 0.1  # bound + one 10 ms period + scheduling slack
    assert ev["frames_sent"] < 40 + 0.15 * 100
    assert info.value.rollout.summary_stats["holds_sent"] == 3


def test_lossy_link_within_a_loose_ack_loss_bound_completes(emulator):
    emu = emulator(drop_rate=0.2, seed=3)
    s = execute(wave(seconds=1.0), emu, max_ack_loss=0.5, max_ack_lost_in_a_row=30).summary_stats
    print(f"\n20 % loss: {emu.stats.dropped} dropped, ack loss {s['ack_loss_fraction']:.2f}, "
          f"tracking rms {s['tracking_rms_rad']:.4f} rad")
    assert s["stop_reason"] == "completed" and 0.05 < s["ack_loss_fraction"] < 0.4
    assert emu.stats.dropped > 0 and s["tracking_rms_rad"] < 0.05


def test_delayed_link_completes_and_measures_latency(emulator):
    emu = emulator(delay=0.03, delay_jitter=0.01)
    s = execute(wave(seconds=0.5, amplitude=0.5), emu).summary_stats
    print(f"\n30-40 ms delay: rtt mean {s['rtt_mean_ms']:.1f} ms, max {s['rtt_max_ms']:.1f} ms")
    assert s["stop_reason"] == "completed" and 30.0 <= s["rtt_mean_ms"] < 60.0


def test_delay_beyond_the_watchdog_stops_streaming(emulator):
    emu = emulator(delay=0.3)
    with pytest.raises(LinkError, match="watchdog") as info:
        execute(wave(seconds=1.0), emu, watchdog_timeout=0.1)
    assert info.value.evidence["last_acked_frame"] == -1 and info.value.evidence["frames_sent"] <= 12


def test_wrong_token_is_refused(emulator):
    emu = emulator(token="the-robot's-own-token-0123")
    with pytest.raises(ConfigError, match="refused the handshake: authentication failed"):
        execute(wave(seconds=0.2, amplitude=0.1), emu)
    assert emu.stats.bad_auth >= 1 and emu.stats.sessions == 0 and emu.stats.commands == 0


def test_ctrl_c_commands_a_hold(emulator):
    emu = emulator()
    robot = load_robot("hoap2")
    traj = wave(seconds=1.0)

    def interrupt(k: int) -> None:
        if k == 20:
            raise KeyboardInterrupt

    with Bridge(robot.name, robot.joint_names, LinkConfig(port=emu.address[1], token=TOKEN)) as bridge:
        bridge.connect(traj.rate)
        with pytest.raises(KeyboardInterrupt):
            bridge.stream(np.asarray(traj.joint_pos), traj.rate, on_frame=interrupt)
    # the emulator handles the HOLD and then the BYE on its own thread: wait for both, not just the first
    assert wait_for(lambda: emu.stats.holds >= 1 and emu._session is None)  # BYE after the HOLD
    assert emu.stats.commands == 20


def test_armed_without_a_token_is_refused(emulator, monkeypatch):
    monkeypatch.delenv("SYNERGY_BRIDGE_TOKEN", raising=False)
    emu = emulator()
    with pytest.raises(ConfigError, match="needs a token"):
        execute(wave(seconds=0.2, amplitude=0.1), None, armed=True, port=emu.address[1])
    assert emu.stats.packets == 0


def test_token_from_the_environment(emulator, monkeypatch):
    monkeypatch.setenv("SYNERGY_BRIDGE_TOKEN", TOKEN)
    emu = emulator()
    rollout = execute(wave(seconds=0.2, amplitude=0.1), None, armed=True, port=emu.address[1])
    assert rollout.summary_stats["stop_reason"] == "completed" and emu.stats.commands == 21


def test_no_remote_hosts_unless_allowed():
    from pipeline.bridge.emulator import RobotEmulator

    with pytest.raises(ConfigError, match="not a loopback address"):
        execute(wave(seconds=0.2, amplitude=0.1), None, armed=True, host="192.0.2.1", token=TOKEN)
    with pytest.raises(ConfigError, match="not a loopback address"):
        RobotEmulator(load_robot("hoap2"), TOKEN, host="192.0.2.1")


def test_robot_side_watchdog_holds_when_the_bridge_goes_quiet(emulator):
    emu = emulator(hold_timeout=0.05)
    robot = load_robot("hoap2")
    with Bridge(robot.name, robot.joint_names, LinkConfig(port=emu.address[1], token=TOKEN)) as bridge:
        bridge.connect(100.0)
        assert wait_for(lambda: emu.stats.link_holds == 1, timeout=1.0)
        assert emu._session is not None and emu._session.status == Status.HOLDING
