"""Bridge side of the protocol: handshake, fixed-rate streaming of joint targets, watchdog, hold.

:class:`Bridge` talks to one robot-side driver. :meth:`Bridge.stream` sends frame ``k`` at ``t0 + k / rate``
(sleeping in ``select`` on the socket, so acknowledgements are read while waiting), sends a HEARTBEAT when
nothing else went out for ``heartbeat_period``, and stops with a HOLD as soon as no acknowledgement arrived
for ``watchdog_timeout``, when the ACK-loss bound (:mod:`~pipeline.bridge.ack_loss`) is passed, when the robot
reports holding or refuses a command, or on Ctrl-C (KeyboardInterrupt, re-raised after the HOLD).
:meth:`Bridge.connect` retries a robot that answers "busy" until ``connect_timeout``.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.bridge import protocol as P
from pipeline.bridge.ack_loss import AckLossBound, AckLossMeter
from pipeline.bridge.watchdog import Watchdog
from pipeline.errors import ConfigError, InputError, SynergyError

HOLD_COPIES = 3
"""A HOLD is sent this many times (fresh sequence numbers): UDP may lose one."""


class LinkError(SynergyError):
    """The robot did not answer, or the link was lost while streaming (after a HOLD was sent).

    ``rollout`` holds what was measured before the stop (a Rollout, or None without any acknowledgement).
    """

    rollout: Any = None


@dataclass(frozen=True)
class LinkConfig:
    host: str = "127.0.0.1"
    port: int = 47800
    token: str = field(default="", repr=False)
    allow_remote: bool = False
    watchdog_timeout: float = 0.2
    heartbeat_period: float = 0.05
    connect_timeout: float = 1.0
    settle: float = 0.2
    max_ack_loss: float = 0.1
    ack_loss_window: int = 50
    max_ack_lost_in_a_row: int = 10

    def ack_loss_bound(self) -> AckLossBound:
        """The ACK-loss bound; an ACK later than ``watchdog_timeout`` counts as lost."""
        return AckLossBound(max_fraction=self.max_ack_loss, window=self.ack_loss_window,
                            max_run=self.max_ack_lost_in_a_row, late_after=self.watchdog_timeout)


@dataclass
class StreamResult:
    """What happened on the wire: send times, acknowledged states, why streaming stopped."""

    rate: float
    frames_total: int
    send_times: list[float] = field(default_factory=list)  # [s] since stream start, one per frame sent
    ack_frames: list[int] = field(default_factory=list)
    ack_times: list[float] = field(default_factory=list)
    ack_q: list[np.ndarray] = field(default_factory=list)
    rtts: list[float] = field(default_factory=list)
    stop_reason: str = "completed"  # completed | watchdog | ack_loss | robot_holding | robot_rejected | interrupted
    stop_detail: str = ""  # the figure behind an ack_loss stop, the robot's words for robot_rejected
    last_ack_time: float = 0.0
    stop_time: float | None = None  # [s] when streaming stopped early
    final_q: np.ndarray | None = None
    final_status: P.Status = P.Status.TRACKING
    holds_sent: int = 0
    acks_total: int = 0
    bad_packets: int = 0
    ack_loss: dict[str, float | int] = field(default_factory=dict)
    robot_message: str | None = None  # text of a REJECT the robot sent during the session

    @property
    def frames_sent(self) -> int:
        return len(self.send_times)

    @property
    def last_acked_frame(self) -> int:
        return max(self.ack_frames, default=-1)


class Bridge:
    """One session with a robot-side driver; use as a context manager (sends BYE and closes the socket)."""

    def __init__(self, robot_name: str, joint_names: tuple[str, ...], config: LinkConfig) -> None:
        if not config.token:
            raise ConfigError("[execute] the hardware bridge needs a token: set token_env (default "
                              "SYNERGY_BRIDGE_TOKEN) in the environment, or token in the config")
        P.check_token(config.token, "[execute] hardware")
        P.check_host(config.host, config.allow_remote, "[execute] hardware")
        self.robot_name = robot_name
        self.joint_names = joint_names
        self.n = len(joint_names)
        self.config = config
        self._token = config.token.encode()
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1" if P.is_loopback(config.host) else "0.0.0.0", 0))
        self.sock.connect((config.host, config.port))
        self.session = 0
        self._key = b""
        self._seq = 0
        self._rx_seq = 0
        self._last_tx = 0.0
        self._sent_at: dict[int, float] = {}

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.sock.fileno() >= 0:
            if self._key:
                self._send(P.Msg.BYE)
            self.sock.close()

    # -- handshake -------------------------------------------------------------------------------------
    def connect(self, rate: float) -> np.ndarray:
        """HELLO, CHALLENGE, HELLO with the cookie, WELCOME; returns the robot's measured joint angles.

        The HELLO (with the latest cookie) is retransmitted every 0.1 s; a CHALLENGE is answered at once.

        A "busy" REJECT (another session is streaming) is retried until ``connect_timeout``: a stale or
        replayed session must not lock the robot out.
        """
        nonce = os.urandom(P.NONCE_LEN)
        hello = self._hello(nonce, rate, P.NO_COOKIE)
        where = f"{self.config.host}:{self.config.port}"
        end = time.perf_counter() + self.config.connect_timeout
        busy = 0
        while time.perf_counter() < end:
            self._raw_send(hello)
            retry = min(end, time.perf_counter() + 0.1)
            while (data := self._recv(retry - time.perf_counter())) is not None:
                try:
                    p = P.peek(data)
                except P.ProtocolError:
                    continue
                if p.type == P.Msg.CHALLENGE and len(p.payload) == P.CHALLENGE.size and \
                        P.verify(self._token, data) and p.payload[:P.NONCE_LEN] == nonce:
                    hello = self._hello(nonce, rate, p.payload[P.NONCE_LEN:])  # answer at once, with the cookie
                    self._raw_send(hello)
                    continue
                if p.type == P.Msg.REJECT and len(p.payload) >= P.REJECT.size:
                    (reason,) = P.REJECT.unpack_from(p.payload)
                    text = p.payload[P.REJECT.size:].decode(errors="replace")
                    if reason == P.Reason.AUTH or not P.verify(self._token, data):
                        raise ConfigError(f"robot at {where} refused the handshake: {text}; check the token "
                                          "(both sides must share it)", reason="auth")
                    if reason == P.Reason.BUSY:
                        busy += 1
                        continue
                    name = P.Reason(reason).name if reason in P.Reason._value2member_map_ else str(reason)
                    raise LinkError(f"robot at {where} refused the handshake: {text}", reason=name)
                if p.type == P.Msg.WELCOME and P.verify(self._token, data) and \
                        p.payload[:P.NONCE_LEN] == nonce and p.count == self.n:
                    server_nonce = p.payload[P.NONCE_LEN:2 * P.NONCE_LEN]
                    self.session = p.session
                    self._key = P.session_key(self._token, nonce, server_nonce, p.session)
                    return P.unvec(p.payload, self.n, P.WELCOME.size)
        if busy:
            raise LinkError(f"robot at {where} stayed busy (another session is streaming) for connect_timeout = "
                            f"{self.config.connect_timeout} s ({busy} busy answers); stop the other bridge, or "
                            "raise connect_timeout", host=self.config.host, port=self.config.port, reason="BUSY")
        raise LinkError(f"no answer from a robot at {where} within {self.config.connect_timeout} s; is the driver "
                        f"running (synergy robot-emulator), and does it speak bridge protocol version {P.VERSION}?",
                        host=self.config.host, port=self.config.port)

    def _hello(self, nonce: bytes, rate: float, cookie: bytes) -> bytes:
        return P.encode(self._token, P.Msg.HELLO, P.hello_payload(nonce, rate, self.joint_names, self.robot_name,
                                                                  cookie), count=self.n)

    # -- streaming -------------------------------------------------------------------------------------
    def stream(self, targets: np.ndarray, rate: float,
               on_frame: Callable[[int], None] | None = None) -> StreamResult:
        """Send ``targets`` (T, n) at ``rate``; then keep heartbeating for ``settle`` s to read the final state.

        Non-finite targets are refused (InputError) before anything is sent. After the settle time every
        frame is judged by the ACK-loss bound; passing it then still stops with ``ack_loss`` (and a HOLD).
        """
        cfg = self.config
        targets = np.asarray(targets, dtype=float)
        bad = np.argwhere(~np.isfinite(targets))
        if len(bad):
            k, j = (int(i) for i in bad[0])
            raise InputError(f"target frame {k}: joint {self.joint_names[j]} is {targets[k, j]}; the bridge sends "
                             "finite targets only, fix the trajectory", frame=k, joint=self.joint_names[j])
        res = StreamResult(rate=rate, frames_total=len(targets))
        meter = AckLossMeter(cfg.ack_loss_bound())
        t0 = time.perf_counter()
        dog = Watchdog(cfg.watchdog_timeout, t0)
        try:
            for k in range(len(targets)):
                if not self._pump(res, dog, meter, t0, t0 + k / rate):
                    return res
                if on_frame is not None:
                    on_frame(k)
                res.send_times.append(time.perf_counter() - t0)
                meter.sent(k, res.send_times[-1])
                self._send(P.Msg.CMD, P.CMD.pack(k) + P.vec(targets[k]), count=self.n)
                self._sent_at[self._seq] = res.send_times[-1]
            if self._pump(res, dog, meter, t0, t0 + (len(targets) - 1) / rate + cfg.settle):
                figure = meter.update(time.perf_counter() - t0, final=True)
                res.ack_loss = meter.as_dict()
                if figure is not None:
                    res.stop_detail = figure
                    self._stop(res, "ack_loss", t0)
        except KeyboardInterrupt:
            self._stop(res, "interrupted", t0)
            raise
        return res

    def _pump(self, res: StreamResult, dog: Watchdog, meter: AckLossMeter, t0: float, until: float) -> bool:
        """Read acknowledgements and heartbeat until ``until``; False when streaming had to stop."""
        while True:
            now = time.perf_counter()
            if dog.expired(now):
                self._stop(res, "watchdog", t0)
                return False
            if res.robot_message is not None:
                res.stop_detail = res.robot_message
                self._stop(res, "robot_rejected", t0)
                return False
            if res.final_status == P.Status.HOLDING and res.frames_sent < res.frames_total:
                self._stop(res, "robot_holding", t0)
                return False
            figure = meter.update(now - t0)
            res.ack_loss = meter.as_dict()
            if figure is not None:
                res.stop_detail = figure
                self._stop(res, "ack_loss", t0)
                return False
            if now >= until:
                return True
            if now - self._last_tx >= self.config.heartbeat_period:
                self._send(P.Msg.HEARTBEAT)
            wait = min(until, now + dog.remaining(now), self._last_tx + self.config.heartbeat_period) - now
            data = self._recv(wait)
            if data is not None:
                self._on_packet(res, dog, meter, data, t0)

    def _on_packet(self, res: StreamResult, dog: Watchdog, meter: AckLossMeter, data: bytes, t0: float) -> None:
        """A fresh, authenticated ACK (or a REJECT of a command) of this session; anything else is counted."""
        try:
            p = P.peek(data)
            if p.session != self.session or not P.verify(self._key, data) or p.seq <= self._rx_seq:
                raise P.ProtocolError("not a fresh packet of this session")
            if p.type == P.Msg.REJECT and len(p.payload) >= P.REJECT.size:
                self._rx_seq = p.seq
                res.final_status = P.Status.HOLDING
                res.robot_message = p.payload[P.REJECT.size:].decode(errors="replace")
                return
            if p.type != P.Msg.ACK or p.count != self.n:
                raise P.ProtocolError("not an ACK for this robot")
            ack = P.parse_ack(p)
        except P.ProtocolError:
            res.bad_packets += 1
            return
        now = time.perf_counter()
        self._rx_seq = p.seq
        dog.feed(now)
        res.acks_total += 1
        res.last_ack_time = now - t0
        res.final_q, res.final_status = ack.q, ack.status
        sent = self._sent_at.pop(ack.acked_seq, None)
        if ack.frame != P.NO_FRAME:
            meter.ack(ack.frame)
            res.ack_frames.append(ack.frame)
            res.ack_times.append(now - t0)
            res.ack_q.append(ack.q)
            if sent is not None:
                res.rtts.append(now - t0 - sent)

    def _stop(self, res: StreamResult, reason: str, t0: float) -> None:
        res.stop_reason = reason
        res.stop_time = time.perf_counter() - t0
        for _ in range(HOLD_COPIES):
            self._send(P.Msg.HOLD)
        res.holds_sent += HOLD_COPIES

    # -- socket ----------------------------------------------------------------------------------------
    def _send(self, type_: P.Msg, payload: bytes = b"", count: int = 0) -> None:
        self._seq += 1
        self._raw_send(P.encode(self._key, type_, payload, count=count, session=self.session, seq=self._seq,
                                stamp_ns=time.perf_counter_ns()))

    def _raw_send(self, data: bytes) -> None:
        self._last_tx = time.perf_counter()
        with contextlib.suppress(OSError):  # ECONNREFUSED from an earlier ICMP: the watchdog decides
            self.sock.send(data)

    def _recv(self, timeout: float) -> bytes | None:
        try:
            ready, _, _ = select.select([self.sock], [], [], max(0.0, timeout))
            return self.sock.recv(P.MAX_PACKET) if ready else None
        except OSError:  # ECONNREFUSED: nobody listens; wait as select would have
            time.sleep(max(0.0, min(timeout, 0.005)))
            return None
