"""A robot-side driver for the bridge protocol that simulates the robot in MuJoCo (for tests and dry runs).

The emulator owns one UDP socket on a loopback address and a :class:`~pipeline.robot.simulation.Simulation`
of the robot under its position servos, with a free floating base standing on the ground (``pinned_base``
holds the pelvis in place instead). It advances the physics to wall-clock time, applies each authenticated
command, and answers with the measured joint state. It refuses wrong tokens, replayed and out-of-order
packets and counts them; a HELLO whose client nonce it has seen before is dropped (a replay cannot start a
session); a command with a non-finite target is refused with a REJECT (reason TARGETS) and the robot holds.
A HELLO starts a session only with the cookie of this run's CHALLENGE (keyed by a secret drawn at start and never
written anywhere, and by the current period of ``cookie_lifetime``), so HELLOs, and with them commands, recorded
before a restart start nothing after it, and a HELLO captured within a run expires after one to two lifetimes.
Options drop or delay packets, or make it fall silent (crash) mid-stream.
"""

from __future__ import annotations

import collections
import contextlib
import hmac
import os
import select
import socket
import threading
import time
from dataclasses import asdict, dataclass
from typing import Any

import mujoco
import numpy as np

from pipeline.bridge import protocol as P
from pipeline.errors import ConfigError
from pipeline.robot.model import Robot
from pipeline.robot.simulation import Simulation

SEEN_WINDOW = 4096
NONCE_WINDOW = 65536
"""Client nonces of past sessions remembered (HELLOs reusing one are replays)."""


@dataclass(frozen=True)
class EmulatorConfig:
    timestep: float = 0.001
    """[s] physics step (1 / --rate)."""
    drop_rate: float = 0.0
    """Fraction of incoming packets after the handshake that are lost (seeded, reproducible)."""
    delay: float = 0.0
    """[s] every reply is sent this late."""
    delay_jitter: float = 0.0
    """[s] plus a uniform random extra delay up to this."""
    crash_after: int = 0
    """Fall silent (close the socket, stop) after this many commands; 0: never."""
    hold_timeout: float = 0.25
    """[s] the robot's own watchdog: hold position when no packet arrives for this long."""
    cookie_lifetime: float = P.COOKIE_LIFETIME
    """[s] a CHALLENGE's cookie opens a session only within this period and the next (a captured HELLO expires)."""
    pinned_base: bool = False
    """Hold the pelvis in place (no balance) instead of a free base on the ground."""
    pose: str = "stand"
    seed: int = 0


@dataclass
class EmulatorStats:
    packets: int = 0
    accepted: int = 0
    commands: int = 0
    heartbeats: int = 0
    holds: int = 0
    link_holds: int = 0
    sessions: int = 0
    rejected_hellos: int = 0
    replayed_hellos: int = 0
    challenges: int = 0
    stale_cookies: int = 0
    nonfinite_targets: int = 0
    bad_auth: int = 0
    replayed: int = 0
    out_of_order: int = 0
    malformed: int = 0
    dropped: int = 0
    crashed: bool = False

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class _Session:
    id: int
    key: bytes
    client_nonce: bytes
    peer: tuple[str, int]
    welcome: bytes
    last_rx: float
    last_seq: int = 0
    tx_seq: int = 0
    status: P.Status = P.Status.TRACKING


class RobotEmulator:
    """The robot end of the bridge; ``start()`` runs it in a thread, ``serve()`` in the caller."""

    def __init__(self, robot: Robot, token: str, host: str = "127.0.0.1", port: int = 0,
                 config: EmulatorConfig | None = None) -> None:
        if not token:
            raise ConfigError("robot emulator: a token is required (--token or SYNERGY_BRIDGE_TOKEN)")
        P.check_token(token, "robot emulator")
        P.check_host(host, allow_remote=False, who="robot emulator")
        self.robot = robot
        self.config = config or EmulatorConfig()
        if not 0.0 < self.config.cookie_lifetime < float("inf"):
            raise ConfigError(f"robot emulator: cookie_lifetime = {self.config.cookie_lifetime} s; use a finite "
                              f"number of seconds > 0 (default {P.COOKIE_LIFETIME})")
        self.stats = EmulatorStats()
        self._token = token.encode()
        self._run_secret = os.urandom(32)  # this run's cookie key: memory only, a restart draws a new one
        self._rng = np.random.default_rng(self.config.seed)
        self.sim = Simulation(robot, self.config.timestep)
        q0 = robot.pose_q(self.config.pose)
        self.sim.reset(q0)
        self._base = np.array(self.sim.data.qpos[:7])
        self._sock: socket.socket | None = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self.address: tuple[str, int] = self._sock.getsockname()
        self._session: _Session | None = None
        self._seen: set[int] = set()
        self._seen_order: collections.deque[int] = collections.deque()
        self._nonces: set[bytes] = set()
        self._nonce_order: collections.deque[bytes] = collections.deque()
        self._pending: list[tuple[float, bytes, tuple[str, int]]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.perf_counter()
        self.targets = self.sim.joint_pos()

    # -- lifecycle -------------------------------------------------------------------------------------
    def start(self, max_seconds: float = 60.0) -> RobotEmulator:
        self._thread = threading.Thread(target=self.serve, args=(max_seconds,), name="robot-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close()

    def __enter__(self) -> RobotEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def serve(self, max_seconds: float | None = 60.0) -> None:
        """Answer packets until ``stop()``, a crash (``crash_after``) or ``max_seconds`` have passed."""
        sock = self._sock
        if sock is None:
            return
        self._t0 = time.perf_counter()
        end = float("inf") if max_seconds is None else self._t0 + max_seconds
        try:
            while not self._stop.is_set() and not self.stats.crashed:
                now = time.perf_counter()
                if now >= end:
                    break
                due = min((p[0] for p in self._pending), default=now + 0.002)
                ready, _, _ = select.select([sock], [], [], max(0.0, min(due - now, 0.002)))
                if ready:
                    data, addr = sock.recvfrom(P.MAX_PACKET)
                    self._advance()
                    self._handle(data, addr)
                self._advance()
                self._flush(sock)
                self._robot_watchdog()
        finally:
            self._close()

    # -- physics ----------------------------------------------------------------------------------------
    def _advance(self) -> None:
        dt = self.sim.timestep
        n = min(int((time.perf_counter() - self._t0 - self.sim.time) / dt), 100)
        if n <= 0:
            return
        if not self.config.pinned_base:
            self.sim.step(self.targets, n)
            return
        for _ in range(n):
            self.sim.step(self.targets)
            self.sim.data.qpos[:7] = self._base
            self.sim.data.qvel[:6] = 0.0
        mujoco.mj_forward(self.sim.model, self.sim.data)

    def _robot_watchdog(self) -> None:
        s = self._session
        if s is not None and s.status == P.Status.TRACKING and \
                time.perf_counter() - s.last_rx > self.config.hold_timeout:
            self._hold(s)
            self.stats.link_holds += 1

    def _hold(self, s: _Session) -> None:
        self.targets = self.sim.joint_pos()
        s.status = P.Status.HOLDING

    # -- packets ----------------------------------------------------------------------------------------
    def _handle(self, data: bytes, addr: tuple[str, int]) -> None:
        self.stats.packets += 1
        try:
            p = P.peek(data)
        except P.ProtocolError:
            self.stats.malformed += 1
            self._other_version(data, addr)
            return
        if p.type == P.Msg.HELLO:
            self._hello(p, data, addr)
            return
        s = self._session
        if s is None or p.session != s.id or not P.verify(s.key, data):
            self.stats.bad_auth += 1
            return
        if self.config.drop_rate > 0 and self._rng.random() < self.config.drop_rate:
            self.stats.dropped += 1
            return
        if not self._fresh(s, p.seq):
            return
        s.last_rx = time.perf_counter()
        self.stats.accepted += 1
        if p.type == P.Msg.CMD:
            self._command(s, p, addr)
        elif p.type == P.Msg.HEARTBEAT:
            self.stats.heartbeats += 1
            self._reply_ack(s, p.seq, P.NO_FRAME, addr)
        elif p.type == P.Msg.HOLD:
            self.stats.holds += 1
            self._hold(s)
            self._reply_ack(s, p.seq, P.NO_FRAME, addr)
        elif p.type == P.Msg.BYE:
            self._hold(s)
            self._session = None
        else:
            self.stats.malformed += 1

    def _fresh(self, s: _Session, seq: int) -> bool:
        """Sequence numbers strictly increase within a session; anything else is counted and dropped."""
        if seq <= s.last_seq:
            if seq in self._seen or s.last_seq - seq >= SEEN_WINDOW:
                self.stats.replayed += 1
            else:
                self.stats.out_of_order += 1
            return False
        s.last_seq = seq
        self._seen.add(seq)
        self._seen_order.append(seq)
        if len(self._seen_order) > SEEN_WINDOW:
            self._seen.discard(self._seen_order.popleft())
        return True

    def _other_version(self, data: bytes, addr: tuple[str, int]) -> None:
        """An authenticated HELLO of another protocol version gets a REJECT (reason VERSION) in that version's
        framing, tagged with the token, so the bridge says what is wrong instead of "no answer"."""
        version = P.other_version_hello(data)
        if version is None or not P.verify(self._token, data):
            return
        self.stats.rejected_hellos += 1
        text = (f"this robot speaks bridge protocol version {P.VERSION} and the bridge version {version}; run the "
                "same synergy version on both sides")
        self._send(P.encode(self._token, P.Msg.REJECT, P.REJECT.pack(int(P.Reason.VERSION)) + text.encode(),
                            version=version), addr)

    def _hello(self, p: P.Packet, data: bytes, addr: tuple[str, int]) -> None:
        if not P.verify(self._token, data) or len(p.payload) < P.HELLO.size:
            self.stats.bad_auth += 1
            self.stats.rejected_hellos += 1
            self._reject(None, P.Reason.AUTH, "authentication failed (wrong token)", addr)
            return
        nonce, _rate, digest, cookie = P.HELLO.unpack_from(p.payload)
        epoch = P.cookie_epoch(time.monotonic(), self.config.cookie_lifetime)
        expected = P.cookie(self._run_secret, nonce, addr, epoch)
        fresh = hmac.compare_digest(cookie, expected) or \
            hmac.compare_digest(cookie, P.cookie(self._run_secret, nonce, addr, epoch - 1))
        if not fresh:  # a first HELLO, or one from an earlier run, another address or an expired period
            self.stats.challenges += 1
            self.stats.stale_cookies += cookie != P.NO_COOKIE
            self._send(P.encode(self._token, P.Msg.CHALLENGE, P.CHALLENGE.pack(nonce, expected),
                                stamp_ns=self._stamp()), addr)
            return
        s = self._session
        if s is not None and s.client_nonce == nonce and s.last_seq == 0:  # retransmitted HELLO: same answer
            self._send(s.welcome, addr)
            return
        if nonce in self._nonces:  # a session was started with this HELLO before: a replay
            self.stats.replayed_hellos += 1
            return
        if p.count != self.robot.n or digest != P.names_digest(self.robot.joint_names):
            self.stats.rejected_hellos += 1
            self._reject(self._token, P.Reason.JOINTS, f"this robot is {self.robot.name} with {self.robot.n} "
                         f"joints {', '.join(self.robot.joint_names[:3])}, ...", addr)
            return
        if s is not None and s.last_seq > 0 and time.perf_counter() - s.last_rx < self.config.hold_timeout:
            self.stats.rejected_hellos += 1
            self._reject(self._token, P.Reason.BUSY, "another session is streaming", addr)
            return
        server_nonce = os.urandom(P.NONCE_LEN)
        sid = int.from_bytes(os.urandom(4), "little") or 1
        key = P.session_key(self._token, nonce, server_nonce, sid)
        welcome = P.encode(self._token, P.Msg.WELCOME, P.WELCOME.pack(nonce, server_nonce) +
                           P.vec(self.sim.joint_pos()), count=self.robot.n, session=sid, seq=0,
                           stamp_ns=self._stamp())
        self._session = _Session(sid, key, nonce, addr, welcome, time.perf_counter())
        self._nonces.add(nonce)
        self._nonce_order.append(nonce)
        if len(self._nonce_order) > NONCE_WINDOW:
            self._nonces.discard(self._nonce_order.popleft())
        self._seen.clear()
        self._seen_order.clear()
        self.targets = self.sim.joint_pos()
        self.stats.sessions += 1
        self._send(welcome, addr)

    def _command(self, s: _Session, p: P.Packet, addr: tuple[str, int]) -> None:
        if p.count != self.robot.n or len(p.payload) != P.CMD.size + 8 * p.count:
            self.stats.malformed += 1
            return
        (frame,) = P.CMD.unpack_from(p.payload)
        self.stats.commands += 1
        targets = P.unvec(p.payload, p.count, P.CMD.size)
        finite = np.isfinite(targets)
        if not finite.all():
            self.stats.nonfinite_targets += 1
            joint = int(np.argmin(finite))
            self._hold(s)
            self._reject_in_session(s, P.Reason.TARGETS, f"CMD frame {frame}: target of joint "
                                    f"{self.robot.joint_names[joint]} is {targets[joint]}; refused, the robot "
                                    "holds its position until a new session", addr)
        elif s.status == P.Status.TRACKING:
            self.targets = np.clip(targets, self.robot.lower, self.robot.upper)
        self._reply_ack(s, p.seq, frame, addr)
        if self.config.crash_after and self.stats.commands >= self.config.crash_after:
            self.stats.crashed = True

    def _reply_ack(self, s: _Session, acked: int, frame: int, addr: tuple[str, int]) -> None:
        s.tx_seq += 1
        payload = P.ack_payload(acked, frame, s.status, self.sim.time, self.sim.joint_pos(),
                                np.array(self.sim.data.qvel[6:]))
        self._send(P.encode(s.key, P.Msg.ACK, payload, count=self.robot.n, session=s.id, seq=s.tx_seq,
                            stamp_ns=self._stamp()), addr)

    def _reject(self, key: bytes | None, reason: P.Reason, text: str, addr: tuple[str, int]) -> None:
        self._send(P.encode(key, P.Msg.REJECT, P.REJECT.pack(int(reason)) + text.encode()), addr)

    def _reject_in_session(self, s: _Session, reason: P.Reason, text: str, addr: tuple[str, int]) -> None:
        s.tx_seq += 1
        self._send(P.encode(s.key, P.Msg.REJECT, P.REJECT.pack(int(reason)) + text.encode(), session=s.id,
                            seq=s.tx_seq, stamp_ns=self._stamp()), addr)

    def _send(self, data: bytes, addr: tuple[str, int]) -> None:
        delay = self.config.delay + (self._rng.uniform(0, self.config.delay_jitter) if self.config.delay_jitter
                                     else 0.0)
        self._pending.append((time.perf_counter() + delay, data, addr))
        if self._sock is not None:
            self._flush(self._sock)

    def _flush(self, sock: socket.socket) -> None:
        now = time.perf_counter()
        due = [p for p in self._pending if p[0] <= now]
        self._pending = [p for p in self._pending if p[0] > now]
        for _, data, addr in due:
            with contextlib.suppress(OSError):  # the peer went away; UDP has no connection to fail
                sock.sendto(data, addr)

    def _stamp(self) -> int:
        return int((time.perf_counter() - self._t0) * 1e9)
