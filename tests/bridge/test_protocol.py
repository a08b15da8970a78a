"""Wire-level checks: tampered, replayed and out-of-order packets are refused and counted."""

from __future__ import annotations

import argparse
import json
import os
import socket
import struct

import numpy as np
import pytest

from pipeline.bridge import protocol as P
from pipeline.bridge.bridge import Bridge, LinkConfig, LinkError
from pipeline.robot import load_robot

from .conftest import TOKEN, wait_for


def test_encode_verify_and_tamper():
    data = P.encode(b"k", P.Msg.CMD, P.CMD.pack(5) + P.vec([1.0, 2.0]), count=2, session=7, seq=3)
    p = P.peek(data)
    assert (p.type, p.count, p.session, p.seq) == (P.Msg.CMD, 2, 7, 3) and P.verify(b"k", data)
    assert not P.verify(b"other", data)
    flipped = bytearray(data)
    flipped[-20] ^= 1
    assert not P.verify(b"k", bytes(flipped))
    with pytest.raises(P.ProtocolError):
        P.peek(b"junk")


def test_replayed_out_of_order_and_forged_packets_are_rejected(emulator):
    emu = emulator()
    robot = load_robot("hoap2")
    n = robot.n
    q = robot.split_q(robot.pose_q("stand"))[2]
    with Bridge(robot.name, robot.joint_names, LinkConfig(port=emu.address[1], token=TOKEN)) as bridge:
        bridge.connect(100.0)

        def cmd(seq: int, key: bytes | None = None) -> bytes:
            return P.encode(key or bridge._key, P.Msg.CMD, P.CMD.pack(seq) + P.vec(q), count=n,
                            session=bridge.session, seq=seq)

        for seq in (1, 2, 3):
            bridge.sock.send(cmd(seq))
        bridge.sock.send(cmd(2))  # replayed
        bridge.sock.send(cmd(10))
        bridge.sock.send(cmd(7))  # older than 10, never seen: out of order
        bridge.sock.send(cmd(11, key=b"forged"))  # wrong key
        bridge.sock.send(b"SYNB garbage")
        bridge._seq = 100
        assert wait_for(lambda: emu.stats.packets >= 9)
    s = emu.stats
    assert (s.commands, s.replayed, s.out_of_order, s.bad_auth, s.malformed) == (4, 1, 1, 1, 1)


def test_cli_command_runs_a_bounded_emulator(capsys):
    from pipeline.bridge.cli import add_commands

    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["robot-emulator", "--robot", "hoap2", "--port", "0", "--token", TOKEN, "--rate", "500",
                              "--duration", "0.1", "--json"])
    assert args.func(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] and out["host"] == "127.0.0.1" and out["stats"]["packets"] == 0
    assert np.isfinite(out["port"])


def _v1_hello(token: bytes) -> bytes:
    """A HELLO as a version 1 bridge sends it (no cookie field)."""
    robot = load_robot("hoap2")
    payload = struct.pack("<16sd8s", os.urandom(16), 100.0, P.names_digest(robot.joint_names)) + robot.name.encode()
    return P.encode(token, P.Msg.HELLO, payload, count=robot.n, version=1)


def test_a_hello_of_another_protocol_version_gets_a_reject_it_can_read(emulator):
    emu = emulator()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as old_bridge:
        old_bridge.bind(("127.0.0.1", 0))
        old_bridge.settimeout(2.0)
        old_bridge.sendto(_v1_hello(b"not-the-token-but-long-enough"), emu.address)  # forged: no answer
        old_bridge.sendto(_v1_hello(TOKEN.encode()), emu.address)
        data = old_bridge.recv(P.MAX_PACKET)
    magic, version, type_ = P.HEADER.unpack_from(data)[:3]
    assert (magic, version, type_) == (P.MAGIC, 1, P.Msg.REJECT)  # framed so that a version 1 bridge parses it
    assert P.verify(TOKEN.encode(), data)  # and authenticated with the token, as version 1 checks REJECTs
    (reason,) = P.REJECT.unpack_from(data, P.HEADER.size)
    text = data[P.HEADER.size + P.REJECT.size:-P.TAG_LEN].decode()
    assert reason == P.Reason.VERSION
    assert text == ("this robot speaks bridge protocol version 2 and the bridge version 1; run the same synergy "
                    "version on both sides")
    assert emu.stats.malformed == 2 and emu.stats.rejected_hellos == 1 and emu.stats.sessions == 0


def test_a_robot_that_never_answers_is_named_with_the_protocol_version():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as silent:  # e.g. a driver of another version
        silent.bind(("127.0.0.1", 0))
        robot = load_robot("hoap2")
        link = LinkConfig(port=silent.getsockname()[1], token=TOKEN, connect_timeout=0.2)
        with Bridge(robot.name, robot.joint_names, link) as bridge, \
                pytest.raises(LinkError, match=r"no answer from a robot at 127\.0\.0\.1:\d+ within 0\.2 s; is the "
                              r"driver running \(synergy robot-emulator\), and does it speak bridge protocol "
                              r"version 2\?"):
            bridge.connect(100.0)
