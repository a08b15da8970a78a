"""Shared pieces of the bridge tests: trajectories and emulators that are always stopped."""

from __future__ import annotations

import select
import socket
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.bridge import protocol as P
from pipeline.bridge.emulator import EmulatorConfig, RobotEmulator
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.hardware_execute import HardwareExecutor, HardwareExecutorConfig

TOKEN = "test-token-not-a-secret"


def wave(seconds: float = 1.0, rate: float = 100.0, amplitude: float = 0.8) -> RobotTrajectory:
    """The stand pose with the right arm raised sideways and back (as in the mujoco executor's tests)."""
    robot = load_robot("hoap2")
    base, quat, joints = robot.split_q(robot.pose_q("stand"))
    t = np.arange(round(seconds * rate) + 1) / rate
    q = np.tile(joints, (len(t), 1))
    q[:, robot.joint_names.index("r_shoulder_roll")] -= amplitude * np.sin(np.pi * t / seconds)
    return RobotTrajectory(robot="hoap2", joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(base, (len(t), 1)), base_quat=np.tile(quat, (len(t), 1)), joint_pos=q)


def with_joints(traj: RobotTrajectory, q: np.ndarray) -> RobotTrajectory:
    return RobotTrajectory(robot=traj.robot, joint_names=traj.joint_names, rate=traj.rate, base_pos=traj.base_pos,
                           base_quat=traj.base_quat, joint_pos=q)


def execute(traj: RobotTrajectory, emulator: RobotEmulator | None = None, **cfg: object) -> object:
    if emulator is not None:
        cfg = {"armed": True, "port": emulator.address[1], "token": TOKEN, **cfg}
    return HardwareExecutor(HardwareExecutorConfig(**cfg)).execute(traj, StageContext())  # type: ignore[arg-type]


def wait_for(cond: Callable[[], bool], timeout: float = 1.0) -> bool:
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        if cond():
            return True
        time.sleep(0.002)
    return cond()


@pytest.fixture
def emulator() -> Iterator[Callable[..., RobotEmulator]]:
    """Factory of running emulators on 127.0.0.1 (ephemeral ports unless ``port`` is given); all are stopped and
    closed afterwards."""
    started: list[RobotEmulator] = []

    def make(token: str = TOKEN, port: int = 0, **options: object) -> RobotEmulator:
        emu = RobotEmulator(load_robot("hoap2"), token, "127.0.0.1", port, EmulatorConfig(**options))  # type: ignore[arg-type]
        started.append(emu.start(max_seconds=20.0))
        return emu

    yield make
    for emu in started:
        emu.stop()
        assert emu._thread is None


class Relay:
    """A man in the middle on loopback: forwards bridge <-> robot packets, records what the bridge sent,
    and drops the bridge's packets for which ``drop(packet)`` is true (an attacker who sniffs or intercepts)."""

    def __init__(self, robot: tuple[str, int], drop: Callable[[bytes], bool] = lambda data: False) -> None:
        self.front = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.front.bind(("127.0.0.1", 0))
        self.back = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.back.bind(("127.0.0.1", 0))
        self.back.connect(robot)
        self.port = self.front.getsockname()[1]
        self.drop = drop
        self.captured: list[bytes] = []
        self._client: tuple[str, int] | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def inject(self, data: bytes) -> None:
        """Send ``data`` to the robot from the relay's address, i.e. from where the bridge's packets came."""
        self.back.send(data)

    def hellos(self) -> list[bytes]:
        return [d for d in self.captured if len(d) >= P.HEADER.size and d[5] == P.Msg.HELLO]

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.front, self.back], [], [], 0.01)
            for sock in ready:
                if sock is self.front:
                    data, self._client = self.front.recvfrom(P.MAX_PACKET)
                    self.captured.append(data)
                    if not self.drop(data):
                        self.back.send(data)
                else:
                    try:
                        data = self.back.recv(P.MAX_PACKET)
                    except OSError:
                        continue
                    if self._client is not None:
                        self.front.sendto(data, self._client)

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.front.close()
        self.back.close()


@pytest.fixture
def relay() -> Iterator[Callable[..., Relay]]:
    """Factory of relays in front of an emulator's address; all are stopped afterwards."""
    started: list[Relay] = []

    def make(robot: tuple[str, int], drop: Callable[[bytes], bool] = lambda data: False) -> Relay:
        started.append(Relay(robot, drop))
        return started[-1]

    yield make
    for r in started:
        r.stop()


def constant(joints: dict[str, float], seconds: float = 0.5, rate: float = 100.0) -> RobotTrajectory:
    """The stand pose held for ``seconds`` with the named joints set to the given angles [rad]."""
    traj = wave(seconds=seconds, rate=rate, amplitude=0.0)
    robot = load_robot("hoap2")
    q = np.array(traj.joint_pos)
    for name, value in joints.items():
        q[:, robot.joint_names.index(name)] = value
    return with_joints(traj, q)
