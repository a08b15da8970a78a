"""Fuzzing the packet parsers: any bytes, authenticated or not, give only the project's own errors (or none),
and never a joint target that is non-finite or outside the limits."""

from __future__ import annotations

import os
import socket
import struct
import time
from collections.abc import Iterator

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pipeline.bridge import protocol as P
from pipeline.bridge.ack_loss import AckLossMeter
from pipeline.bridge.bridge import Bridge, LinkConfig, StreamResult
from pipeline.bridge.emulator import RobotEmulator
from pipeline.bridge.watchdog import Watchdog
from pipeline.errors import SynergyError
from pipeline.robot import load_robot

from .conftest import TOKEN

ROBOT = load_robot("hoap2")
FUZZ = settings(max_examples=300, deadline=None, derandomize=True,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
headers = st.tuples(st.sampled_from([*P.Msg, 0, 9, 255]), st.integers(0, 0xFFFF), st.integers(0, 0xFFFFFFFF),
                    st.integers(0, 0xFFFFFFFF))


@pytest.fixture
def peer() -> Iterator[tuple[str, int]]:
    """A socket of ours that soaks up the emulator's replies (so fuzz replies go nowhere else)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        yield sock.getsockname()


@pytest.fixture
def robot() -> Iterator[RobotEmulator]:
    """An emulator (not serving: the test feeds its packet handler directly) with one open session."""
    emu = RobotEmulator(ROBOT, TOKEN)
    nonce, addr = os.urandom(16), ("127.0.0.1", 9)
    # what the robot's CHALLENGE to this HELLO would carry
    cookie = P.cookie(emu._run_secret, nonce, addr, P.cookie_epoch(time.monotonic()))
    hello = P.encode(TOKEN.encode(), P.Msg.HELLO, P.hello_payload(nonce, 100.0, ROBOT.joint_names, ROBOT.name, cookie),
                     count=ROBOT.n)
    emu._handle(hello, addr)
    assert emu._session is not None
    yield emu
    emu.stop()


def _packet(key: bytes | None, header: tuple[int, int, int, int], payload: bytes) -> bytes:
    type_, count, session, seq = header
    body = P.HEADER.pack(P.MAGIC, P.VERSION, type_, count, session, seq, 0) + payload
    return body + (P.tag(key, body) if key is not None else bytes(P.TAG_LEN))


def _robot_is_safe(emu: RobotEmulator) -> None:
    assert np.all(np.isfinite(emu.targets))
    assert np.all(emu.targets >= ROBOT.lower - 1e-9) and np.all(emu.targets <= ROBOT.upper + 1e-9)


@FUZZ
@given(data=st.binary(max_size=600))
def test_parsers_raise_only_protocol_errors(data):
    try:
        p = P.peek(data)
        P.parse_ack(p)
    except P.ProtocolError as exc:
        assert isinstance(exc, SynergyError)


@FUZZ
@given(data=st.binary(max_size=600))
def test_emulator_survives_arbitrary_bytes(robot, peer, data):
    robot._handle(data, peer)
    _robot_is_safe(robot)


@FUZZ
@given(header=headers, payload=st.binary(max_size=400), targets=st.lists(floats, min_size=0, max_size=30),
       with_session=st.booleans())
def test_emulator_survives_authenticated_packets(robot, peer, header, payload, targets, with_session):
    s = robot._session
    if s is None:
        return  # an earlier example ended the session (BYE): nothing authenticated is left to send
    type_, count, _, seq = header
    if with_session:  # well-formed session packets with any type, count, seq, targets
        body = struct.pack("<I", 0) + P.vec(targets) if type_ == P.Msg.CMD else payload
        data = _packet(s.key, (type_, count if type_ != P.Msg.CMD else len(targets), s.id, seq), body)
    else:  # HELLOs (tagged with the token) of any shape
        data = _packet(TOKEN.encode(), (P.Msg.HELLO, count, 0, seq), payload)
    robot._handle(data, peer)
    _robot_is_safe(robot)


acks = st.builds(lambda acked, frame, status, t, q: P.ACK.pack(acked, frame, status, 0, t) + P.vec(q),
                 st.integers(0, 0xFFFFFFFF), st.integers(0, 0xFFFFFFFF), st.integers(0, 0xFFFF), floats,
                 st.lists(floats, min_size=2 * ROBOT.n, max_size=2 * ROBOT.n))


@FUZZ
@given(header=headers, payload=st.one_of(st.binary(max_size=400), acks), tagged=st.booleans())
def test_bridge_survives_any_reply(header, payload, tagged):
    bridge = Bridge(ROBOT.name, ROBOT.joint_names, LinkConfig(port=9, token=TOKEN))
    try:
        if len(payload) == P.ACK.size + 16 * ROBOT.n:  # a well-formed ACK body: make the header fit it
            header = (P.Msg.ACK, ROBOT.n, header[2], header[3] or 1)
        bridge.session, bridge._key = header[2], b"k" * 32
        res = StreamResult(rate=100.0, frames_total=10)
        meter = AckLossMeter(LinkConfig().ack_loss_bound())
        meter.sent(0, 0.0)
        bridge._on_packet(res, Watchdog(1.0), meter, _packet(bridge._key if tagged else None, header, payload), 0.0)
        assert res.bad_packets + res.acks_total + (res.robot_message is not None) == 1
    finally:
        bridge.sock.close()
