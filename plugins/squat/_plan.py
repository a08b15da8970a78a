"""The squat as kinematic task-space control, in a feature space (eq. 5.7–5.8) or in joint space (eq. 5.5).

Every control step (``rate`` Hz) with the squat task x = [CoM − right sole, CoM − left sole, Euler angles of
both soles] (12,) and its Jacobian J over the joints with the base held still (eq. 5.4):

* reference: the CoM is lowered above both soles by ``d(t) = D (1 − cos 2πs)/2`` over the squat, s = (t −
  t_hold)/T in [0, 1]; the horizontal CoM offsets and the sole angles keep their start values, so with the
  base still the sole rows keep both soles fixed relative to each other and level;
* ``ẋ_d = ẋ_o + K (x_o − x)`` (the dissertation's K (x_o − x) plus the reference velocity as feed-forward);
* feature space: ``ẏ = J_f⁺ ẋ_d + (I − J_f⁺ J_f) ξ``, ``q̇ = W ẏ`` with J_f = J W. The null-space term
  ``ξ = k_ξ (y_ref − y)`` pulls the feature coordinates ``y = W⁺ (q − offset)`` towards
  ``y_ref = (1 − p) y_start``, p = (1 − cos 2πs)/2 the squat phase: towards the start posture while standing
  and towards the demonstration's mean posture (y = 0, the basis offset) at the bottom of the squat; given
  ``posture`` (phase -> joint angles, :mod:`plugins.squat._posture`) instead ``y_ref = W⁺ (posture(p) − offset)``;
* joint space (``basis=None``): ``q̇ = J⁺ ẋ_d``, the minimum-norm solution (Fig. 5.3), no null-space term;
* joint limits, in both modes alike, a constraint of higher priority than the task, on the range shrunk by
  ``limit_margin``. A joint may move towards a limit only as fast as it can still stop there by braking at
  ``limit_deceleration`` a (the executor's default 2 rad/s²): ``|q̇| ≤ √(2 a d)`` at distance d (for the
  discrete step ``v dt + v²/2a ≤ d``, :func:`_stoppable`), so a joint brakes ahead of its limit and reaches it
  with zero rate; ``limit_gain`` k > 0 adds ``|q̇| ≤ k d`` (an exponential approach, time constant 1/k); a
  joint outside the range may only move back in. A joint the task step would take past its bound gets the bound
  as its rate (``W_bounded ẏ = b``) while the others carry the task, and the step is re-solved: the joints already
  at a limit (bound 0) that the step pushes out are held all at once, else only the joint furthest past its bound
  is bounded before the next re-solve (as the SNS method saturates the most critical joint first: bounding every
  joint the unbounded step overshoots at once binds joints the re-solved step would not need: on G1 at 2 rad/s²
  it cascaded to 23 of 29 joints and a 14 mm plan CoM error). The hand-over to the other joints is thereby spread
  over the braking time v/a instead of one step (G1's ankles reach their dorsiflexion limit, -0.87 rad, near the
  bottom of the squat at 0.48 rad/s: stopped in one step the arms and waist took over at up to 24 rad/s, about
  4900 rad/s² in the plan, and the feet slid 18 mm; braking at 2 rad/s², 3.2 rad/s and 1.2 mm). With both 0 a
  joint the step would take (further) out of the range is held still at once (``W_locked ẏ = 0``; the behaviour
  before the braking);
* joint rates: when a step would move a joint faster than its ``max_rate`` (the executor passes robot.toml
  ``[limits]`` velocity, per joint: ``Robot.velocity_limits``) the step is re-solved with the pseudo-inverse's
  damping doubled (from at least :data:`RATE_DAMPING_START`, up to :data:`RATE_DAMPING_MAX`), trading task
  tracking for rates the servos can follow; an ill-conditioned J W (a feature basis that reaches a task direction
  only through large waist and arm motion) otherwise plans hundreds of rad/s;
* the base keeps its orientation; after each step it is translated so that the soles' midpoint stays where it
  started (the task is translation invariant, so this only removes the drift of the whole robot).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.control.pseudo_inverse import damped_pinv

if TYPE_CHECKING:  # both pull Pinocchio and MuJoCo; annotations only
    from pipeline.control.feature_space import TaskState
    from pipeline.robot.model import Robot

Vec = NDArray[np.float64]

RATE_DAMPING_START = 1e-3
"""Damping of the first re-solve of a step whose joint rates exceed ``max_rate``."""
RATE_DAMPING_MAX = 1.0
"""The damping is not raised beyond this (the step is then taken as it is)."""


@dataclass(frozen=True)
class SquatPlan:
    """A planned squat, sampled at the control rate."""

    time: Vec
    """(T,) [s]"""
    q: Vec
    """(T, nq) Pinocchio configurations (base position, quaternion x y z w, joints)."""
    x: Vec
    """(T, m) task values reached."""
    x_ref: Vec
    """(T, m) task reference."""
    depth_ref: Vec
    """(T,) [m] commanded CoM lowering."""
    locked: NDArray[np.int64]
    """(T,) number of joints held at their limits in that step."""


@dataclass(frozen=True)
class SquatProfile:
    """Timing and depth of the reference."""

    depth: float
    """[m] CoM lowering at the bottom."""
    hold_start: float
    """[s] standing still before the squat."""
    duration: float
    """[s] down and up."""
    hold_end: float
    """[s] standing still after it."""

    @property
    def total(self) -> float:
        return self.hold_start + self.duration + self.hold_end

    def phase(self, t: float) -> float:
        """s in [0, 1] over the squat."""
        return float(np.clip((t - self.hold_start) / self.duration, 0.0, 1.0))

    def lowering(self, t: float) -> tuple[float, float, float]:
        """Depth d [m], its rate [m/s] and the squat phase p = (1 − cos 2πs)/2 in [0, 1] at time t."""
        s = self.phase(t)
        inside = 0.0 < (t - self.hold_start) < self.duration
        rate = self.depth * np.pi / self.duration * np.sin(2 * np.pi * s) if inside else 0.0
        p = (1 - np.cos(2 * np.pi * s)) / 2
        return self.depth * p, float(rate), float(p)


def plan_squat(robot: Robot, task: Callable[[Robot, ArrayLike], TaskState], q0: ArrayLike, profile: SquatProfile,
               basis: ArrayLike | None = None, offset: ArrayLike | None = None, *, rate: float = 200.0,
               gain: float = 10.0, xi_gain: float = 0.0, damping: float = 1e-4,
               limit_margin: float = 0.02, limit_gain: float = 0.0, limit_deceleration: float = 0.0,
               max_rate: ArrayLike = np.inf, posture: Callable[[float], Vec] | None = None) -> SquatPlan:
    """Integrate the squat from ``q0`` (see the module docstring); ``basis`` (n, M) None for joint space;
    ``limit_deceleration`` [rad/s²] the braking ahead of a limit and ``limit_gain`` [1/s] the linear approach
    bound (both 0: a joint is held still at its limit); ``max_rate`` [rad/s] one bound for every joint or (n,) one
    per joint; ``posture`` the null-space target's joint angles (n,) at squat phase p (None: the mean-posture rule)."""
    q = np.array(q0, dtype=float)
    w = np.eye(robot.n) if basis is None else np.asarray(basis, dtype=float)
    w_pinv = np.linalg.pinv(w)
    off = np.zeros(robot.n) if offset is None else np.asarray(offset, dtype=float)
    use_xi = basis is not None and xi_gain > 0
    lower, upper = robot.lower + limit_margin, robot.upper - limit_margin
    rate_limit = np.broadcast_to(np.asarray(max_rate, dtype=float), (robot.n,))
    frames = [robot.keypoint_frame(k) for k in ("right_foot", "left_foot")]
    anchor = _sole_midpoint(robot, frames, q)
    x0 = task(robot, q).x
    vertical = np.zeros_like(x0)
    vertical[[2, 5]] = 1.0  # the CoM z rows above the right and the left sole
    y_start = w_pinv @ (q[7:] - off)
    dt = 1.0 / rate
    times = np.arange(round(profile.total * rate) + 1, dtype=float) * dt
    out: dict[str, list[Vec]] = {"q": [], "x": [], "x_ref": [], "d": [], "locked": []}
    for k, t in enumerate(times):
        depth, depth_rate, phase = profile.lowering(t)
        x_ref = x0 - depth * vertical
        state = task(robot, q)
        out["q"].append(q.copy())
        out["x"].append(state.x)
        out["x_ref"].append(x_ref)
        out["d"].append(np.array(depth))
        if k == len(times) - 1:
            out["locked"].append(np.array(0))
            break
        xd = -depth_rate * vertical + gain * (x_ref - state.x)
        y_ref = (1 - phase) * y_start if posture is None else w_pinv @ (posture(phase) - off)
        xi = xi_gain * (y_ref - w_pinv @ (q[7:] - off)) if use_xi else None
        limits = _Limits(lower, upper, dt, limit_gain, limit_deceleration)
        qd, n_locked = _rates(state.joint_jacobian, w, xd, xi, q[7:], limits, damping)
        damped = damping
        while np.any(np.abs(qd) > rate_limit) and damped < RATE_DAMPING_MAX:
            damped = max(2 * damped, RATE_DAMPING_START)
            qd, n_locked = _rates(state.joint_jacobian, w, xd, xi, q[7:], limits, damped)
        out["locked"].append(np.array(n_locked))
        q = robot.integrate(q, np.concatenate([np.zeros(6), qd * dt]))
        q[:3] += anchor - _sole_midpoint(robot, frames, q)
    return SquatPlan(time=times, q=np.array(out["q"]), x=np.array(out["x"]), x_ref=np.array(out["x_ref"]),
                     depth_ref=np.array(out["d"]), locked=np.array(out["locked"], dtype=np.int64))


@dataclass(frozen=True)
class _Limits:
    """The joint range (shrunk by the margin), the step, the approach gain and the braking of :func:`_rates`."""

    lower: Vec
    upper: Vec
    dt: float
    gain: float
    deceleration: float = 0.0

    @property
    def braking(self) -> bool:
        """Whether the rates are bounded ahead of the limits (else a joint is held still at them)."""
        return self.gain > 0 or self.deceleration > 0

    def bounds(self, joints: Vec) -> tuple[Vec, Vec]:
        """(lowest, highest) rate each joint may take this step (:attr:`braking`; a joint outside may only move
        in)."""
        room_low, room_high = np.maximum(joints - self.lower, 0.0), np.maximum(self.upper - joints, 0.0)
        low, high = np.full(len(joints), -np.inf), np.full(len(joints), np.inf)
        if self.gain > 0:
            low, high = -self.gain * room_low, self.gain * room_high
        if self.deceleration > 0:
            low = np.maximum(low, -_stoppable(room_low, self.deceleration, self.dt))
            high = np.minimum(high, _stoppable(room_high, self.deceleration, self.dt))
        return low, high


def _stoppable(room: Vec, deceleration: float, dt: float) -> Vec:
    """The highest rate v [rad/s] from which a joint ``room`` [rad] from its limit still stops there: one step
    of ``dt`` at v, then braking at ``deceleration`` [rad/s²] (``v dt + v²/2a = room``; about √(2 a room) far from the
    limit, room/dt within a dt² of it)."""
    a_dt = deceleration * dt
    return np.asarray(-a_dt + np.sqrt(a_dt**2 + 2 * deceleration * room))


def _rates(jac: Vec, w: Vec, xd: Vec, xi: Vec | None, joints: Vec, limits: _Limits,
           damping: float) -> tuple[Vec, int]:
    """Joint rates (n,) from eq. 5.7–5.8 under the joint limits (module docstring), and how many joints the limits
    bound (braking) or hold still (no braking)."""
    jf = jac @ w
    dims = w.shape[1]
    bounded = np.zeros(len(joints), dtype=bool)
    target = np.zeros(len(joints))  # the rate of each bounded joint
    low, high = limits.bounds(joints) if limits.braking else (None, None)
    for _ in range(len(joints) + 1):
        s = w[bounded]
        if s.shape[0]:  # W_bounded ẏ = b first
            s_pinv = damped_pinv(s)
            proj, y0 = np.eye(dims) - s_pinv @ s, s_pinv @ target[bounded]
        else:
            proj, y0 = np.eye(dims), np.zeros(dims)
        yd = y0 + proj @ (damped_pinv(jf @ proj, damping) @ (xd - jf @ y0))
        if xi is not None:
            stacked = np.vstack([s, jf])
            yd = yd + xi - damped_pinv(stacked) @ (stacked @ xi)
        qd = w @ yd
        if low is not None and high is not None:
            under, over = ~bounded & (qd < low - 1e-12), ~bounded & (qd > high + 1e-12)
            target[under], target[over] = low[under], high[over]
            stopped = (under & (low == 0)) | (over & (high == 0))  # at a limit: held at once
            excess = np.where(under, low - qd, 0.0) + np.where(over, qd - high, 0.0)
            leaving = stopped.copy()
            if not stopped.any() and excess.max() > 0:  # else the joint furthest past its bound first
                leaving[int(np.argmax(excess))] = True
        else:
            nxt = joints + qd * limits.dt
            leaving = ~bounded & (((nxt < limits.lower) & (qd < 0)) | ((nxt > limits.upper) & (qd > 0)))
        if not leaving.any():
            break
        bounded = bounded | leaving
    return np.asarray(qd), int(bounded.sum())


def _sole_midpoint(robot: Robot, frames: list[str], q: Vec) -> Vec:
    return np.mean([robot.frame_placement(f, q)[0] for f in frames], axis=0)
