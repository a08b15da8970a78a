"""The punch plugin's options: the typed ``[learn.env]`` (with its ``zmp_loop``, ``control``, ``motion`` and ``ball``
sub-tables), ``[learn.pgpe]`` and ``[learn.actor_critic]`` tables, each range checked on construction.

Light on purpose: it imports only the standard library, NumPy and :mod:`pipeline.config`, so that listing the
plugins (``synergy plugins``, issue #20) does not pull MuJoCo, Pinocchio or SciPy; the task
(:mod:`plugins.punch.env`), its controller, scene, ZMP loop and training import their options from here.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from pipeline.config import option_error


@dataclass(frozen=True)
class ZmpLoopConfig:
    """The closed ZMP loop of ``com_control = "zmp"`` (``[learn.env.zmp_loop]``)."""

    pole_ratio: float = 2.0
    """The PID's three free closed-loop poles at ``−pole_ratio · ω`` (the fourth is ``−ω``)."""
    zmp_range: float = 0.035
    """[m] the objective ZMP stays within ± this along the line from the start CoM (the support polygon reaches
    −0.05 / +0.055 m)."""
    com_margin: float = 0.005
    """[m] the commanded CoM is clipped to ± (``com_range`` + this): with the objective ZMP saturated the pendulum
    cannot be held, and a kinematic CoM command that follows it walks the robot off its feet."""
    zmp_feedback: float = 1.0
    """k: weight of the measured ZMP error in eq. 4.3 (1: as printed; 0: the pendulum model alone)."""

    def __post_init__(self) -> None:
        for name in ("pole_ratio", "zmp_range"):
            if not getattr(self, name) > 0:
                raise option_error(name, getattr(self, name), "must be > 0")
        for name in ("zmp_feedback", "com_margin"):
            if not getattr(self, name) >= 0:
                raise option_error(name, getattr(self, name), "must be >= 0")


@dataclass(frozen=True)
class PunchMotionConfig:
    """The punch reference motion ``r_ref = p sin(2π f (t − t_a)) + q`` for t ≥ t_a, ``q`` before (ch. 4.5).

    The lengths (p, q, ``hand_drop``) are stated for HOAP-2's arm (shoulder → elbow → hand 0.201 m); the controller
    and the ready pose multiply them by the robot's robot.toml ``[tasks.punch] length_scale`` (its arm over that one;
    1 for HOAP-2)."""

    amplitude: float = -0.03
    """p [m]."""
    bias: float = 0.12
    """q [m]: hand x from the pelvis origin, pelvis frame. The printed 0.21 m (+0.03 = 0.24 m) is out of this
    model's reach (0.167 m with the arm straight ahead); 0.12 keeps the elbow bent at full extension."""
    frequency: float = 1.5
    """f [Hz]."""
    start: float = 3.5
    """t_a [s]."""
    hand_drop: float = 0.04
    """[m] the fist's height below the shoulder in the start pose (pelvis frame)."""

    def __post_init__(self) -> None:
        if not self.frequency > 0:
            raise option_error("frequency", self.frequency, "must be > 0 Hz")
        if not self.start >= 0:
            raise option_error("start", self.start, "must be >= 0 s")

    def reference(self, t: float) -> tuple[float, float]:
        """(r_ref, ṙ_ref) at time t."""
        if t < self.start:
            return self.bias, 0.0
        w = 2.0 * np.pi * self.frequency
        return (self.amplitude * float(np.sin(w * (t - self.start))) + self.bias,
                self.amplitude * w * float(np.cos(w * (t - self.start))))


@dataclass(frozen=True)
class ControlConfig:
    """Gains, costs and limits of the whole-body CoM + punch controller."""

    phi: float = float(np.pi / 3)
    """[rad] the CoM line's angle from the y axis towards the x axis (ch. 4.5.1: π/3)."""
    com_gain: float = 20.0
    """[1/s] K_c of the CoM reference feedback."""
    hand_gain: float = 20.0
    """[1/s] feedback gain of the hand task."""
    com_arm_cost: float = 100.0
    """Cost of the right-arm joints in the CoM controller (1/0.01; the other joints cost 1)."""
    arm_body_cost: float = 3.0
    """Cost of the non-arm joints in the arm controller (the arm joints cost 1)."""
    damping: float = 1e-4
    """Damping of both pseudo-inverses."""
    limit_margin: float = 0.01
    """[rad] joints are kept this far inside their limits."""
    space_posture_gain: float = 0.0
    """[1/s] feature-space mode only: null-space pull towards the demonstration's mean posture (0: none)."""

    def __post_init__(self) -> None:
        for name in ("com_arm_cost", "arm_body_cost"):
            if not getattr(self, name) > 0:
                raise option_error(name, getattr(self, name), "must be > 0 (a cost of the weighted pseudo-inverse)")
        for name in ("com_gain", "hand_gain", "damping", "limit_margin", "space_posture_gain"):
            if not getattr(self, name) >= 0:
                raise option_error(name, getattr(self, name), "must be >= 0")


@dataclass(frozen=True)
class BallConfig:
    """The ball of the punch task (``[learn.env.ball]``)."""

    mass: float = 0.1
    """[kg] (dissertation: 0.1 kg point mass)."""
    radius: float = 0.02
    """[m] contact radius of the sphere."""
    gap: float = 0.0175
    """[m] free distance along x between the fist's most forward point at the start pose and the ball. Not
    printed; chosen so that the baseline punch (CoM held still) gives the dissertation's 0.037 kg·m/s (0.0374 here;
    1 cm, used before, gave 0.0461; 2.5 cm 0.024; from 3 cm the 3 cm punch misses)."""
    timeconst: float = 0.004
    """[s] solref time constant of the ball's contacts (spring stiffness)."""
    dampratio: float = 0.3
    """solref damping ratio of the ball's contacts (< 1: a springy, bouncing contact)."""

    def scaled(self, scale: float) -> BallConfig:
        """The ball for an arm ``scale`` times HOAP-2's: radius and gap × scale, mass × scale³, contact unchanged."""
        return dataclasses.replace(self, mass=self.mass * scale**3, radius=self.radius * scale, gap=self.gap * scale)

    def __post_init__(self) -> None:
        if not self.gap > 0:
            raise option_error("gap", self.gap, "must be > 0 m (the ball must not touch the fist at the start)")
        for name in ("mass", "radius", "timeconst", "dampratio"):
            if not getattr(self, name) > 0:
                raise option_error(name, getattr(self, name), "must be > 0")


@dataclass(frozen=True)
class PunchEnvConfig:
    """The punch task's options (``[learn.env]``), with its parts as sub-tables: ``zmp_loop``, ``control``,
    ``motion`` and ``ball``. Every range is checked on construction (so when a run config is read)."""

    physics_dt: float = 0.0005
    """[s] MuJoCo step (dissertation 0.2 ms; benchmarks/punch.py compares 0.2, 0.5 and 1 ms)."""
    control_dt: float = 0.005
    """[s] kinematic control step (servo target update)."""
    learn_dt: float = 0.05
    """[s] learning step (dissertation 50 ms)."""
    duration: float = 4.2
    """[s] episode length: the punch starts at t_a = 3.5 s and reaches full extension at 4.0 s."""
    max_speed: float = 0.2
    """[m/s] the action is clipped to ± this."""
    speed_filter: float = 0.15
    """[s] ``com_control = "filter"`` only: time constant of a first-order low-pass on the commanded CoM speed
    (0: none). A stand-in for the smoothing the ZMP-based CoM controller of ch. 4.3 gives: a raw 50 ms step in
    speed rocks the robot."""
    zmp_shift: float = 0.0
    """[m] ``com_control = "filter"`` only: when > 0, the CoM speed command is shaped by the linear inverted
    pendulum (eq. 4.7, ``r̈ = ω² (r − p)``) instead of ``speed_filter``: its acceleration is bounded so that the
    cart-table ZMP stays within this distance of the CoM (``|r̈| ≤ ω² zmp_shift``), and it brakes in time to stop
    at the ends of ``com_range`` (``v² ≤ 2 a_max d``)."""
    com_range: float = 0.03
    """[m] the CoM reference stays within ± this along the line (inside the support polygon)."""
    com_control: Literal["filter", "zmp"] = "zmp"
    """How the policy's CoM speed reaches the whole-body controller: ``zmp`` (default, as ch. 4.3 describes it),
    through the closed ZMP loop (the inverted-pendulum PID and the ZMP compensation on the measured ZMP,
    :mod:`plugins.punch.com_loop`); ``filter``, through ``speed_filter`` (or ``zmp_shift``) as an open-loop command
    (the default of punch learner 0.3). ``zmp`` needs the small PGPE exploration of ``[learn.pgpe] sigma``'s default
    (0.01): a large one saturates the objective ZMP and lifts the soles (the 5-seed studies: docs/punch.md)."""
    zmp_loop: ZmpLoopConfig = field(default_factory=ZmpLoopConfig)
    """The closed ZMP loop (``com_control = "zmp"`` only)."""
    after_hit: float = 0.0
    """[s] when > 0, the episode ends this long after the fist first touches the ball once the punch has started
    (t ≥ t_a; an earlier graze by the CoM motion does not count), or at ``duration``, whichever comes first, so
    that every punch's return sums the same number of ball-flight steps: with a fixed end at ``duration`` an
    earlier hit collects more steps of ``(t − 2.5)·|v_ball|`` than a later, stronger one."""
    reward_bias: float = 2.5
    """[s] the 2.5 of eq. 4.26."""
    fall_height_ratio: float = 0.7
    """Fallen when the pelvis sinks below this fraction of its start height."""
    compliance: bool = False
    """Offset each servo target by the static joint torque that holds the controller's configuration on both soles
    over the servo stiffness (:mod:`pipeline.control.servo_compensation`), so the servos reach the kinematic plan
    instead of sagging under the robot's weight (false: the controller's angles are the targets, as in ch. 4.5).
    On for every robot whose robot.toml [tasks.punch] says ``servo_compliance = true``."""
    control: ControlConfig = field(default_factory=ControlConfig)
    """The whole-body CoM + punch controller."""
    motion: PunchMotionConfig = field(default_factory=PunchMotionConfig)
    """The punch reference motion of the hand."""
    ball: BallConfig = field(default_factory=BallConfig)
    """The ball."""

    def __post_init__(self) -> None:
        for name in ("physics_dt", "control_dt", "learn_dt", "duration", "max_speed", "com_range"):
            if not getattr(self, name) > 0:
                raise option_error(name, getattr(self, name), "must be > 0")
        for name in ("speed_filter", "zmp_shift"):
            if not getattr(self, name) >= 0:
                raise option_error(name, getattr(self, name), "must be >= 0 (0: off)")
        if not self.after_hit >= 0:
            raise option_error("after_hit", self.after_hit, "must be >= 0 s (0: run to duration)")
        if not 0 < self.fall_height_ratio < 1:
            raise option_error("fall_height_ratio", self.fall_height_ratio, "must be in (0, 1)")
        for small, big in (("physics_dt", "control_dt"), ("control_dt", "learn_dt")):
            ratio = getattr(self, big) / getattr(self, small)
            if abs(ratio - round(ratio)) > 1e-6:
                raise option_error(big, getattr(self, big), f"must be a whole multiple of {small} = "
                                   f"{getattr(self, small)} (the ratio is {ratio:.4f})")
        if self.com_control not in ("filter", "zmp"):
            raise option_error("com_control", self.com_control, "must be 'filter' or 'zmp'")


@dataclass(frozen=True)
class ActorCriticConfig:
    """The actor-critic of eq. 4.23 (``[learn.actor_critic]``)."""

    actor_rate: float = 3e-6
    """α of θ ← θ + α D_t δ_t."""
    critic_rate: float = 0.05
    """Step size of the critic's TD(0) update."""
    sigma: float = 0.01
    """[m/s] σ of the Gaussian policy (fixed). Larger σ moves the CoM a centimetre by chance before the punch
    (std ≈ σ·√(t·learn_dt)), enough to push the ball early or to miss it."""
    discount: float = 0.95
    """β, the discount of the TD error and the decay of the eligibility trace D."""

    def __post_init__(self) -> None:
        for name in ("actor_rate", "critic_rate", "sigma"):
            if not getattr(self, name) > 0:
                raise option_error(name, getattr(self, name), "must be > 0")
        if not 0 <= self.discount <= 1:
            raise option_error("discount", self.discount, "must be in [0, 1]")


@dataclass(frozen=True)
class PgpeConfig:
    """Symmetric PGPE (``[learn.pgpe]``)."""

    sigma: float = 0.01
    """[m/s] initial std of the perturbation of each policy weight. 0.01 learns through the closed ZMP loop (the
    default ``[learn.env] com_control = "zmp"``); the filter learned with 0.05, which through the loop saturates
    the objective ZMP and lifts the soles (docs/punch.md)."""
    rate: float = 0.1
    """Step size of the mean (the return difference is scaled by the returns' recent std)."""
    sigma_rate: float = 0.05
    """Step size of the perturbation std (0 keeps it fixed)."""
    sigma_update: Literal["log", "additive"] = "log"
    """The std's rule (:mod:`pipeline.learning.pgpe`): ``log`` (default from punch learner 0.5), a step in log s,
    which the noise of single-pair updates does not shrink; ``additive``, Sehnke et al.'s step in s (learner 0.4),
    under which that noise alone halves the median std within 1000 episodes. At the defaults the log rule took 5
    fresh seeds to ×2.3 within 1000-2500 episodes, the additive rule left one of 5 below ×2.3 after 3000
    (docs/punch.md)."""

    def __post_init__(self) -> None:
        if not self.sigma > 0:
            raise option_error("sigma", self.sigma, "must be > 0 m/s (the perturbation's initial std)")
        if not self.rate > 0:
            raise option_error("rate", self.rate, "must be > 0")
        if not self.sigma_rate >= 0:
            raise option_error("sigma_rate", self.sigma_rate, "must be >= 0 (0 keeps the std fixed)")
        if self.sigma_update not in ("log", "additive"):
            raise option_error("sigma_update", self.sigma_update, "must be 'log' or 'additive'")
