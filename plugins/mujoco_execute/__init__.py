"""``mujoco`` executor: plays a RobotTrajectory (or holds a named pose) on the robot in MuJoCo.

The robot's position servos track the joint targets (linearly interpolated between trajectory frames;
:mod:`pipeline.robot.playback`); the floating base is free. With ``balance = "off"`` (the default) balance is
up to the motion; with ``balance = "zmp"`` the trajectory is first re-planned offline so that its cart-table
ZMP stays inside the support polygon shrunk by ``[execute.zmp] margin`` (:mod:`pipeline.planning.balance`), with its
first and last frame held for ``lead_in`` seconds so the robot starts and ends at rest; with
``balance = "footsteps"`` the walk is regenerated from the trajectory's footsteps
(:mod:`pipeline.planning.footstep_plan`; options in ``[execute.footsteps]``), at rest for ``lead_in`` at
either end, and played with a feedback on the CoM (:mod:`pipeline.planning.com_feedback`,
``footsteps.feedback_gain``) and one on the leg joints where their servos are soft
(:mod:`pipeline.planning.leg_stiffness`, ``footsteps.leg_stiffness``); ``footsteps.upper_body``,
``footsteps.step_scale`` and ``footsteps.toe_out`` are decided from the plan's dynamic feasibility by default
(:mod:`pipeline.planning.footstep_auto`); ``time_scale`` (or
``time_scaling = "froude"``, dynamic similarity ``t_robot = t_demo · sqrt(robot/human root ratio)``) retimes
it first (:mod:`plugins.mujoco_execute._motion`). ``mode = "kinematic"`` sets each frame's pose instead
(:mod:`plugins.mujoco_execute._kinematic_replay`). The Rollout records joints, CoM, ZMP from the sole contact
forces, the support margin, contacts and falls; its stats add foot slip and the distance travelled against the
trajectory's own.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, ClassVar, Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureSpace, Policy, RobotTrajectory, Rollout
from pipeline.config import option_error
from pipeline.errors import InputError
from pipeline.option_checks import check_ranges
from pipeline.stages import Executor, StageContext

if TYPE_CHECKING:  # MuJoCo, Pinocchio and SciPy on first use (listing the plugins imports none of them)
    from pipeline.robot.model import Robot
    from pipeline.robot.playback import PlaybackConfig

MAX_HOLD_DURATION = 3600.0
"""[s] the longest a held pose is simulated (a config asking for more is refused when it is parsed)."""


@dataclass(frozen=True)
class FootstepConfig:
    """``[execute.footsteps]``: the walk regenerated from the trajectory's footsteps (balance = "footsteps";
    :func:`pipeline.planning.footstep_plan.plan_footsteps`)."""

    clearance: float = 0.025
    """[m] swing sole's peak height."""
    step_scale: float | Literal["auto"] = "auto"
    """Step lengths along the walking direction relative to the trajectory's; "auto": the largest of 0.5, 0.45, ...,
    0.3 whose plan is dynamically feasible (its multibody ZMP inside the stance sole in 90 % of the single-support
    frames; else the one closest to it), reported as ``step_scale`` in the plan's stats
    (:mod:`pipeline.planning.footstep_auto`)."""
    toe_out: float | Literal["auto"] = "auto"
    """The share of the demonstration's toe-out kept, each sole's yaw about the walking direction scaled by it (1: as
    retargeted; 0: every sole along the walk; :func:`pipeline.planning.footstep_plan.turn_steps`); "auto": 1, and
    when no plan passes the feasibility check (as for step_scale) the plan at the chosen step scale is made again
    with 0 and kept if it passes (G1's PiG walk; ``toe_out`` in the stats)."""
    com_drop: float | None = None
    """[m] CoM height below the stand pose's (unset: 10.8 % of the stand pose's CoM height, 29.8 mm on HOAP-2
    and 74.5 mm on G1; :data:`pipeline.planning.footstep_plan.COM_DROP_FRACTION`)."""
    toe_off: float = 0.0
    """[rad] heel-up pitch of the rear sole at lift-off (0: flat feet throughout)."""
    min_double_support: float = 0.1
    """[s] shortest double support (shorter ones and flight phases are widened)."""
    feedback_gain: float = 1.5
    """CoM feedback while the walk plays: the CoM is moved back by this many times its measured error relative to
    the stance soles, position plus half the velocity over sqrt(g / CoM height) (dimensionless;
    :mod:`pipeline.planning.com_feedback`); 0 plays the plan open loop."""
    upper_body: Literal["auto", "demo", "hold"] = "auto"
    """demo: the waist and arms play the trajectory's angles; hold: they hold the stand pose; auto: demo where that
    plan is dynamically feasible (as for step_scale), else their motion about the stand pose scaled by 0.75, 0.5 or
    0.25 (the largest feasible; ``upper_body_scale`` in the stats), else hold (HOAP-2 keeps the demonstration's)."""
    leg_stiffness: float | Literal["auto"] = "auto"
    """A feedback on the measured leg joint angles makes each leg joint at least this many times as stiff as the
    single-support pendulum, mass · g · CoM height (:mod:`pipeline.planning.leg_stiffness`; 0: off, the servos as
    they are); "auto": the leg joints softer than 3 times the pendulum are made 8 times as stiff, the others left as
    they are (HOAP-2: none boosted; G1: all, its servos are 0.75-2 times)."""

    def __post_init__(self) -> None:
        if not 0 <= self.clearance < 0.1:
            raise option_error("clearance", self.clearance, "must be in [0, 0.1) m")
        if self.com_drop is not None and not self.com_drop >= 0:
            raise option_error("com_drop", self.com_drop, "must be >= 0")
        for key in ("step_scale", "leg_stiffness", "toe_out"):
            if isinstance(getattr(self, key), str) and getattr(self, key) != "auto":
                raise option_error(key, getattr(self, key), "must be a number or \"auto\" (the default)")
        check_ranges(self, nonnegative=("toe_off", "min_double_support", "feedback_gain")
                     + (("leg_stiffness",) if self.leg_stiffness != "auto" else ()),
                     fraction=("step_scale",) if self.step_scale != "auto" else ())
        if self.toe_out != "auto" and not 0 <= self.toe_out <= 1:  # NaN too
            raise option_error("toe_out", self.toe_out, "must be in [0, 1] (1: the demonstration's toe-out, 0: the "
                               "soles along the walk) or \"auto\" (the default)")
        if not math.isfinite(self.feedback_gain):  # inf * a zero error component would send NaN servo targets
            raise option_error("feedback_gain", self.feedback_gain, "must be finite (1.5 by default, 0: open loop)")
        if self.leg_stiffness != "auto" and not math.isfinite(self.leg_stiffness):
            raise option_error("leg_stiffness", self.leg_stiffness, "must be finite (\"auto\" by default, 0: off)")
        if self.upper_body not in ("auto", "demo", "hold"):
            raise option_error("upper_body", self.upper_body, "must be \"auto\", \"demo\" or \"hold\"")


@dataclass(frozen=True)
class ZmpConfig:
    """``[execute.zmp]``: the offline ZMP re-plan (balance = "zmp"; :func:`pipeline.planning.balance.plan_balance`)."""

    margin: float = 0.02
    """[m] the reference ZMP keeps this far inside every sole edge."""

    def __post_init__(self) -> None:
        check_ranges(self, nonnegative=("margin",))


@dataclass(frozen=True)
class MujocoExecutorConfig:
    mode: Literal["dynamic", "kinematic"] = "dynamic"
    """dynamic: physics under position servos; kinematic: set each frame's pose and check the feet."""
    hold_pose: str = "stand"
    """Named pose (robot.toml [poses]) held when the stage gets no trajectory."""
    duration: float = 10.0
    """[s] how long a held pose is simulated."""
    timestep: float = 0.001
    """[s] physics step."""
    record_rate: float = 100.0
    """[Hz] rate at which the rollout is recorded."""
    fall_height_ratio: float = 0.7
    """The robot has fallen when its base is below this fraction of its start height."""
    plot: bool = True
    """Write com_zmp.png beside the artifact."""
    balance: Literal["off", "zmp", "footsteps"] = "off"
    """off: play the joint targets as given; zmp: re-plan the CoM offline so the cart-table ZMP stays inside the
    shrunk support polygon (trajectories only; the default stays off because the hardware bridge's preflight
    and the squat executor must simulate exactly what they stream); footsteps: regenerate the walk from the
    trajectory's footsteps (flat soles unless footsteps.toe_off, ZMP preview control of the CoM, whole-body IK;
    :mod:`pipeline.planning.footstep_plan`), the waist and arms from the trajectory or held (footsteps.upper_body)."""
    lead_in: float = 0.5
    """[s] balance = "zmp" / "footsteps": at rest on the first and the last frame this long."""
    time_scaling: Literal["fixed", "froude"] = "fixed"
    """fixed: t_robot = time_scale · t_demo; froude: t_robot = t_demo · sqrt(root_ratio) from the retarget report."""
    time_scale: float = 1.0
    """t_robot / t_demo with time_scaling = "fixed" (2 plays twice as slowly)."""
    footsteps: FootstepConfig = field(default_factory=FootstepConfig)
    """balance = "footsteps": the footstep plan (``[execute.footsteps]``)."""
    zmp: ZmpConfig = field(default_factory=ZmpConfig)
    """balance = "zmp": the ZMP re-plan (``[execute.zmp]``)."""

    moved_options: ClassVar[dict[str, str]] = {
        "step_clearance": "footsteps.clearance", "step_scale": "footsteps.step_scale",
        "com_drop": "footsteps.com_drop", "toe_off": "footsteps.toe_off",
        "min_double_support": "footsteps.min_double_support", "zmp_margin": "zmp.margin"}
    """Keys of the flat table before the sub-tables (issue #21): refused with their new place."""

    def __post_init__(self) -> None:
        if not 0.0 < self.duration <= MAX_HOLD_DURATION:
            raise ValueError(f"duration = {self.duration} s is outside (0, {MAX_HOLD_DURATION:g}] s; a held pose is "
                             "simulated for at most an hour, set a shorter duration")
        check_ranges(self, positive=("timestep", "record_rate", "time_scale"), nonnegative=("lead_in",),
                     fraction=("fall_height_ratio",))


class MujocoExecutor(Executor):
    """Play a trajectory or hold a pose in MuJoCo under position servos; report CoM, ZMP, falls."""

    name = "mujoco"
    version = "0.3.0"
    notable_defaults = ("mode", "balance")
    Config = MujocoExecutorConfig
    config: MujocoExecutorConfig

    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout:
        """Hold ``[execute] hold_pose`` (no item) or play the trajectory ``item`` (module docstring)."""
        self._refuse(item)
        if item is None:
            return self._plotted(self._hold(ctx), ctx)
        from pipeline.robot.limits import check_joint_limits

        assert isinstance(item, RobotTrajectory)
        robot = ctx.robot
        _check_robot(item, robot)
        check_joint_limits(item.joint_pos, robot)
        if self.config.mode == "kinematic":
            from plugins.mujoco_execute._kinematic_replay import replay_kinematic

            return self._plotted(replay_kinematic(item, robot), ctx)
        return self._plotted(self._play(item, ctx), ctx)

    def _refuse(self, item: object) -> None:
        """Raise InputError for an input this executor does not play (its config was checked when it was read)."""
        if isinstance(item, FeatureSpace):
            raise InputError("the mujoco executor plays trajectories; a feature space runs with a task executor "
                             "such as `squat`")
        if isinstance(item, Policy):
            raise InputError(f"the mujoco executor {self.version} plays RobotTrajectory artifacts and named "
                             f"poses; running a {item.task!r} policy needs that task's executor",
                             task=item.task)

    def _playback(self) -> PlaybackConfig:
        from pipeline.robot.playback import PlaybackConfig

        cfg = self.config
        return PlaybackConfig(timestep=cfg.timestep, record_rate=cfg.record_rate,
                              fall_height_ratio=cfg.fall_height_ratio)

    def _hold(self, ctx: StageContext) -> Rollout:
        """The named pose held for ``duration`` under the servos."""
        from pipeline.robot.playback import play
        from pipeline.robot.simulation import Simulation

        cfg, robot = self.config, ctx.robot
        q0 = robot.pose_q(cfg.hold_pose)
        targets = np.repeat(robot.split_q(q0)[2][None], 2, axis=0)
        rollout = play(Simulation(robot, cfg.timestep), q0, np.array([0.0, cfg.duration]), targets,
                       self._playback(), source="pose:" + cfg.hold_pose, show_progress=ctx.show_progress)
        return _with_stats(rollout, {"balance": "off"})

    def _play(self, item: RobotTrajectory, ctx: StageContext) -> Rollout:
        """``item`` retimed and balanced as configured (:func:`plugins.mujoco_execute._motion.plan_motion`),
        played under the servos."""
        from pipeline.robot.playback import play
        from pipeline.robot.simulation import Simulation
        from plugins.mujoco_execute._motion import plan_motion

        robot = ctx.robot
        sim = Simulation(robot, self.config.timestep)
        motion = plan_motion(self.config, robot, item, sim.servo_gains()[0])
        played = motion.trajectory
        start = played.joint_pos[0] if motion.desired is None else motion.desired[0]
        q0 = robot.q(played.base_pos[0], played.base_quat[0], start)
        rollout = play(sim, q0, np.arange(played.n_frames) / played.rate, np.asarray(played.joint_pos),
                       self._playback(), desired=motion.desired, show_progress=ctx.show_progress,
                       feedback=motion.feedback)
        extra = {} if motion.feedback is None else motion.feedback.stats()
        return _with_stats(rollout, {**motion.stats, **extra})

    def _plotted(self, rollout: Rollout, ctx: StageContext) -> Rollout:
        path = ctx.extra_path("com_zmp.png") if self.config.plot else None
        if path is not None:
            from pipeline.plots import plot_rollout

            plot_rollout(rollout, path)
        return rollout


def _check_robot(traj: RobotTrajectory, robot: Robot) -> None:
    """Refuse a trajectory made for another robot (or another joint order)."""
    if traj.robot != robot.name or tuple(traj.joint_names) != robot.joint_names:
        raise InputError(f"trajectory is for robot {traj.robot!r} with joints {traj.joint_names[:3]}..., "
                         f"the run's robot is {robot.name!r}; set [run] robot = {traj.robot!r}", robot=traj.robot)


def _with_stats(rollout: Rollout, extra: dict[str, object]) -> Rollout:
    return dataclasses.replace(rollout, summary_stats={**rollout.summary_stats, **extra})


@hookimpl
def synergy_executors() -> list[type[Executor]]:
    return [MujocoExecutor]
