"""Handshake under attack: a replayed HELLO starts nothing and blocks nobody; weak tokens are refused."""

from __future__ import annotations

import socket
import threading
import time

import numpy as np
import pytest

from pipeline.bridge import protocol as P
from pipeline.bridge.bridge import Bridge, LinkConfig, LinkError
from pipeline.bridge.emulator import RobotEmulator
from pipeline.errors import ConfigError
from pipeline.robot import load_robot

from .conftest import TOKEN, wait_for, wave

ROBOT = load_robot("hoap2")


def _bridge(port: int, **link: object) -> Bridge:
    return Bridge(ROBOT.name, ROBOT.joint_names, LinkConfig(port=port, token=TOKEN, **link))  # type: ignore[arg-type]


def _replay(data: bytes, address: tuple[str, int]) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as attacker:
        attacker.sendto(data, address)


def test_a_replayed_hello_is_refused_and_does_not_block_the_real_bridge(emulator, relay):
    emu = emulator()
    sniffer = relay(emu.address)
    traj = wave(seconds=0.2, amplitude=0.1)
    with _bridge(sniffer.port) as first:  # a session the attacker records
        first.connect(traj.rate)
        assert first.stream(np.asarray(traj.joint_pos), traj.rate).stop_reason == "completed"
    assert wait_for(lambda: emu._session is None)  # BYE
    first_hello, hello = sniffer.hellos()[0], sniffer.hellos()[-1]  # without, then with the robot's cookie
    assert _cookie_of(first_hello) == P.NO_COOKIE and _cookie_of(hello) != P.NO_COOKIE
    sniffer.inject(hello)  # from the bridge's own address: the cookie verifies, the nonce is known
    assert wait_for(lambda: emu.stats.replayed_hellos == 1)
    _replay(hello, emu.address)  # from another address: the cookie does not verify
    assert wait_for(lambda: emu.stats.stale_cookies == 1)
    assert emu.stats.sessions == 1 and emu._session is None  # the replays started nothing
    with _bridge(emu.address[1], connect_timeout=0.5) as real:
        real.connect(traj.rate)
        assert real.stream(np.asarray(traj.joint_pos), traj.rate).stop_reason == "completed"
    assert emu.stats.sessions == 2 and emu.stats.rejected_hellos == 0


def _cookie_of(hello: bytes) -> bytes:
    return P.HELLO.unpack_from(P.peek(hello).payload)[3]


def test_an_intercepted_hello_replayed_later_does_not_make_the_robot_busy(emulator, relay):
    emu = emulator()
    thief = relay(emu.address, drop=lambda data: data[5] == P.Msg.HELLO and _cookie_of(data) != P.NO_COOKIE)
    with _bridge(thief.port, connect_timeout=0.15) as victim, pytest.raises(LinkError, match="no answer"):
        victim.connect(100.0)  # the robot's CHALLENGE gets through, the HELLO answering it never arrives
    assert wait_for(lambda: emu.stats.challenges >= 1) and emu.stats.sessions == 0
    assert _cookie_of(thief.hellos()[-1]) != P.NO_COOKIE
    thief.inject(thief.hellos()[-1])  # from the victim's address, with a valid cookie: a session nobody can use
    assert wait_for(lambda: emu.stats.sessions == 1)
    challenged = emu.stats.challenges
    _replay(thief.hellos()[0], emu.address)  # the first HELLO (no cookie) only draws a CHALLENGE
    assert wait_for(lambda: emu.stats.challenges == challenged + 1)
    assert emu.stats.sessions == 1
    with _bridge(emu.address[1], connect_timeout=0.5) as real:
        real.connect(100.0)  # the unconfirmed session is not "busy": the real bridge takes over at once
        real._send(P.Msg.HEARTBEAT)
        assert wait_for(lambda: emu.stats.heartbeats == 1)
    assert emu.stats.sessions == 2 and emu.stats.rejected_hellos == 0


def test_packets_recorded_before_a_robot_restart_are_refused_after_it(emulator, relay):
    first = emulator()
    port = first.address[1]
    sniffer = relay(first.address)
    traj = wave(seconds=0.2, amplitude=0.3)
    with _bridge(sniffer.port) as bridge:  # a session the attacker records, HELLOs and commands
        bridge.connect(traj.rate)
        assert bridge.stream(np.asarray(traj.joint_pos), traj.rate).stop_reason == "completed"
    assert wait_for(lambda: first._session is None)
    first.stop()
    robot = emulator(port=port)  # the robot restarts on the same port: its memory of used nonces is gone
    before = robot.targets.copy()
    recorded = list(sniffer.captured)
    commands = [d for d in recorded if d[5] == P.Msg.CMD]
    hellos = sniffer.hellos()
    with_cookie = sum(_cookie_of(h) != P.NO_COOKIE for h in hellos)
    assert len(hellos) >= 2 and with_cookie >= 1 and len(commands) == len(traj.joint_pos)
    for data in recorded:  # replayed in order, from the very address the bridge used
        sniffer.inject(data)
    assert wait_for(lambda: robot.stats.packets == len(recorded), timeout=5.0)
    s = robot.stats
    print(f"\nreplayed after restart: {len(recorded)} packets, {s.challenges} challenged, {s.stale_cookies} stale "
          f"cookie, {s.bad_auth} failed authentication, {s.sessions} sessions, {s.commands} commands")
    assert s.sessions == 0 and robot._session is None  # the HELLO with the old run's cookie opened nothing
    assert s.stale_cookies == with_cookie and s.challenges == len(hellos)
    assert s.commands == 0 and s.accepted == 0 and s.bad_auth == len(recorded) - len(hellos)
    np.testing.assert_array_equal(robot.targets, before)  # not one recorded command moved a joint
    with _bridge(port) as fresh:  # a fresh session of the real bridge works
        fresh.connect(traj.rate)
        result = fresh.stream(np.asarray(traj.joint_pos), traj.rate)
    assert result.stop_reason == "completed" and robot.stats.sessions == 1
    assert robot.stats.commands == len(traj.joint_pos)


def test_bridge_retries_busy_until_connect_timeout(emulator):
    emu = emulator()  # hold_timeout 0.25 s: a session silent for longer no longer makes the robot busy
    with _bridge(emu.address[1]) as other:
        other.connect(100.0)
        alive = threading.Event()
        alive.set()

        def heartbeat() -> None:  # a live session...
            while alive.is_set():
                other._send(P.Msg.HEARTBEAT)
                time.sleep(0.02)

        beat = threading.Thread(target=heartbeat, daemon=True)
        beat.start()
        assert wait_for(lambda: emu.stats.heartbeats >= 1)
        with _bridge(emu.address[1], connect_timeout=0.3) as impatient, \
                pytest.raises(LinkError, match=r"stayed busy .* for connect_timeout = 0.3 s \(\d+ busy answers\)"):
            impatient.connect(100.0)
        alive.clear()  # ...that goes quiet: the retried HELLO gets through once it is stale
        beat.join()
        t = time.perf_counter()
        with _bridge(emu.address[1], connect_timeout=2.0) as patient:
            patient.connect(100.0)
        waited = time.perf_counter() - t
    print(f"\nbusy for {waited * 1000:.0f} ms, then connected; busy answers {emu.stats.rejected_hellos}")
    assert emu.stats.rejected_hellos >= 3 and emu.stats.sessions == 2


@pytest.mark.parametrize("token", ["abcd", "0123456789abcdefghij", "abababababababababababababab"])
def test_weak_tokens_are_refused_on_both_sides(token):
    for make in (lambda: Bridge(ROBOT.name, ROBOT.joint_names, LinkConfig(token=token)),
                 lambda: RobotEmulator(ROBOT, token)):
        with pytest.raises(ConfigError, match=r"the bridge token is too weak \(\d+ characters, \d+ distinct\)") as e:
            make()
        assert token not in str(e.value) and "\n" not in str(e.value)


def test_a_token_of_the_documented_length_is_accepted():
    import secrets

    assert len(secrets.token_urlsafe(16)) == P.MIN_TOKEN_LEN  # the rule's length: 16 random bytes, base64
    token = "x7Rk2pQ9vLm4Tn8Ws3Yh6B"
    assert len(token) == P.MIN_TOKEN_LEN
    RobotEmulator(ROBOT, token).stop()


def test_a_captured_hello_expires_with_its_cookie_period() -> None:
    """A HELLO with a valid cookie opens nothing once its cookie's period and the next have passed."""
    from pipeline.bridge.emulator import EmulatorConfig

    lifetime = 1000.0  # long, so that no period boundary falls between the test's clock read and the robot's
    emu = RobotEmulator(ROBOT, TOKEN, config=EmulatorConfig(cookie_lifetime=lifetime))
    try:
        addr = ("127.0.0.1", 9)

        def hello(nonce: bytes, epoch: int) -> bytes:
            cookie = P.cookie(emu._run_secret, nonce, addr, epoch)
            return P.encode(TOKEN.encode(), P.Msg.HELLO,
                            P.hello_payload(nonce, 100.0, ROBOT.joint_names, ROBOT.name, cookie), count=ROBOT.n)

        now = P.cookie_epoch(time.monotonic(), lifetime)
        emu._handle(hello(b"a" * 16, now - 2), addr)  # a cookie two periods old: challenged, no session
        assert emu._session is None and emu.stats.stale_cookies == 1 and emu.stats.challenges == 1
        emu._handle(hello(b"b" * 16, P.cookie_epoch(time.monotonic(), lifetime) - 1), addr)  # the previous period's
        assert emu._session is not None and emu.stats.sessions == 1
        for bad in (0.0, float("nan")):
            with pytest.raises(ConfigError, match="cookie_lifetime"):
                RobotEmulator(ROBOT, TOKEN, config=EmulatorConfig(cookie_lifetime=bad))
    finally:
        emu.stop()
