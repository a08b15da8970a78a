"""``hardware`` executor: preflight a RobotTrajectory, then (only when armed) stream it to a robot driver.

Dry run is the default: the preflight (joint, velocity and torque limits; ZMP in a MuJoCo simulation) runs
and the Rollout is the preflight simulation; nothing is sent. With ``armed = true`` the bridge connects,
compares the pose the robot measures with frame 0 (refused beyond ``start_tolerance``, or, with
``move_to_start = true``, a limit-respecting move is prepended, preflighted and simulated from the measured
pose), then the targets stream over UDP (docs/bridge-protocol.md) at the trajectory's rate, or at ``rate``
with linear interpolation; the Rollout records the measured joint states from the acknowledgements, the
commanded targets, and the timing. Every numeric option is checked (finite, in range) when the config is
built; the token is a secret: it never reaches a saved config, a hash or a report.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, Any

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureSpace, Policy, RobotTrajectory, Rollout
from pipeline.bridge.bridge import Bridge, LinkConfig, LinkError, StreamResult
from pipeline.bridge.protocol import check_host, check_token
from pipeline.errors import ConfigError, InputError
from pipeline.redaction import REDACTED, SECRET
from pipeline.stages import Executor, StageContext

if TYPE_CHECKING:  # Pinocchio and MuJoCo are imported when a trajectory is streamed, not when plugins are listed
    from pipeline.bridge.preflight import PreflightReport
    from pipeline.bridge.start_pose import MoveToStart
    from pipeline.robot.model import Robot


@dataclass(frozen=True)
class HardwareExecutorConfig:
    armed: bool = False
    """Stream to the robot; false (the default) is a dry run: preflight and a summary, nothing sent."""
    host: str = "127.0.0.1"
    """Robot driver address; anything but loopback needs allow_remote = true."""
    port: int = 47800
    allow_remote: bool = False
    token_env: str = "SYNERGY_BRIDGE_TOKEN"
    """Environment variable holding the shared token (preferred: configs are stored with the run)."""
    token: str = field(default="", repr=False, metadata=SECRET)
    """The shared token itself, when the environment variable is unset (a secret: saved as "<redacted>")."""
    rate: float = 0.0
    """[Hz] streaming rate; 0: the trajectory's own rate (otherwise linear interpolation)."""
    watchdog_timeout: float = 0.2
    """[s] stop and command a hold when no acknowledgement arrived for this long."""
    heartbeat_period: float = 0.05
    """[s] send a HEARTBEAT when nothing else was sent for this long."""
    connect_timeout: float = 1.0
    settle: float = 0.2
    """[s] keep listening after the last frame to read the final state."""
    velocity_limit: float = 0.0
    """[rad/s] 0: the robot's ([limits] velocity)."""
    effort_limit: float = 0.0
    """[N m] 0: the robot's ([limits] effort)."""
    check_zmp: bool = True
    zmp_margin: float = 0.0
    """[m] the simulated ZMP must stay at least this far inside the support polygon."""
    start_tolerance: float = 0.05
    """[rad] largest difference on any joint between the measured pose and frame 0."""
    move_to_start: bool = False
    """Beyond start_tolerance, prepend a minimum-jerk move from the measured pose instead of refusing."""
    move_to_start_speed: float = 0.5
    """Peak joint speed of that move, as a fraction of the velocity limit."""
    max_ack_loss: float = 0.1
    """Fraction of frames (of the last ack_loss_window, and of all) allowed without a timely ACK; 1: no bound."""
    ack_loss_window: int = 50
    """[frames] window of max_ack_loss."""
    max_ack_lost_in_a_row: int = 10
    """[frames] consecutive frames allowed without a timely ACK."""

    def __post_init__(self) -> None:
        """Every numeric option finite and in range, the token strong enough: refused when the config is built."""
        for name, lo, hi, lo_open in _RANGES:
            value = getattr(self, name)
            low = f"> {lo}" if lo_open else f">= {lo}"
            if not (math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi):
                raise ConfigError(f"{name} = {value!r} is out of range: it must be a finite number {low} and "
                                  f"<= {hi}; fix {name} in the [execute] table", key=name, value=value)
        if not self.heartbeat_period < self.watchdog_timeout:
            raise ConfigError(f"heartbeat_period = {self.heartbeat_period} must be shorter than watchdog_timeout = "
                              f"{self.watchdog_timeout}, or the watchdog fires between heartbeats",
                              key="heartbeat_period")
        if self.token == REDACTED:
            raise ConfigError(f"token is {REDACTED!r}: saved configs never hold the token; set the environment "
                              f"variable {self.token_env} and remove token from the [execute] table", key="token")
        if self.token:
            check_token(self.token, "[execute] hardware token")


_RANGES: tuple[tuple[str, float, float, bool], ...] = (
    # name, lower bound, upper bound, lower bound excluded
    ("port", 1, 65535, False), ("rate", 0.0, 2000.0, False), ("watchdog_timeout", 0.0, 5.0, True),
    ("heartbeat_period", 0.0, 1.0, True), ("connect_timeout", 0.0, 60.0, True), ("settle", 0.0, 10.0, False),
    ("velocity_limit", 0.0, 100.0, False), ("effort_limit", 0.0, 1000.0, False), ("zmp_margin", 0.0, 0.1, False),
    ("start_tolerance", 0.0, 0.5, True), ("move_to_start_speed", 0.0, 1.0, True), ("max_ack_loss", 0.0, 1.0, False),
    ("ack_loss_window", 1, 100000, False), ("max_ack_lost_in_a_row", 0, 100000, False),
)
if {r[0] for r in _RANGES} != {f.name for f in fields(HardwareExecutorConfig) if f.type in ("float", "int")}:
    raise RuntimeError("every numeric option of HardwareExecutorConfig needs a range in _RANGES")


class HardwareExecutor(Executor):
    """Preflight a trajectory and stream it to a robot driver over UDP (dry run unless armed)."""

    name = "hardware"
    version = "0.1.0"
    accepts = ("robot_trajectory",)
    input_required = True
    Config = HardwareExecutorConfig
    config: HardwareExecutorConfig

    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout:
        from pipeline.bridge.preflight import Limits, preflight
        from pipeline.bridge.start_pose import check_start, move_to_start, start_gap
        from pipeline.robot import feasibility

        cfg = self.config
        if not isinstance(item, RobotTrajectory):
            raise InputError("the hardware executor streams RobotTrajectory artifacts; give it a retarget output "
                             f"(got {type(item).__name__ if item is not None else 'nothing'})")
        check_host(cfg.host, cfg.allow_remote, "[execute] hardware")
        robot = ctx.robot
        if item.robot != robot.name or tuple(item.joint_names) != robot.joint_names:
            raise InputError(f"trajectory is for robot {item.robot!r}, the run's robot is {robot.name!r}; set "
                             f"[run] robot = {item.robot!r}", robot=item.robot)
        traj = resample(item, cfg.rate) if cfg.rate and cfg.rate != item.rate else item
        velocity, effort = feasibility.robot_limits(  # per joint; a configured limit caps each joint's
            robot, _tightened("velocity_limit", cfg.velocity_limit, float(robot.velocity_limits.max()), "rad/s",
                              robot.name),
            _tightened("effort_limit", cfg.effort_limit, float(robot.effort_limits.max()), "N·m", robot.name))
        limits = Limits(velocity=velocity, effort=effort, zmp_margin=cfg.zmp_margin, check_zmp=cfg.check_zmp)
        report = preflight(traj, robot, limits)
        if not cfg.armed:
            return _dry_run(traj, report)
        link = LinkConfig(host=cfg.host, port=cfg.port, token=os.environ.get(cfg.token_env, "") or cfg.token,
                          allow_remote=cfg.allow_remote, watchdog_timeout=cfg.watchdog_timeout,
                          heartbeat_period=cfg.heartbeat_period, connect_timeout=cfg.connect_timeout,
                          settle=cfg.settle, max_ack_loss=cfg.max_ack_loss, ack_loss_window=cfg.ack_loss_window,
                          max_ack_lost_in_a_row=cfg.max_ack_lost_in_a_row)
        moved: MoveToStart | None = None
        with Bridge(robot.name, robot.joint_names, link) as bridge:
            measured = bridge.connect(traj.rate)
            plan_move = cfg.move_to_start and start_gap(measured, traj) > cfg.start_tolerance
            if not plan_move:
                check_start(measured, traj, cfg.start_tolerance)
                result = bridge.stream(np.asarray(traj.joint_pos), traj.rate)
        if plan_move:  # plan and preflight off-line (the session above ended with a BYE), then stream
            moved = move_to_start(measured, traj, robot, limits, cfg.move_to_start_speed)
            traj = moved.trajectory
            report = preflight(traj, robot, limits)
            with Bridge(robot.name, robot.joint_names, link) as bridge:
                check_start(bridge.connect(traj.rate), traj, cfg.start_tolerance,
                            what="the planned move (the robot moved since it was measured)")
                result = bridge.stream(np.asarray(traj.joint_pos), traj.rate)
        rollout = _rollout(traj, robot, result, report, cfg, moved)
        if result.stop_reason != "completed":
            stats = rollout.summary_stats if rollout is not None else {}
            silent = stats.get("stop_latency_s", cfg.watchdog_timeout)
            why = result.stop_detail or (f"no acknowledgement for {silent:.3f} s" if result.stop_reason == "watchdog"
                                         else result.stop_reason)
            exc = LinkError(
                f"streaming stopped at frame {result.frames_sent - 1} of {result.frames_total} "
                f"({result.stop_reason}): last acknowledged frame {result.last_acked_frame}, {why}; HOLD sent to "
                "the robot", last_acked_frame=result.last_acked_frame, stop_reason=result.stop_reason,
                frames_sent=result.frames_sent, stop_latency_s=stats.get("stop_latency_s"),
                ack_loss=dict(result.ack_loss), detail=result.stop_detail)
            exc.rollout = rollout
            raise exc
        if rollout is None:
            raise LinkError(f"the robot acknowledged none of the {result.frames_sent} frames sent",
                            frames_sent=result.frames_sent)
        return rollout


def resample(traj: RobotTrajectory, rate: float) -> RobotTrajectory:
    """The trajectory at ``rate`` by linear interpolation (base quaternions: normalised lerp)."""
    t_old = np.arange(traj.n_frames) / traj.rate
    t_new = np.arange(int(np.floor(t_old[-1] * rate + 1e-9)) + 1) / rate

    def interp(a: np.ndarray) -> np.ndarray:
        return np.stack([np.interp(t_new, t_old, a[:, j]) for j in range(a.shape[1])], axis=1)

    quat = interp(np.asarray(traj.base_quat))
    return RobotTrajectory(robot=traj.robot, joint_names=traj.joint_names, rate=rate,
                           base_pos=interp(np.asarray(traj.base_pos)),
                           base_quat=quat / np.linalg.norm(quat, axis=1, keepdims=True),
                           joint_pos=interp(np.asarray(traj.joint_pos)), report=dict(traj.report))


def _tightened(key: str, configured: float, robot_limit: float, unit: str, robot_name: str) -> float:
    """The limit the preflight checks: the robot's own, or a tighter one from the config; never a looser one."""
    if configured and configured > robot_limit:
        raise ConfigError(f"{key} = {configured:g} {unit} is above {robot_name}'s own limit {robot_limit:g} {unit} "
                          f"(models/{robot_name}/robot.toml); the bridge may only tighten a robot's limits: set "
                          f"{key} <= {robot_limit:g} or 0 for the robot's own", key=key, value=configured)
    return configured or robot_limit


def _dry_run(traj: RobotTrajectory, report: PreflightReport) -> Rollout:
    stats: dict[str, Any] = {"dry_run": True, "packets_sent": 0, "frames_total": traj.n_frames,
                             "rate_target_hz": traj.rate, "duration_s": (traj.n_frames - 1) / traj.rate,
                             "preflight": report.as_dict()}
    sim = report.simulation
    if sim is not None:
        return Rollout(robot=sim.robot, backend="hardware-dry-run", joint_names=sim.joint_names, time=sim.time,
                       joint_pos=sim.joint_pos, joint_target=sim.joint_target, base_pos=sim.base_pos,
                       base_quat=sim.base_quat, com=sim.com, zmp=sim.zmp, contacts=sim.contacts,
                       support_margin=sim.support_margin, reward=sim.reward, fell=sim.fell,
                       summary_stats={**stats, "measured": "preflight simulation"})
    n = traj.n_frames
    return Rollout(robot=traj.robot, backend="hardware-dry-run", joint_names=traj.joint_names,
                   time=np.arange(n) / traj.rate, joint_pos=traj.joint_pos, joint_target=traj.joint_pos,
                   base_pos=traj.base_pos, base_quat=traj.base_quat, com=np.zeros((n, 3)),
                   zmp=np.full((n, 2), np.nan), contacts=np.zeros((n, 2), dtype=bool),
                   support_margin=np.full(n, np.nan), reward=np.zeros(n), fell=False,
                   summary_stats={**stats, "measured": "none (commanded copied)"})


def _rollout(traj: RobotTrajectory, robot: Robot, res: StreamResult, report: PreflightReport,
             cfg: HardwareExecutorConfig, moved: MoveToStart | None = None) -> Rollout | None:
    """Rows are the acknowledged frames; base pose is the commanded one (a driver reports joints only)."""
    sent = np.array(res.send_times)
    schedule = np.arange(len(sent)) / res.rate
    jitter = sent - sent[0] - schedule if len(sent) else np.zeros(0)
    frames, first = np.unique(np.array(res.ack_frames, dtype=int), return_index=True)
    stats: dict[str, Any] = {
        "dry_run": False, "host": cfg.host, "port": cfg.port, "stop_reason": res.stop_reason,
        "frames_total": res.frames_total, "frames_sent": res.frames_sent, "frames_acknowledged": len(frames),
        "ack_loss_fraction": 1.0 - len(frames) / res.frames_sent if res.frames_sent else 0.0,
        "last_acknowledged_frame": res.last_acked_frame, "holds_sent": res.holds_sent,
        "rate_target_hz": res.rate,
        "rate_achieved_hz": float((len(sent) - 1) / (sent[-1] - sent[0])) if len(sent) > 1 else None,
        "jitter_rms_ms": float(np.sqrt(np.mean(jitter**2)) * 1e3) if len(sent) else None,
        "jitter_max_ms": float(np.max(np.abs(jitter)) * 1e3) if len(sent) else None,
        "rtt_mean_ms": float(np.mean(res.rtts) * 1e3) if res.rtts else None,
        "rtt_max_ms": float(np.max(res.rtts) * 1e3) if res.rtts else None,
        "bad_packets": res.bad_packets, "robot_status": res.final_status.name.lower(),
        "ack_loss": dict(res.ack_loss), "stop_detail": res.stop_detail, "preflight": report.as_dict(),
    }
    if moved is not None:
        stats["move_to_start"] = moved.as_dict()
    if res.stop_time is not None:
        stats["stop_latency_s"] = res.stop_time - res.last_ack_time
    if not len(frames):
        return None
    q = np.array(res.ack_q)[first]
    target = np.asarray(traj.joint_pos)[frames]
    err = q - target
    stats.update(tracking_rms_rad=float(np.sqrt(np.mean(err**2))), tracking_max_rad=float(np.max(np.abs(err))))
    if res.final_q is not None:
        stats["final_error_max_rad"] = float(np.max(np.abs(res.final_q - traj.joint_pos[res.frames_sent - 1])))
    base_pos, base_quat = np.asarray(traj.base_pos)[frames], np.asarray(traj.base_quat)[frames]
    com = np.array([robot.com(robot.q(base_pos[i], base_quat[i], q[i])) for i in range(len(frames))])
    n = len(frames)
    return Rollout(robot=robot.name, backend="hardware", joint_names=robot.joint_names, time=frames / res.rate,
                   joint_pos=q, joint_target=target, base_pos=base_pos, base_quat=base_quat, com=com,
                   zmp=np.full((n, 2), np.nan), contacts=np.zeros((n, 2), dtype=bool),
                   support_margin=np.full(n, np.nan), reward=np.zeros(n), fell=False, summary_stats=stats)


@hookimpl
def synergy_executors() -> list[type[Executor]]:
    return [HardwareExecutor]
