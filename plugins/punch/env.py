"""The ball-punching task of ch. 4.5 as an episodic environment: HOAP-2 in MuJoCo, a 0.1 kg ball, 50 ms steps.

One learning step (``learn_dt``, 50 ms) holds the policy's action ``a`` — the CoM speed [m/s] along the line
at φ — and runs ``learn_dt / control_dt`` kinematic control steps (:class:`PunchController`), each followed by
``control_dt / physics_dt`` MuJoCo steps under the position servos. Reward at the end of a step at time t:
``(t − 2.5)·|v_ball|`` (eq. 4.26); −5 and the end of the episode when both soles leave the ground (or the
robot falls: a body other than the soles touches the ground). State ``x = (CoM x normalised, t)`` with the
measured CoM x mapped to (−1, 0): −0.5 at the start, −1 / 0 at ``∓ com_range`` along the line (its x part).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pipeline.control.com_pid import lip_omega
from pipeline.control.servo_compensation import StaticTorques, servo_offsets
from pipeline.robot.model import Robot
from plugins.punch.com_loop import ZmpComLoop
from plugins.punch.contact_pass import ContactPass, Contacts
from plugins.punch.controller import PunchController, SpaceBasis, ready_pose
from plugins.punch.options import PunchEnvConfig
from plugins.punch.punch_arm import punch_arm
from plugins.punch.scene import PunchSimulation, ball_position

Vec = NDArray[np.float64]

JUMP_REWARD = -5.0
HIT_SPEED = 0.01
"""[m/s] the ball counts as hit once it moves faster than this."""


@dataclass
class StepRecord:
    """Samples of one control step (the executor's rollout and the CoM-reference plot use them)."""

    t: list[float] = field(default_factory=list)
    joints: list[Vec] = field(default_factory=list)
    targets: list[Vec] = field(default_factory=list)
    base: list[Vec] = field(default_factory=list)
    com: list[Vec] = field(default_factory=list)
    com_ref: list[Vec] = field(default_factory=list)
    zmp: list[Vec] = field(default_factory=list)
    zmp_line: list[float] = field(default_factory=list)
    """[m] the measured ZMP along the CoM line from the start CoM."""
    zmp_objective: list[float] = field(default_factory=list)
    """[m] the closed ZMP loop's objective ZMP along the line (NaN with ``com_control = "filter"``)."""
    contacts: list[tuple[bool, bool]] = field(default_factory=list)
    margin: list[float] = field(default_factory=list)
    ball_speed: list[float] = field(default_factory=list)
    ball_pos: list[Vec] = field(default_factory=list)

    def zmp_tracking_rms(self, start: float, end: float) -> float:
        """[m] RMS of the measured minus the objective ZMP along the line over ``start < t < end`` (closed ZMP
        loop only; NaN through the filter)."""
        t = np.array(self.t)
        keep = (t > start) & (t < end)
        err = (np.array(self.zmp_line) - np.array(self.zmp_objective))[keep]
        return float(np.sqrt(np.mean(err**2)))


class PunchEnv:
    """The punch task; ``reset()`` → state, ``step(a)`` → (state, reward, done). Deterministic given actions.

    ``space``: resolve the CoM redundancy in this feature space (:class:`PunchController`'s feature mode)
    instead of by the weighted pseudo-inverse.
    """

    def __init__(self, robot: Robot, settings: PunchEnvConfig | None = None, space: SpaceBasis | None = None) -> None:
        self.robot = robot
        self.space = space
        self.settings = s = settings or PunchEnvConfig()
        self.q0 = ready_pose(robot, s.motion)
        self.ball = s.ball.scaled(punch_arm(robot).length_scale)
        """The ball of this robot's scene: ``settings.ball`` scaled by robot.toml [tasks.punch] length_scale."""
        self.ball_start = ball_position(robot, self.q0, self.ball)
        self.sim = PunchSimulation(robot, s.physics_dt, self.ball_start, self.ball)
        self.controller = PunchController(robot, s.control, s.motion, space)
        self.n_physics = round(s.control_dt / s.physics_dt)
        self.n_control = round(s.learn_dt / s.control_dt)
        self.n_steps = round(s.duration / s.learn_dt)
        self.record: StepRecord | None = None
        self.t = 0.0
        self.steps = 0
        self.done = True
        self.speed = 0.0
        self.jumped = False
        self.fell = False
        self.max_ball_speed = 0.0
        self.hit_time: float | None = None
        self.punch_hit_time: float | None = None
        """The first contact of the fist with the ball once the punch has started (t ≥ t_a): touching it, or the
        ball speeding up by more than ``HIT_SPEED`` over its speed at t_a."""
        self._speed_at_punch: float | None = None
        self._z0 = 0.0
        self._com0 = np.zeros(3)
        self._omega2 = 1.0
        self.loop: ZmpComLoop | None = None
        self._torques = StaticTorques(robot) if s.compliance or punch_arm(robot).servo_compliance else None
        self._kp = self.sim.servo_gains()[0]
        self._contact_pass = ContactPass(self.sim)
        self._contacts: Contacts | None = None
        """The contacts after the last block of physics steps (or the reset), read once for the whole loop."""

    def reset(self, record: bool = False) -> Vec:
        self.controller.reset(self.q0)
        self.sim.reset(self.q0, self._servo_targets(self.q0))
        self.t, self.steps, self.done, self.speed = 0.0, 0, False, 0.0
        self.jumped = self.fell = False
        self.max_ball_speed, self.hit_time, self.punch_hit_time = 0.0, None, None
        self._speed_at_punch = None
        self._z0 = float(self.sim.data.qpos[2])
        sole_z = float(min(self.sim.sole_corners(side)[:, 2].min() for side in (0, 1)))
        height = float(self.sim.com()[2]) - sole_z
        self._omega2 = lip_omega(height) ** 2
        self._com0 = self.sim.com()
        s = self.settings
        self.loop = ZmpComLoop(s.zmp_loop, height, s.control_dt, s.com_range) if s.com_control == "zmp" else None
        self._contacts = self._contact_pass.read(zmp=self.loop is not None)
        self.record = StepRecord() if record else None
        if record:
            self._sample(np.array(self.q0[7:]))
        return self.state()

    def state(self) -> Vec:
        """(CoM x normalised to (−1, 0), t)."""
        s = self.settings
        span = 2.0 * s.com_range * max(abs(self.controller.line[0]), 1e-9)
        x = float(np.clip(-0.5 + (self.sim.com()[0] - self._com0[0]) / span, -1.0, 0.0))
        return np.array([x, self.t])

    def step(self, action: float) -> tuple[Vec, float, bool]:
        if self.done:
            raise RuntimeError("PunchEnv.step after the episode ended; call reset()")
        s, ctrl, sim = self.settings, self.controller, self.sim
        goal = float(np.clip(action, -s.max_speed, s.max_speed))
        blend = 1.0 if s.speed_filter <= 0 else 1.0 - float(np.exp(-s.control_dt / s.speed_filter))
        airborne = False
        for _ in range(self.n_control):
            offset = ctrl.line_offset()
            if self.loop is not None:
                self.speed = self._loop_speed(goal)
            elif s.zmp_shift > 0:
                self.speed = self._lip_limited(goal, offset)
            else:
                self.speed += blend * (goal - self.speed)
            speed = self.speed
            # hold the CoM reference inside ± com_range along the line (the ZMP loop holds its own reference)
            if self.loop is None and ((offset >= s.com_range and speed > 0) or (offset <= -s.com_range and speed < 0)):
                speed = self.speed = 0.0
            ctrl.step(self.t, speed, s.control_dt)
            targets = self._servo_targets(ctrl.q)
            sim.step(targets, self.n_physics)
            self.t = round(self.t + s.control_dt, 9)
            contacts = self._contacts = self._contact_pass.read(zmp=self.loop is not None)
            left, right, other = contacts.left, contacts.right, contacts.other
            v = self._ball_speed()
            if self.hit_time is None and (v > HIT_SPEED or contacts.ball_touched):
                self.hit_time = self.t
            if self.t >= s.motion.start and self.punch_hit_time is None:
                if self._speed_at_punch is None:
                    self._speed_at_punch = v
                if contacts.ball_touched or v > self._speed_at_punch + HIT_SPEED:
                    self.punch_hit_time = self.t
            self.max_ball_speed = max(self.max_ball_speed, v)
            if self.record is not None:
                self._sample(targets)
            if not (left or right):
                airborne = self.jumped = True
            if other or sim.data.qpos[2] < s.fall_height_ratio * self._z0:
                airborne = self.fell = True
            if airborne:
                break
        self.steps += 1
        if airborne:
            reward = JUMP_REWARD
            self.done = True
        else:
            reward = (self.t - s.reward_bias) * self._ball_speed()
            self.done = self.steps >= self.n_steps or (s.after_hit > 0 and self.punch_hit_time is not None and
                                                       self.t >= self.punch_hit_time + s.after_hit - 1e-9)
        return self.state(), reward, self.done

    def _servo_targets(self, q: Vec) -> Vec:
        """The servo targets (n,) that hold the configuration ``q`` (nq,): its joint angles, with ``compliance``
        plus the static deflection on both soles (clipped to the joint limits)."""
        joints = np.asarray(q[7:], dtype=float)
        if self._torques is None:
            return joints
        offsets = servo_offsets(self._torques(q, (True, True)), self._kp)
        return np.asarray(np.clip(joints + offsets, self.robot.lower, self.robot.upper))

    def _ball_speed(self) -> float:
        """[m/s] the ball's speed now: ``np.linalg.norm`` of its velocity, as that computes it (√(v·v))."""
        vel = self.sim.ball_vel()
        return math.sqrt(vel.dot(vel))

    def _loop_speed(self, goal: float) -> float:
        """The closed ZMP loop's CoM speed for this control step (``com_control = "zmp"``), from the ZMP measured
        after the last block of physics steps (``Simulation.zmp`` of the live data, as :class:`ContactPass` reads
        it)."""
        assert self.loop is not None and self._contacts is not None
        zmp = self._contacts.zmp
        finite = math.isfinite(zmp[0]) and math.isfinite(zmp[1])
        along = float(self.controller.line[:2] @ (zmp - self._com0[:2])) if finite else None
        return self.loop.step(goal, along)

    def _lip_limited(self, goal: float, offset: float) -> float:
        """The next CoM speed towards ``goal`` under the inverted-pendulum ZMP bound (``PunchEnvConfig.zmp_shift``)."""
        s = self.settings
        a_max = self._omega2 * s.zmp_shift
        room_ahead, room_behind = max(s.com_range - offset, 0.0), max(s.com_range + offset, 0.0)
        goal = float(np.clip(goal, -np.sqrt(2 * a_max * room_behind), np.sqrt(2 * a_max * room_ahead)))
        return self.speed + float(np.clip(goal - self.speed, -a_max * s.control_dt, a_max * s.control_dt))

    @property
    def ball_momentum(self) -> float:
        """[kg·m/s] ball mass × the largest ball speed so far."""
        return self.ball.mass * self.max_ball_speed

    def _sample(self, targets: Vec) -> None:
        rec = self.record
        assert rec is not None
        # mj_step leaves positions, CoM and contact forces one step behind qpos. Log them synced, from a copy: the
        # live data must stay as it is, because the state (CoM x) is read from it.
        with self.sim.synced_copy():
            self._read_sample(rec, targets)

    def _read_sample(self, rec: StepRecord, targets: Vec) -> None:
        sim = self.sim
        contact = sim.contact_state()
        rec.t.append(self.t)
        rec.joints.append(sim.joint_pos())
        rec.targets.append(np.array(targets))
        rec.base.append(np.array(sim.data.qpos[:7]))
        rec.com.append(sim.com())
        rec.com_ref.append(self.controller.com_ref.copy())
        rec.zmp.append(np.array(contact.zmp))
        rec.zmp_line.append(float(self.controller.line[:2] @ (contact.zmp - self._com0[:2])))
        rec.zmp_objective.append(np.nan if self.loop is None else self.loop.objective)
        rec.contacts.append((contact.left, contact.right))
        rec.margin.append(float(contact.margin))
        rec.ball_speed.append(float(np.linalg.norm(sim.ball_vel())))
        rec.ball_pos.append(sim.ball_pos())


def run_episode(env: PunchEnv, actions: Any, record: bool = False) -> float:
    """Run one episode with ``actions(state) -> float``; returns the return."""
    x = env.reset(record=record)
    total = 0.0
    while not env.done:
        x, r, _ = env.step(float(actions(x)))
        total += r
    return total
