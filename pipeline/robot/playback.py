"""Servo playback: joint targets played under the robot's position servos in MuJoCo, recorded as a Rollout.

The floating base is free. The targets are linearly interpolated between their sample times at every physics
step (clamped to the ends; :func:`interpolate`); the simulation runs from ``times[0] = 0`` to ``times[-1]``.
Every ``1 / (record_rate · timestep)`` steps the Rollout records time, joint angles, the target, the base pose,
the CoM, the ZMP from the sole contact forces, which soles touch and the support margin (the contacts are logged
raw at each record and turned into those figures a chunk of records at a time by
:class:`~pipeline.robot.sole_contacts.ContactLog`: :meth:`Simulation.contact_state`'s figures to the bit, at a
fraction of its cost). The robot has fallen when a body other than a sole touches the ground or the base sinks
below ``fall_height_ratio`` of its start height; the playback then stops. The summary stats are the tracking
errors (against the targets, and against
``desired`` when the targets are offset from the angles the servos should reach), the support margin, base
height drift, foot slip (:func:`pipeline.robot.gait_metrics.foot_slip`), travel and touch-downs.

With a ``feedback`` (:class:`TargetFeedback`, e.g. :class:`pipeline.planning.com_feedback.ComFeedback`) every
``feedback.period`` seconds of simulated time the joint offset it returns for the current state is added to the
interpolated targets (clipped to the joint limits), reached by a linear ramp over the following period from the
previous one (no torque steps); the recorded target is the one sent.
Without one (the default) the playback is exactly the open-loop one above.

Used by the ``mujoco`` executor, the ``squat`` executor and the hardware preflight
(:func:`pipeline.bridge.preflight.simulate`), so all three simulate a trajectory the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import mujoco
import numpy as np

from pipeline.artifacts import RobotTrajectory, Rollout
from pipeline.progress import counter
from pipeline.robot.gait_metrics import foot_slip, touchdowns, travel
from pipeline.robot.limits import check_joint_limits
from pipeline.robot.model import Robot
from pipeline.robot.simulation import Simulation
from pipeline.robot.sole_contacts import ContactLog


@dataclass(frozen=True)
class PlaybackConfig:
    """Options of one servo playback."""

    timestep: float = 0.001
    """[s] physics step."""
    record_rate: float = 100.0
    """[Hz] rate at which the rollout is recorded."""
    fall_height_ratio: float = 0.7
    """The robot has fallen when its base is below this fraction of its start height."""


class TargetFeedback(Protocol):
    """A closed loop around the playback: a joint offset (n,) [rad] from the simulation's state at time t [s]."""

    period: float
    """[s] how often it is called."""

    def __call__(self, sim: Simulation, t: float) -> np.ndarray: ...


def play(sim: Simulation, q0: np.ndarray, times: np.ndarray, targets: np.ndarray, config: PlaybackConfig, *,
         desired: np.ndarray | None = None, source: str = "trajectory", show_progress: bool = False,
         feedback: TargetFeedback | None = None) -> Rollout:
    """Play ``targets`` (T, n) [rad] at ``times`` (T,) [s] from configuration ``q0`` (nq,) on ``sim`` (module
    docstring); ``desired`` (T, n) are the angles the servos should reach when the targets are offset from them;
    ``feedback`` closes the loop (module docstring). ``source`` is recorded in the stats; the stats hold no
    executor options."""
    sim.reset(q0, targets[0])
    every = max(1, round(1.0 / (config.record_rate * sim.timestep)))
    n_steps = round(times[-1] / sim.timestep)
    loop = None if feedback is None else _Loop(sim, feedback)
    arr, fell_at = _run(sim, times, targets, desired, every, n_steps, config.fall_height_ratio, show_progress, loop)
    margin = arr["m"]
    stats = _stats(sim.robot, arr, fell_at, source, sim.timestep, config.record_rate)
    return Rollout(robot=sim.robot.name, backend="mujoco", joint_names=sim.robot.joint_names, time=arr["t"],
                   joint_pos=arr["q"], joint_target=arr["u"], base_pos=arr["bp"], base_quat=arr["bq"],
                   com=arr["com"], zmp=arr["zmp"], contacts=arr["c"].astype(bool), support_margin=margin,
                   reward=np.zeros(len(arr["t"])), fell=fell_at is not None, summary_stats=stats)


def play_trajectory(robot: Robot, traj: RobotTrajectory, config: PlaybackConfig, *,
                    show_progress: bool = False) -> Rollout:
    """``traj`` played as it is: its joint angles are the servo targets at its own rate, from its first frame;
    raises InputError when a frame is outside the joint limits (:func:`pipeline.robot.limits.check_joint_limits`)."""
    check_joint_limits(traj.joint_pos, robot)
    sim = Simulation(robot, config.timestep)
    q0 = robot.q(traj.base_pos[0], traj.base_quat[0], traj.joint_pos[0])
    return play(sim, q0, np.arange(traj.n_frames) / traj.rate, np.asarray(traj.joint_pos), config,
                show_progress=show_progress)


class _Loop:
    """The feedback of one playback: its offset, recomputed at every ``every``-th physics step and ramped to."""

    def __init__(self, sim: Simulation, feedback: TargetFeedback) -> None:
        self.sim, self.feedback = sim, feedback
        self.every = max(1, round(feedback.period / sim.timestep))
        self.previous = np.zeros(sim.robot.n)
        self.offset = np.zeros(sim.robot.n)
        self.lower, self.upper = sim.robot.lower, sim.robot.upper

    def target(self, step: int, planned: np.ndarray) -> np.ndarray:
        """The target sent at physics step ``step`` for the ``planned`` one (the offset updated first when due)."""
        phase = step % self.every
        if phase == 0:
            self.previous = self.offset
            self.offset = np.asarray(self.feedback(self.sim, step * self.sim.timestep))
        ramp = self.previous + (self.offset - self.previous) * ((phase + 1) / self.every)
        return np.clip(planned + ramp, self.lower, self.upper)


def _run(sim: Simulation, times: np.ndarray, targets: np.ndarray, desired: np.ndarray | None, every: int,
         n_steps: int, fall_height_ratio: float, show_progress: bool, loop: _Loop | None = None
         ) -> tuple[dict[str, np.ndarray], float | None]:
    """The physics loop: the recorded samples (arrays by record key) and the fall time (None: stood)."""
    z0 = float(sim.data.qpos[2])
    rec = _Records(sim, n_steps // every + 1)
    fell_at: float | None = None
    blocks = _TargetBlocks(times, targets, sim.timestep, n_steps, every)
    model, data = sim.model, sim.data
    ctrl = data.ctrl  # a view: rows of control written in place, one mj_step each
    with counter(n_steps + 1, desc="mujoco", enabled=show_progress) as bar:
        for start in range(0, n_steps + 1, every):
            window = blocks.window(start)  # the targets of steps start .. start + every − 1 (≤ n_steps)
            t = start * sim.timestep
            target = window[0] if loop is None else loop.target(start, window[0])
            if rec.add(t, target, window[0]) or data.qpos[2] < fall_height_ratio * z0:
                fell_at = t
                break
            count = max(0, min(every, n_steps - start))
            physics = window[:count]
            if loop is not None:
                for i, row in enumerate(physics):
                    sim.step(target if i == 0 else loop.target(start + i, row))
            elif count and bool((physics == physics[0]).all()):
                sim.step(physics[0], count)  # a held target: one call, the same steps
            else:
                for row in blocks.controls(sim, start)[:count]:
                    ctrl[:] = row
                    mujoco.mj_step(model, data)
            bar.update(len(window))
    return rec.arrays(times, desired), fell_at


class _Records:
    """The recorded samples of one playback, written into arrays allocated once (``size`` samples at most); the
    contact figures (ZMP, soles touching, support margin) are logged raw and computed a chunk of samples at a time
    (:class:`pipeline.robot.sole_contacts.ContactLog`)."""

    def __init__(self, sim: Simulation, size: int) -> None:
        n, nq = sim.robot.n, sim.model.nq
        self.sim, self.count = sim, 0
        self.contacts = ContactLog(sim, size)
        self.qpos = np.empty((size, nq))
        self.rows = {k: np.empty((size, *shape)) for k, shape in (("t", ()), ("u", (n,)), ("d", (n,)),
                                                                    ("com", (3,)))}

    def add(self, t: float, target: np.ndarray, planned: np.ndarray) -> bool:
        """Record the state of the simulation at time ``t`` (synced first), the ``target`` sent and the ``planned``
        one; True when a robot geom other than a sole touches the environment."""
        sim, rows, i = self.sim, self.rows, self.count
        sim.sync()
        other = self.contacts.add()
        self.qpos[i] = sim.data.qpos
        rows["t"][i] = t
        rows["u"][i] = target
        rows["d"][i] = planned
        rows["com"][i] = sim.com()
        self.count = i + 1
        return other

    def arrays(self, times: np.ndarray, desired: np.ndarray | None) -> dict[str, np.ndarray]:
        """The samples recorded so far, by record key (``d``: ``desired`` at the sample times, the planned
        targets without it)."""
        n = self.count
        arr = {k: v[:n].copy() for k, v in self.rows.items()}
        qpos = self.qpos[:n]
        arr["q"], arr["bp"], arr["bq"] = qpos[:, 7:].copy(), qpos[:, :3].copy(), qpos[:, 3:7].copy()
        if desired is not None:
            arr["d"] = interpolate_many(times, desired, arr["t"])
        arr["c"], arr["zmp"], arr["m"] = self.contacts.states()
        arr["soles"] = self.contacts.sole_positions()[:, :, :2]
        return arr


def _stats(robot: Robot, arr: dict[str, np.ndarray], fell_at: float | None, source: str, timestep: float,
           record_rate: float) -> dict[str, Any]:
    """The summary stats of the recorded samples ``arr`` (module docstring)."""

    slip = foot_slip(arr["soles"], arr["c"])
    err = arr["q"] - arr["u"]
    upper = [j for j, name in enumerate(robot.joint_names) if name not in robot.joint_group("legs")]
    margin = arr["m"]
    return {
        "duration_s": float(arr["t"][-1]),
        "fell": fell_at is not None,
        "fall_time_s": fell_at,
        "source": source,
        "timestep_s": timestep,
        "tracking_rms_rad": float(np.sqrt(np.mean(err**2))),
        "tracking_max_rad": float(np.max(np.abs(err))),
        "desired_tracking_rms_rad": float(np.sqrt(np.mean((arr["q"] - arr["d"]) ** 2))),
        "upper_body_tracking_rms_rad": float(np.sqrt(np.mean((arr["q"] - arr["d"])[:, upper] ** 2))),
        "min_support_margin_m": float(np.nanmin(margin)) if np.any(np.isfinite(margin)) else None,
        "zmp_inside_fraction": float(np.mean(np.nan_to_num(margin, nan=-1.0) >= 0.0)),
        "base_height_drift_m": float(arr["bp"][-1, 2] - arr["bp"][0, 2]),
        "foot_slip_max_mm": 1000 * slip[0],
        "foot_slip_mean_mm": 1000 * slip[1],
        "travel_m": travel(arr["bp"]).tolist(),
        "touchdowns": touchdowns(arr["c"], record_rate),
    }


def interpolate(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Linear interpolation of the rows of ``values`` (T, n) at time ``t`` (clamped to the ends)."""
    return interpolate_many(times, values, np.array([t]))[0]


def interpolate_many(times: np.ndarray, values: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """:func:`interpolate` at each time of ``ts`` (K,) at once: (K, n), the same arithmetic row by row."""
    k = np.clip(np.searchsorted(times, ts, side="right") - 1, 0, len(times) - 2)
    span = times[k + 1] - times[k]
    a = np.where(span > 0, np.clip((ts - times[k]) / np.where(span > 0, span, 1.0), 0.0, 1.0), 0.0)[:, None]
    return np.asarray((1 - a) * values[k] + a * values[k + 1])


class _TargetBlocks:
    """The servo targets of physics steps 0 .. ``n_steps``, interpolated a block of steps at a time (all joints
    and steps in one vectorised call; blocks keep the memory of an hour-long hold bounded)."""

    def __init__(self, times: np.ndarray, values: np.ndarray, dt: float, n_steps: int, every: int) -> None:
        self.times, self.values, self.dt, self.n_steps, self.every = times, values, dt, n_steps, every
        self.size = every * max(1, 4096 // every)
        self.start = -self.size
        self.block = np.zeros((0, values.shape[1]))
        self.control_start, self.control = self.start - 1, np.zeros((0, 0))

    def window(self, start: int) -> np.ndarray:
        """Targets (≤ every, n) of steps ``start`` .. ``start + every − 1``, cut at ``n_steps``; ``start`` is a
        multiple of ``every``."""
        if not self.start <= start < self.start + self.size:
            self.start = start
            steps = np.arange(start, min(start + self.size, self.n_steps + 1))
            self.block = interpolate_many(self.times, self.values, steps * self.dt)
        offset = start - self.start
        return self.block[offset: offset + self.every]

    def controls(self, sim: Simulation, start: int) -> np.ndarray:
        """The ``data.ctrl`` rows (:meth:`Simulation.controls`) of the window at ``start`` (after :meth:`window`),
        made for the whole block at once."""
        if self.control_start != self.start:
            self.control_start, self.control = self.start, sim.controls(self.block)
        offset = start - self.start
        return self.control[offset: offset + self.every]
