"""On the wire: an ACK-loss bound stops the stream, and the robot refuses non-finite targets and says so."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.bridge import protocol as P
from pipeline.bridge.ack_loss import AckLossBound, AckLossMeter
from pipeline.bridge.bridge import Bridge, LinkConfig, LinkError
from pipeline.errors import InputError
from pipeline.robot import load_robot

from .conftest import TOKEN, execute, wait_for, wave


def test_heavy_packet_loss_stops_with_a_hold_and_the_figure(emulator):
    emu = emulator(drop_rate=0.4, seed=1)  # 40 % of the bridge's packets never reach the robot (a flood)
    traj = wave(seconds=3.0)
    with pytest.raises(LinkError, match=r"\(ack_loss\)") as info:
        execute(traj, emu)
    err = info.value
    msg = str(err)
    print(f"\n{msg}")
    assert err.exit_code == 1 and "\n" not in msg and "HOLD sent to the robot" in msg
    assert "had no acknowledgement within 0.200 s, over max_ack_lost_in_a_row = 10" in msg or \
        "of the last 50 frames" in msg
    assert err.evidence["stop_reason"] == "ack_loss" and err.evidence["frames_sent"] < traj.n_frames
    s = err.rollout.summary_stats
    assert s["stop_reason"] == "ack_loss" and s["holds_sent"] == 3 and s["ack_loss"]["frames_lost"] > 5
    # the robot stops tracking: the HOLD (or, had all three copies been dropped, its own watchdog)
    assert wait_for(lambda: emu._session is None or emu._session.status == P.Status.HOLDING)


def test_the_bound_is_configurable_and_checked_over_the_whole_stream(emulator):
    emu = emulator(drop_rate=0.3, seed=2)
    traj = wave(seconds=0.3, amplitude=0.0)  # 31 frames (fewer than one window) that leave the robot where it is
    with pytest.raises(LinkError, match=r"\d+ of 31 frames \(\d+\.\d %\) had no acknowledgement .* over "
                                        r"max_ack_loss = 1\.0 %"):
        execute(traj, emu, max_ack_loss=0.01, max_ack_lost_in_a_row=100)
    s = execute(traj, emu, max_ack_loss=1.0, max_ack_lost_in_a_row=100).summary_stats
    assert s["stop_reason"] == "completed" and s["ack_loss"]["frames_judged"] == 31


def test_ack_loss_meter_rules():
    bound = AckLossBound(max_fraction=0.2, window=10, max_run=3, late_after=0.1)
    meter = AckLossMeter(bound)
    for k in range(10):
        meter.sent(k, k * 0.01)
        if k not in (2, 5):
            meter.ack(k)
    assert meter.update(0.095) is None and meter.judged == 9  # frame 9 is the newest ACK: not judged yet
    assert meter.lost == 2 and meter.update(0.5, final=True) is None  # 2 of 10: at the bound, not over
    meter.sent(10, 0.10)
    meter.ack(10)
    meter.ack(2)  # a late ACK does not undo a lost frame
    assert meter.update(0.6, final=True) is None and meter.lost == 2
    runs = AckLossMeter(AckLossBound(max_fraction=1.0, window=10, max_run=3, late_after=0.1))
    for k in range(6):
        runs.sent(k, k * 0.01)
    runs.ack(0)
    runs.ack(5)  # the ACK of frame 5 judges frames 1-4 lost at once, before they are late
    assert runs.update(0.06) == ("4 frames in a row (frames 1-4) had no acknowledgement within 0.100 s, over "
                                 "max_ack_lost_in_a_row = 3")
    windowed = AckLossMeter(AckLossBound(max_fraction=0.2, window=10, max_run=99))
    for k in range(10):
        windowed.sent(k, 0.0)
        if k % 3:
            windowed.ack(k)
    assert windowed.update(1.0) == ("4 of the last 10 frames (40.0 %, frames 0-9) had no acknowledgement within "
                                    "0.200 s, over max_ack_loss = 20.0 %")


def _connected(emu: object) -> tuple[Bridge, np.ndarray]:
    robot = load_robot("hoap2")
    bridge = Bridge(robot.name, robot.joint_names, LinkConfig(port=emu.address[1], token=TOKEN))  # type: ignore[attr-defined]
    return bridge, bridge.connect(100.0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_robot_refuses_a_non_finite_target_and_holds(emulator, bad):
    emu = emulator()
    robot = load_robot("hoap2")
    j = robot.joint_names.index("r_shoulder_roll")
    bridge, q0 = _connected(emu)
    with bridge:
        q = np.array(q0)
        q[j] = bad  # an authenticated CMD: only a compromised or buggy bridge sends this
        bridge._send(P.Msg.CMD, P.CMD.pack(0) + P.vec(q), count=robot.n)
        assert wait_for(lambda: emu.stats.nonfinite_targets == 1)
        assert np.all(np.isfinite(emu.targets)) and emu._session is not None
        assert emu._session.status == P.Status.HOLDING
        # the bridge hears why: the robot's REJECT stops the next stream before it moves anything
        res = bridge.stream(np.tile(q0, (20, 1)), 100.0)
    assert res.stop_reason == "robot_rejected" and res.frames_sent <= 2
    assert res.stop_detail == (f"CMD frame 0: target of joint r_shoulder_roll is {bad}; refused, the robot holds "
                               "its position until a new session")
    assert np.abs(emu.sim.joint_pos() - q0).max() < 0.05  # nothing snapped (the arm did not go to 0 or a limit)


def test_bridge_never_sends_a_non_finite_target(emulator):
    emu = emulator()
    bridge, q0 = _connected(emu)
    q = np.tile(q0, (5, 1))
    q[3, 7] = np.nan
    with bridge, pytest.raises(InputError, match=r"target frame 3: joint \w+ is nan"):
        bridge.stream(q, 100.0)
    assert emu.stats.commands == 0


def test_preflight_refuses_nan_as_outside_the_joint_limits():
    from pipeline.robot.limits import check_joint_limits

    robot = load_robot("hoap2")
    q = np.zeros((3, robot.n))
    q[1, 4] = np.nan
    with pytest.raises(InputError, match=r"trajectory frame 1: joint \w+ = nan rad is outside its limits"):
        check_joint_limits(q, robot)


def test_synergy_run_exits_1_with_the_ack_loss_figure(emulator, tmp_path, capsys, monkeypatch):
    from pipeline.cli import main
    from pipeline.store import Provenance, save_artifact

    emu = emulator(drop_rate=0.4, seed=1)
    monkeypatch.setenv("SYNERGY_BRIDGE_TOKEN", TOKEN)
    save_artifact(wave(seconds=3.0), tmp_path / "traj", Provenance("retarget", "test", "0"))
    cfg = tmp_path / "run.toml"
    cfg.write_text(f'[run]\nname = "lossy"\noutput = "{tmp_path / "runs"}"\n[execute]\nplugin = "hardware"\n'
                   f'input = "{tmp_path / "traj"}"\narmed = true\nport = {emu.address[1]}\n')
    assert main(["run", str(cfg)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "completed" not in err
    assert err.startswith("synergy: error: ") and "(ack_loss)" in err and "had no acknowledgement" in err
    assert not list((tmp_path / "runs" / "lossy").glob("*_execute/meta.json"))  # no stage result claims success
