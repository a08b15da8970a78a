"""The Synergy bridge wire protocol (UDP, little-endian, HMAC-SHA256): packets, keys, loopback checks.

Every packet is ``header | payload | tag``. The 24-byte header is
``magic "SYNB", version u8, type u8, count u16, session u32, seq u32, stamp_ns u64``; ``count`` is the
number of joints for HELLO/WELCOME/CMD/ACK, else 0. The tag is the first 16 bytes of
HMAC-SHA256(key, header | payload): the shared token for HELLO, CHALLENGE and WELCOME, the session key for the
rest. The token itself never travels. A HELLO starts a session only when it carries the cookie of a CHALLENGE
from the robot's current run (version 2), so a HELLO recorded before a robot restart starts nothing after it.
See docs/bridge-protocol.md.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

from pipeline.errors import ConfigError, SynergyError

MAGIC = b"SYNB"
VERSION = 2
"""2: the HELLO carries the robot's cookie (CHALLENGE); version 1 HELLOs had none."""
HEADER = struct.Struct("<4sBBHIIQ")
TAG_LEN = 16
NONCE_LEN = 16
COOKIE_LEN = 16
NO_COOKIE = bytes(COOKIE_LEN)
"""The cookie of a first HELLO, before the robot sent a CHALLENGE."""
COOKIE_LIFETIME = 10.0
"""[s] a cookie is issued for the current period of this length and accepted in it and the next one (10-20 s)."""
MAX_PACKET = 4096
NO_FRAME = 0xFFFFFFFF
Vec = NDArray[np.float64]


class Msg(IntEnum):
    HELLO = 1
    WELCOME = 2
    REJECT = 3
    CMD = 4
    ACK = 5
    HEARTBEAT = 6
    HOLD = 7
    BYE = 8
    CHALLENGE = 9


class Status(IntEnum):
    """Robot state carried in every ACK."""

    TRACKING = 0
    HOLDING = 1  # a HOLD arrived, or the robot's own link watchdog fired


class Reason(IntEnum):
    """Why a robot refused a HELLO (REJECT payload)."""

    AUTH = 1
    JOINTS = 2
    BUSY = 3
    VERSION = 4
    TARGETS = 5  # in a session: a CMD carried a non-finite target; the robot holds


class ProtocolError(SynergyError):
    """A packet that is malformed or fails authentication (counted and dropped, never raised to users)."""


MIN_TOKEN_LEN = 22
"""Characters: ``secrets.token_urlsafe(16)`` (128 random bits) is 22 characters long."""
MIN_TOKEN_DISTINCT = 10
"""Distinct characters: refuses long but trivial tokens such as ``aaaa…`` or ``1212…``."""


@dataclass(frozen=True)
class Packet:
    type: Msg
    count: int
    session: int
    seq: int
    stamp_ns: int
    payload: bytes


def tag(key: bytes, body: bytes) -> bytes:
    return hmac.new(key, body, hashlib.sha256).digest()[:TAG_LEN]


def session_key(token: bytes, client_nonce: bytes, server_nonce: bytes, session: int) -> bytes:
    """Per-session HMAC key: HMAC-SHA256(token, label | client nonce | server nonce | session id)."""
    return hmac.new(token, b"synergy-bridge-session" + client_nonce + server_nonce + struct.pack("<I", session),
                    hashlib.sha256).digest()


def encode(key: bytes | None, type_: Msg, payload: bytes = b"", *, count: int = 0, session: int = 0,
           seq: int = 0, stamp_ns: int = 0, version: int = VERSION) -> bytes:
    """A packet; ``key=None`` gives an all-zero tag (only for REJECTs of unauthenticated HELLOs). ``version`` other
    than :data:`VERSION` only frames the REJECT that tells a peer of another version so."""
    body = HEADER.pack(MAGIC, version, int(type_), count, session, seq, stamp_ns) + payload
    return body + (tag(key, body) if key is not None else bytes(TAG_LEN))


def peek(data: bytes) -> Packet:
    """Parse without checking the tag (to pick the key); raises ProtocolError on a malformed packet."""
    if len(data) < HEADER.size + TAG_LEN:
        raise ProtocolError("short packet")
    magic, version, type_, count, session, seq, stamp = HEADER.unpack_from(data)
    if magic != MAGIC or version != VERSION:
        raise ProtocolError("bad magic or version")
    try:
        msg = Msg(type_)
    except ValueError as exc:
        raise ProtocolError(f"unknown type {type_}") from exc
    return Packet(msg, count, session, seq, stamp, data[HEADER.size:-TAG_LEN])


def other_version_hello(data: bytes) -> int | None:
    """The version of a HELLO framed for another protocol version (a bridge older or newer than this side); None
    for anything else. Its tag is not checked here."""
    if len(data) < HEADER.size + TAG_LEN:
        return None
    magic, version, type_ = data[:4], data[4], data[5]
    return version if magic == MAGIC and version != VERSION and type_ == Msg.HELLO else None


def verify(key: bytes, data: bytes) -> bool:
    return hmac.compare_digest(tag(key, data[:-TAG_LEN]), data[-TAG_LEN:])


def check_token(token: str, who: str) -> None:
    """Refuse a token an offline guess could find from one captured HELLO (docs/bridge-protocol.md, Tokens).

    The HELLO's tag is HMAC-SHA256(token, packet): whoever records one HELLO can test guesses at GPU speed
    without talking to the robot, so the token must be random and long. The message never shows the token.
    """
    if len(token) < MIN_TOKEN_LEN or len(set(token)) < MIN_TOKEN_DISTINCT:
        raise ConfigError(
            f"{who}: the bridge token is too weak ({len(token)} characters, {len(set(token))} distinct); one "
            f"captured HELLO lets anyone guess it offline, so use a random token of at least {MIN_TOKEN_LEN} "
            f"characters with {MIN_TOKEN_DISTINCT} or more distinct ones, e.g. the output of "
            "`python -c 'import secrets; print(secrets.token_urlsafe(24))'`", rule="token", length=len(token))


def cookie(secret: bytes, client_nonce: bytes, peer: tuple[str, int], epoch: int = 0) -> bytes:
    """The robot's answer to a HELLO: HMAC-SHA256(run secret, label | client nonce | peer address | epoch)[:16].

    ``secret`` is drawn at random when the robot starts and lives only in its memory, so a cookie is valid for
    one client nonce, from one address, in one run of the robot: a restart invalidates every earlier HELLO.
    ``epoch`` is the robot's clock in periods of its cookie lifetime (:func:`cookie_epoch`); the robot accepts
    the current and the previous period's cookie only, so a captured HELLO also expires within a run.
    It is computed, not stored (a flood of HELLOs costs the robot no memory).
    """
    host, port = peer
    body = (b"synergy-bridge-cookie" + client_nonce + socket.inet_aton(host) + struct.pack("<H", port) +
            struct.pack("<q", epoch))
    return hmac.new(secret, body, hashlib.sha256).digest()[:COOKIE_LEN]


def cookie_epoch(now: float, lifetime: float = COOKIE_LIFETIME) -> int:
    """The cookie period that the monotonic time ``now`` [s] falls in."""
    return int(now // lifetime)


def hello_payload(client_nonce: bytes, rate: float, names: Sequence[str], robot_name: str,
                  cookie_: bytes = NO_COOKIE) -> bytes:
    return HELLO.pack(client_nonce, rate, names_digest(names), cookie_) + robot_name.encode()


def names_digest(names: Sequence[str]) -> bytes:
    return hashlib.sha256("\n".join(names).encode()).digest()[:8]


def vec(values: Vec | Sequence[float]) -> bytes:
    return np.asarray(values, dtype="<f8").tobytes()


def unvec(data: bytes, n: int, offset: int = 0) -> Vec:
    """``n`` float64 from ``data`` at ``offset`` (may be non-finite: callers that move joints check)."""
    if len(data) < offset + 8 * n:
        raise ProtocolError("payload too short for its joint count")
    return np.frombuffer(data, dtype="<f8", count=n, offset=offset).astype(float)


# -- payloads --------------------------------------------------------------------------------------------
HELLO = struct.Struct("<16sd8s16s")  # client nonce, rate [Hz], joint-names digest, cookie; then robot name
CHALLENGE = struct.Struct("<16s16s")  # client nonce echoed, cookie
WELCOME = struct.Struct("<16s16s")  # client nonce echoed, server nonce; then measured q (count f64)
REJECT = struct.Struct("<H")  # reason; then text (utf-8)
CMD = struct.Struct("<I")  # frame index; then targets (count f64)
ACK = struct.Struct("<IIHHd")  # acked seq, frame (NO_FRAME for HEARTBEAT/HOLD), status, 0, robot time [s]


@dataclass(frozen=True)
class Ack:
    acked_seq: int
    frame: int
    status: Status
    robot_time: float
    q: Vec
    dq: Vec


def ack_payload(acked_seq: int, frame: int, status: Status, robot_time: float, q: Vec, dq: Vec) -> bytes:
    return ACK.pack(acked_seq, frame, int(status), 0, robot_time) + vec(q) + vec(dq)


def parse_ack(p: Packet) -> Ack:
    if len(p.payload) != ACK.size + 16 * p.count:
        raise ProtocolError("ACK of the wrong size")
    acked, frame, status, _, t = ACK.unpack_from(p.payload)
    if status not in Status._value2member_map_:
        raise ProtocolError(f"ACK with unknown status {status}")
    return Ack(acked, frame, Status(status), t, unvec(p.payload, p.count, ACK.size),
               unvec(p.payload, p.count, ACK.size + 8 * p.count))


# -- addresses -------------------------------------------------------------------------------------------
def is_loopback(host: str) -> bool:
    try:
        return ipaddress.ip_address(socket.gethostbyname(host)).is_loopback
    except (OSError, ValueError):
        return False


def check_host(host: str, allow_remote: bool, who: str) -> None:
    """Refuse a non-loopback address unless remote use is allowed explicitly."""
    if not is_loopback(host) and not allow_remote:
        raise ConfigError(f"{who}: host {host!r} is not a loopback address; the bridge talks to 127.0.0.1 "
                          "unless you set allow_remote = true", host=host)
