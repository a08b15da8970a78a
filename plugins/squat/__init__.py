"""``squat`` executor: the squat of dissertation 5.3–5.4 in a feature space (Fig. 5.4) or in joint space (Fig. 5.3).

From the robot's ``start_pose`` the squat task x = [CoM − right sole, CoM − left sole, right sole Euler angles,
left sole Euler angles] is driven kinematically on the Pinocchio model (:mod:`plugins.squat._plan`): the CoM is
lowered by ``depth`` × its standing height above the soles and raised again along a cosine, the soles held
still by their task rows. ``mode = "feature"`` solves eq. 5.7–5.8 in the FeatureSpace's W_M, with the gain
``xi_gain`` of the robot's robot.toml ``[tasks.squat]`` by default, else ξ = 0 (the feature space alone, eq. 5.7: the
dissertation's claim measured as printed; HOAP-2 and kid; :mod:`plugins.squat._xi_gain`); ``xi_gain > 0`` (G1's
robot.toml: 5) adds the null-space term ξ, by default pulling the posture towards the demonstration's at the same
squat depth when a ``demonstration`` is given (:mod:`plugins.squat._posture`; ``xi_target``); ``mode = "joint"``
takes the minimum-norm joint-space solution ``J⁺ ẋ_d``.
The planned joint angles (plus, with ``compliance``, the servo deflection that holds them against gravity) are then
played as position-servo targets in MuJoCo (:mod:`pipeline.robot.playback`, as the ``mujoco`` executor plays a
trajectory; free floating base), and the Rollout
reports CoM lowering, return, falls, sole motion, the ZMP margin and, given the retarget artifact of the
demonstration, how well the joint pattern matches it and each joint group's range of motion against the
demonstration's (``rom_<group>_rad``, ``rom_<group>_demo_rad``, ``rom_<group>_ratio``; :mod:`plugins.squat._groups`).
With M = n features (the default selection on the shared squat) and ξ = 0 the feature-space squat is the
minimum-norm one: W is then an orthonormal basis of joint space and ``W (J W)⁺ = J⁺``; the arms, in the task's null
space, then hardly move (what the pull, ``xi_gain = 5``, changes). With M close to n the
squat differs from the minimum-norm one only where the basis misses a direction the task rows need (a leg motion
the human never made, to hold the soles): the plan then reaches it through features coupling it to large waist
and arm motion, the feature Jacobian J W turns ill-conditioned and the planned joint rates soar
(``plan_joint_rate_max_rad_s``), with joints driven into their limits (``plan_joints_at_limit_max``); the plan
damps such steps down to each joint's ``[limits]`` velocity (``plan_joint_rate_over_limit_max``: the peak of
rate over limit, at most 1). Joints brake ahead of their limits (``limit_deceleration``), so a joint reaching
one hands its share of the task to the others gradually, not in one step. The selector's completion
(``select_manipulability``, on by default) appends such missing directions to the space, so its squat is then
close to the minimum-norm one.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureSpace, Policy, RobotTrajectory, Rollout
from pipeline.config import option_error
from pipeline.errors import InputError
from pipeline.option_checks import check_ranges
from pipeline.stages import Executor, StageContext
from pipeline.store import load_artifact
from plugins.squat._compare import (
    com_height_above_soles,
    depth_profile,
    first_feature_correlation,
    pattern_correlation,
    sole_positions,
)
from plugins.squat._groups import group_ranges, joint_groups
from plugins.squat._plan import SquatPlan, SquatProfile, plan_squat
from plugins.squat._posture import demonstration_posture
from plugins.squat._xi_gain import squat_xi_gain

if TYPE_CHECKING:  # the model pulls Pinocchio and MuJoCo
    from pipeline.robot.model import Robot


@dataclass(frozen=True)
class SquatExecutorConfig:
    mode: Literal["feature", "joint"] = "feature"
    """feature: eq. 5.7–5.8 in the feature space (Fig. 5.4); joint: minimum-norm J⁺ (Fig. 5.3)."""
    depth: float = 0.3
    """CoM lowering at the bottom, as a fraction of the standing CoM height above the soles."""
    hold_start: float = 0.5
    """[s] standing before the squat."""
    duration: float = 4.0
    """[s] down and up (one cosine period)."""
    hold_end: float = 1.0
    """[s] standing after it."""
    control_rate: float = 200.0
    """[Hz] rate of the kinematic task-space control (the joint targets' rate)."""
    gain: float = 10.0
    """[1/s] K of ẋ_d = ẋ_o + K (x_o − x)."""
    xi_gain: float | Literal["auto"] = "auto"
    """[1/s] gain of the null-space pull ξ = k_ξ (y_ref − y) of eq. 5.8 (feature mode) towards ``xi_target``; 0 turns
    it off (ξ = 0: the squat shows what the feature space alone does, eq. 5.7, as issue #22 asks of the headline;
    docs/feature-selection.md); 5 moves the arms as the human's do (G1 0.29 → 0.69, HOAP-2 0.08 → 0.69 of the
    human's range; models/g1/README.md). auto (default): robot.toml ``[tasks.squat] xi_gain`` where the robot states
    it, else 0 (:mod:`plugins.squat._xi_gain`; HOAP-2 and kid state none, G1 states 5: its arms lie in the task's
    null space, which eq. 5.7 leaves at the minimum norm). The summary's ``xi_gain`` and ``xi_gain_source`` say
    which gain was taken and from where."""
    xi_target: Literal["auto", "demonstration", "mean", "none"] = "auto"
    """What ξ pulls the posture towards. demonstration: the start pose moved as the demonstration's joints move at
    the same squat depth (:mod:`plugins.squat._posture`; needs ``demonstration``): the arms then move as the human's
    do, which no feature space close to joint space does alone (G1's squat: arms 0.29 of the human's range with
    ξ = 0, 0.69 with this pull at ``xi_gain = 5``; models/g1/README.md). mean: towards the start posture while
    standing and the demonstration's mean posture (the basis offset) at the bottom (the first rule). none: ξ = 0.
    auto (default): demonstration when ``demonstration`` is given, else none (with ``xi_gain > 0``)."""
    damping: float = 1e-4
    """Damping of the task pseudo-inverse (raised for a step that would move a joint faster than its robot.toml
    [limits] velocity: :mod:`plugins.squat._plan`)."""
    limit_margin: float = 0.02
    """[rad] joints are held this far inside their limits."""
    limit_deceleration: float = 2.0
    """[rad/s²] a joint moves towards a limit (less the margin) no faster than it can still stop there braking at
    this deceleration (|q̇| ≤ √(2 a d) at distance d), so it slows down ahead of the limit and the other joints take
    its share of the task over gradually, within its braking time (:mod:`plugins.squat._plan`; G1's whole-clip
    squat: feet moved 18.1 mm held still at once, 1.2 mm at 2, under 1.8 mm from 0.5 to 7; HOAP-2's squats
    unchanged from 2 up, its joints reach their limits slowly or start there; models/g1/README.md gives the
    sweep). 0 with ``limit_gain = 0``: a joint is held still once the step would take it past its limit (the
    behaviour before the braking)."""
    limit_gain: float = 0.0
    """[1/s] k > 0 adds a linear bound: a joint approaches a limit at most at k times its distance from it (an
    exponential approach; :mod:`plugins.squat._plan`). 0 (default): no such bound."""
    start_pose: str = "stand"
    """Named pose (robot.toml [poses]) the squat starts from."""
    timestep: float = 0.001
    """[s] physics step."""
    record_rate: float = 100.0
    """[Hz] rollout sample rate."""
    fall_height_ratio: float = 0.5
    """Fallen when the base sinks below this fraction of its start height (a squat lowers it ~30 %)."""
    compliance: bool = True
    """Offset each servo target by the static joint torque that holds the planned pose on both soles over the
    servo stiffness (:mod:`pipeline.control.servo_compensation`), so the servos reach the planned angles; false:
    the planned angles are the targets (a heavy robot's knees then sag and its CoM drifts behind the soles)."""
    demonstration: str = ""
    """Retarget artifact folder (RobotTrajectory) of the demonstration, for the joint-pattern correlation."""
    plot: bool = True
    """Write squat.png beside the artifact."""

    def __post_init__(self) -> None:
        if not 0 < self.depth < 0.6:
            raise option_error("depth", self.depth, "the squat needs 0 < depth < 0.6 (a fraction of the CoM height)")
        check_ranges(self, positive=("duration", "control_rate", "timestep", "record_rate"),
                     nonnegative=("hold_start", "hold_end", "gain", "damping", "limit_margin",
                                  "limit_gain", "limit_deceleration"),
                     fraction=("fall_height_ratio",))
        if self.xi_gain != "auto" and (isinstance(self.xi_gain, bool) or not isinstance(self.xi_gain, float | int)
                                       or not 0 <= self.xi_gain < math.inf):
            raise option_error("xi_gain", self.xi_gain, 'must be a number >= 0 (0: no null-space pull) or "auto" '
                               "(robot.toml [tasks.squat] xi_gain, else 0)")
        if self.xi_target == "demonstration" and not self.demonstration:
            raise option_error("xi_target", self.xi_target, "the pull towards the demonstration's posture needs "
                               "demonstration = <the retarget stage's folder>; or set xi_target = \"mean\" or "
                               "\"none\"")
        if self.limit_gain >= self.control_rate:
            raise option_error("limit_gain", self.limit_gain, f"use limit_gain < control_rate ({self.control_rate:g} "
                               "Hz): a step may close at most the whole distance to a limit (0: no such bound)")


class SquatExecutor(Executor):
    """Squat by task-space control in a feature space (or joint space), played in MuJoCo under position servos."""

    name = "squat"
    version = "0.1.0"
    Config = SquatExecutorConfig
    config: SquatExecutorConfig
    accepts = ("feature_space",)
    notable_defaults = ("mode",)

    @classmethod
    def needs(cls, options: SquatExecutorConfig) -> tuple[str, ...]:
        return ("feature_space",) if options.mode == "feature" else ()  # mode = "joint" runs without one

    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout:
        from pipeline.control.tasks import get_task  # Pinocchio and MuJoCo on first use
        from pipeline.robot.playback import PlaybackConfig
        from plugins.squat._servo import play_squat

        cfg = self.config
        robot = ctx.robot
        xi_gain, xi_source = squat_xi_gain(robot, cfg.xi_gain)  # a bad robot.toml value: one line before any work
        space = self._check(item, robot)
        demo = self._demonstration(robot)
        spec = get_task("squat", robot)
        q0 = robot.pose_q(cfg.start_pose)
        height0 = float(com_height_above_soles(robot, q0[None])[0])
        profile = SquatProfile(cfg.depth * height0, cfg.hold_start, cfg.duration, cfg.hold_end)
        feature = space if cfg.mode == "feature" else None
        target = self._xi_target(feature, xi_gain)
        posture = None if target != "demonstration" or demo is None else demonstration_posture(robot, demo, q0[7:])
        plan = plan_squat(robot, spec.function, q0, profile, None if feature is None else feature.components,
                          None if feature is None else feature.offset, rate=cfg.control_rate, gain=cfg.gain,
                          xi_gain=0.0 if target == "none" else xi_gain, damping=cfg.damping,
                          limit_margin=cfg.limit_margin, limit_gain=cfg.limit_gain,
                          limit_deceleration=cfg.limit_deceleration, max_rate=robot.velocity_limits, posture=posture)
        base_pos, base_quat, joints = zip(*(robot.split_q(q) for q in plan.q), strict=True)
        targets = RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=cfg.control_rate,
                                  base_pos=np.array(base_pos), base_quat=np.array(base_quat),
                                  joint_pos=np.array(joints), report={"source": f"squat plan ({cfg.mode})"})
        playback = PlaybackConfig(timestep=cfg.timestep, record_rate=cfg.record_rate,
                                  fall_height_ratio=cfg.fall_height_ratio)
        rollout = play_squat(robot, targets, playback, cfg.compliance, show_progress=ctx.show_progress)
        qs = np.array([robot.q(p, o, j) for p, o, j in zip(rollout.base_pos, rollout.base_quat, rollout.joint_pos,
                                                              strict=True)])
        height = com_height_above_soles(robot, qs, rollout.com)
        stats: dict[str, Any] = {**rollout.summary_stats, **self._stats(robot, plan, rollout, qs, height, space)}
        stats.update(null_space=self._null_space(space, xi_gain, target), xi_gain=xi_gain, xi_gain_source=xi_source)
        table = depth_profile(rollout.joint_pos, height)
        demo_table = None
        if demo is not None:
            demo_q = np.array([robot.q(p, o, j) for p, o, j in zip(demo.base_pos, demo.base_quat, demo.joint_pos,
                                                                   strict=True)])
            demo_table = depth_profile(demo.joint_pos, com_height_above_soles(robot, demo_q))
            upper = list(robot.joint_group_indices("upper_body"))
            stats["demonstration_correlation"] = pattern_correlation(table, demo_table)
            stats["demonstration_correlation_upper_body"] = pattern_correlation(table, demo_table, upper)
            groups = joint_groups(robot)
            stats.update(group_ranges(rollout.joint_pos, demo.joint_pos, groups))
            stats["demonstration"] = cfg.demonstration
        else:
            stats["demonstration_correlation"] = None
        rollout = dataclasses.replace(rollout, summary_stats=stats)
        path = ctx.extra_path("squat.png") if cfg.plot else None
        if path is not None:
            from plugins.squat._plot import plot_joints, plot_squat  # Matplotlib only when plotting

            plot_squat(rollout, height, table, demo_table, path, plot_joints(robot))
        return rollout

    def _check(self, item: object, robot: Robot) -> FeatureSpace | None:
        cfg = self.config
        if item is None:
            if cfg.mode == "feature":
                raise InputError("[execute] the squat in feature space needs a FeatureSpace (run the select stage, "
                                 "or pass its folder); set mode = \"joint\" for the minimum-norm squat")
            return None
        if not isinstance(item, FeatureSpace):
            raise InputError(f"[execute] the squat executor runs a FeatureSpace, got a {type(item).__name__}; use "
                             "the mujoco executor to play trajectories")
        if item.task != "squat":
            raise InputError(f"[execute] the feature space was selected for task {item.task!r}; the squat "
                             "executor needs one selected for task 'squat'", task=item.task)
        if tuple(item.joint_names) != robot.joint_names:
            raise InputError(f"[execute] the feature space's joints {item.joint_names[:3]}... are not robot "
                             f"{robot.name!r}'s; set [run] robot to the robot it was selected for")
        return item

    def _demonstration(self, robot: Robot) -> RobotTrajectory | None:
        if not self.config.demonstration:
            return None
        folder = Path(self.config.demonstration)
        if not (folder / "meta.json").is_file():
            raise InputError(f"[execute] demonstration = {str(folder)!r} is not an artifact folder (no meta.json); "
                             "give the retarget stage's folder, e.g. runs/<name>/02_retarget", path=str(folder))
        demo = load_artifact(folder, RobotTrajectory)
        assert isinstance(demo, RobotTrajectory)
        if tuple(demo.joint_names) != robot.joint_names:
            raise InputError(f"[execute] the demonstration {folder} is for robot {demo.robot!r}, not {robot.name!r}")
        return demo

    def _stats(self, robot: Robot, plan: SquatPlan, rollout: Rollout, qs: np.ndarray, height: np.ndarray,
               space: FeatureSpace | None) -> dict[str, Any]:
        cfg = self.config
        settle = max(1, round(0.2 * cfg.record_rate))
        h0 = float(np.mean(height[:settle]))
        lowering = h0 - float(np.min(height))
        end = rollout.time >= rollout.time[-1] - 0.2
        soles = sole_positions(robot, qs)
        moved = np.linalg.norm(soles - soles[0], axis=2).max(axis=0)  # per sole over the rollout
        margin = rollout.support_margin
        bottom = int(np.argmax(plan.depth_ref))
        err = plan.x - plan.x_ref
        rates = np.abs(np.diff(plan.q[:, 7:], axis=0)) * cfg.control_rate
        out: dict[str, Any] = {
            "mode": cfg.mode if space is not None else "joint",
            "dims": int(space.dims) if space is not None and cfg.mode == "feature" else robot.n,
            "com_height_standing_m": h0,
            "com_lowering_m": lowering,
            "com_lowering_pct": 100.0 * lowering / h0,
            "com_lowering_commanded_pct": 100.0 * cfg.depth,
            "com_return_error_mm": 1000.0 * abs(float(np.mean(height[end])) - h0),
            "returned_to_start": bool(abs(float(np.mean(height[end])) - h0) < 0.005 and not rollout.fell),
            "posture_return_rms_rad": float(np.sqrt(np.mean((plan.q[-1, 7:] - plan.q[0, 7:]) ** 2))),
            "feet_moved_mm": 1000.0 * float(moved.max()),
            "right_foot_moved_mm": 1000.0 * float(moved[0]),
            "left_foot_moved_mm": 1000.0 * float(moved[1]),
            "min_zmp_margin_mm": 1000.0 * float(np.nanmin(margin)) if np.any(np.isfinite(margin)) else None,
            "both_feet_in_contact_fraction": float(np.mean(np.all(rollout.contacts, axis=1))),
            "plan_com_error_max_mm": 1000.0 * float(np.abs(err[:, :6]).max()),
            "plan_sole_angle_error_max_rad": float(np.abs(err[:, 6:]).max()),
            "plan_joints_at_limit_max": int(plan.locked.max()),
            "plan_joint_rate_max_rad_s": float(rates.max(initial=0.0)),
            "plan_joint_rate_over_limit_max": float((rates / robot.velocity_limits).max(initial=0.0)),
        }
        if space is not None:
            out["first_feature_correlation"] = first_feature_correlation(
                plan.q[bottom, 7:] - plan.q[0, 7:], space.components[:, 0])
        return out


    def _xi_target(self, feature: FeatureSpace | None, xi_gain: float) -> str:
        """demonstration, mean or none: the pull the plan takes (``xi_target`` with auto resolved; none without a
        feature space or at gain ``xi_gain`` 0, the ``xi_gain`` option with auto resolved)."""
        cfg = self.config
        if feature is None or xi_gain == 0:
            return "none"
        if cfg.xi_target == "auto":
            return "demonstration" if cfg.demonstration else "none"
        return cfg.xi_target

    def _null_space(self, space: FeatureSpace | None, xi_gain: float, target: str) -> str:
        """The null-space term as taken (gain ``xi_gain``, pull ``target``), in words (the summary's
        ``null_space``)."""
        if self.config.mode != "feature" or space is None:
            return "none (minimum norm)"
        if target == "none":
            return "none (xi = 0)"
        if target == "mean":
            return f"xi = {xi_gain} * ((1 - phase) * y_start - y), y = W+ (q - offset)"
        return (f"xi = {xi_gain} * (W+ (q_demo(phase) - offset) - y), y = W+ (q - offset), q_demo: the start pose "
                "moved as the demonstration's joints at the same depth")


@hookimpl
def synergy_executors() -> list[type[Executor]]:
    return [SquatExecutor]
