"""``mujoco`` executor: plays a RobotTrajectory (or holds a named pose) on the robot in MuJoCo.

The robot's position servos track the joint targets (linearly interpolated between trajectory
frames); the floating base is free. With ``balance = "off"`` (the default) balance is up to the motion;
with ``balance = "zmp"`` the trajectory is first re-planned offline so that its cart-table ZMP stays inside
the support polygon shrunk by ``zmp_margin`` (:mod:`plugins._balance_plan`), with its first and last frame
held for ``lead_in`` seconds so the robot starts and ends at rest; with ``balance = "footsteps"`` the walk is
regenerated from the trajectory's footsteps (:mod:`plugins._footstep_plan`), at rest for ``lead_in`` at either
end; ``time_scale`` (or ``time_scaling =
"froude"``, dynamic similarity ``t_robot = t_demo · sqrt(robot/human root ratio)``) retimes it first. The
Rollout records joints, CoM, ZMP from the sole contact forces, the support margin, contacts and falls; its
stats add foot slip and the distance travelled against the trajectory's own.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import FeatureSpace, Policy, RobotTrajectory, Rollout
from pipeline.errors import InputError
from pipeline.stages import Executor, StageContext
from plugins._gait_metrics import foot_slip, touchdowns, travel

MAX_HOLD_DURATION = 3600.0
"""[s] the longest a held pose is simulated (a config asking for more is refused when it is parsed)."""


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
    trajectory's footsteps (flat soles unless toe_off, ZMP preview control of the CoM, whole-body IK;
    :mod:`plugins._footstep_plan`), the waist and arms from the trajectory."""
    zmp_margin: float = 0.02
    """[m] balance = "zmp": the reference ZMP keeps this far inside every sole edge."""
    lead_in: float = 0.5
    """[s] balance = "zmp": hold the first and the last frame this long."""
    time_scaling: Literal["fixed", "froude"] = "fixed"
    """fixed: t_robot = time_scale · t_demo; froude: t_robot = t_demo · sqrt(root_ratio) from the retarget report."""
    time_scale: float = 1.0
    """t_robot / t_demo with time_scaling = "fixed" (2 plays twice as slowly)."""
    step_clearance: float = 0.025
    """[m] balance = "footsteps": swing sole's peak height."""
    step_scale: float = 0.5
    """balance = "footsteps": step lengths along the walking direction relative to the trajectory's."""
    com_drop: float = 0.03
    """[m] balance = "footsteps": CoM height below the stand pose's."""
    toe_off: float = 0.0
    """[rad] balance = "footsteps": heel-up pitch of the rear sole at lift-off (0: flat feet throughout)."""
    min_double_support: float = 0.1
    """[s] balance = "footsteps": shortest double support (shorter ones and flight phases are widened)."""

    def __post_init__(self) -> None:
        if not 0.0 < self.duration <= MAX_HOLD_DURATION:
            raise ValueError(f"duration = {self.duration} s is outside (0, {MAX_HOLD_DURATION:g}] s; a held pose is "
                             "simulated for at most an hour, set a shorter duration")


class MujocoExecutor(Executor):
    """Play a trajectory or hold a pose in MuJoCo under position servos; report CoM, ZMP, falls."""

    name = "mujoco"
    version = "0.3.0"
    notable_defaults = ("mode", "balance")
    Config = MujocoExecutorConfig
    config: MujocoExecutorConfig

    def execute(self, item: RobotTrajectory | Policy | FeatureSpace | None, ctx: StageContext) -> Rollout:
        # MuJoCo, Pinocchio and SciPy on first use (listing the plugins imports none of them)
        from pipeline.control.com_shift import leg_joints
        from pipeline.robot.simulation import Simulation
        from plugins._balance_plan import hold_ends, plan_balance
        from plugins._footstep_plan import plan_footsteps
        from plugins._kinematic_replay import replay_kinematic

        cfg = self.config
        robot = ctx.robot
        if isinstance(item, FeatureSpace):
            raise InputError("the mujoco executor plays trajectories; a feature space runs with a task executor "
                             "such as `squat`")
        if isinstance(item, Policy):
            raise InputError(f"the mujoco executor {self.version} plays RobotTrajectory artifacts and named "
                             f"poses; running a {item.task!r} policy needs that task's executor",
                             task=item.task)
        if cfg.duration <= 0 or cfg.record_rate <= 0:
            raise InputError(f"[execute] duration and record_rate must be > 0, got {cfg.duration}, "
                             f"{cfg.record_rate}")
        sim = Simulation(robot, cfg.timestep)
        extra: dict[str, object] = {"balance": cfg.balance if item is not None else "off"}
        desired: np.ndarray | None = None  # joint angles the servos should reach, when not the targets
        if item is None:
            q0 = robot.pose_q(cfg.hold_pose)
            times = np.array([0.0, cfg.duration])
            targets = np.repeat(robot.split_q(q0)[2][None], 2, axis=0)
        else:
            if item.robot != robot.name or tuple(item.joint_names) != robot.joint_names:
                raise InputError(f"trajectory is for robot {item.robot!r} with joints {item.joint_names[:3]}..., "
                                 f"the run's robot is {robot.name!r}; set [run] robot = {item.robot!r}",
                                 robot=item.robot)
            _check_limits(item, robot.lower, robot.upper, robot.joint_names)
            if cfg.mode == "kinematic":
                return self._plotted(replay_kinematic(item, robot), ctx)
            scale = _time_scale(cfg, item)
            played = dataclasses.replace(item, rate=item.rate / scale)
            if cfg.balance == "footsteps":
                steps = plan_footsteps(robot, item, sim.servo_gains()[0], time_scale=scale, lead_in=cfg.lead_in,
                                       clearance=cfg.step_clearance, com_drop=cfg.com_drop,
                                       min_double_support=cfg.min_double_support, step_scale=cfg.step_scale,
                                       toe_off=cfg.toe_off)
                played = dataclasses.replace(steps.trajectory, joint_pos=np.clip(
                    steps.trajectory.joint_pos + steps.servo_offsets, robot.lower, robot.upper))
                desired = np.asarray(steps.trajectory.joint_pos)
                extra["balance_plan"] = steps.stats
                extra["lead_in_s"] = cfg.lead_in
            extra["time_scale"] = scale
            extra["time_scaling"] = cfg.time_scaling
            if cfg.balance == "zmp":
                plan = plan_balance(robot, hold_ends(played, cfg.lead_in), cfg.zmp_margin, sim.servo_gains()[0])
                played = dataclasses.replace(plan.trajectory, joint_pos=np.clip(
                    plan.trajectory.joint_pos + plan.servo_offsets, robot.lower, robot.upper))
                desired = np.asarray(plan.trajectory.joint_pos)
                extra["balance_plan"] = plan.stats
                extra["lead_in_s"] = cfg.lead_in
            elif cfg.balance == "off":
                extra["lead_in_s"] = 0.0
            extra["reference_travel_m"] = travel(item.base_pos).tolist()
            item = played
            q0 = robot.q(item.base_pos[0], item.base_quat[0],
                         item.joint_pos[0] if desired is None else desired[0])
            times = np.arange(item.n_frames) / item.rate
            targets = np.asarray(item.joint_pos)
        sim.reset(q0, targets[0])
        every = max(1, round(1.0 / (cfg.record_rate * sim.timestep)))
        n_steps = round(times[-1] / sim.timestep)
        z0 = float(sim.data.qpos[2])
        rec: dict[str, list[np.ndarray]] = {k: [] for k in
                                            ("t", "q", "u", "d", "bp", "bq", "com", "zmp", "c", "m", "soles")}
        fell_at: float | None = None
        blocks = _TargetBlocks(times, targets, sim.timestep, n_steps, every)
        with ctx.counter(n_steps + 1, desc="mujoco") as bar:
            for start in range(0, n_steps + 1, every):
                window = blocks.window(start)  # the targets of steps start .. start + every − 1 (≤ n_steps)
                t = start * sim.timestep
                target = np.array(window[0])
                sim.sync()
                contact = sim.contact_state()
                rec["t"].append(np.array(t))
                rec["q"].append(sim.joint_pos())
                rec["u"].append(target)
                rec["d"].append(target if desired is None else _interp(times, desired, t))
                rec["bp"].append(np.array(sim.data.qpos[:3]))
                rec["bq"].append(np.array(sim.data.qpos[3:7]))
                rec["com"].append(sim.com())
                rec["zmp"].append(contact.zmp)
                rec["c"].append(np.array([contact.left, contact.right]))
                rec["m"].append(np.array(contact.margin))
                rec["soles"].append(sim.sole_positions()[:, :2])
                if contact.other_ground_contact or sim.data.qpos[2] < cfg.fall_height_ratio * z0:
                    fell_at = t
                    break
                physics = window[: max(0, min(every, n_steps - start))]
                if len(physics) and bool((physics == physics[0]).all()):
                    sim.step(physics[0], len(physics))  # a held target: one call, the same steps
                else:
                    for row in physics:
                        sim.step(row)
                bar.update(len(window))
        arr = {k: np.array(v) for k, v in rec.items()}
        slip = foot_slip(arr["soles"], arr["c"])
        err = arr["q"] - arr["u"]
        upper = [j for j, name in enumerate(robot.joint_names) if name not in leg_joints(robot)]
        margin = arr["m"]
        stats = {
            "duration_s": float(arr["t"][-1]),
            "fell": fell_at is not None,
            "fall_time_s": fell_at,
            "source": "pose:" + cfg.hold_pose if item is None else "trajectory",
            "timestep_s": sim.timestep,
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
            "touchdowns": touchdowns(arr["c"], cfg.record_rate),
            **extra,
        }
        rollout = Rollout(robot=robot.name, backend="mujoco", joint_names=robot.joint_names, time=arr["t"],
                          joint_pos=arr["q"], joint_target=arr["u"], base_pos=arr["bp"], base_quat=arr["bq"],
                          com=arr["com"], zmp=arr["zmp"], contacts=arr["c"].astype(bool),
                          support_margin=margin, reward=np.zeros(len(arr["t"])), fell=fell_at is not None,
                          summary_stats=stats)
        return self._plotted(rollout, ctx)

    def _plotted(self, rollout: Rollout, ctx: StageContext) -> Rollout:
        path = ctx.extra_path("com_zmp.png") if self.config.plot else None
        if path is not None:
            from pipeline.plots import plot_rollout

            plot_rollout(rollout, path)
        return rollout


def _time_scale(cfg: MujocoExecutorConfig, traj: RobotTrajectory) -> float:
    if not cfg.lead_in >= 0:
        raise InputError(f"[execute] lead_in must be >= 0 s, got {cfg.lead_in}", lead_in=cfg.lead_in)
    if cfg.time_scaling == "froude":
        ratio = traj.report.get("root_ratio")
        if not isinstance(ratio, int | float) or not ratio > 0:
            raise InputError("[execute] time_scaling = \"froude\" needs the retarget report's root_ratio "
                             f"(robot/human leg length), got {ratio!r}; retarget with `riley` or set "
                             "time_scaling = \"fixed\" and time_scale", root_ratio=ratio)
        return float(np.sqrt(ratio))
    if not cfg.time_scale > 0:
        raise InputError(f"[execute] time_scale must be > 0, got {cfg.time_scale}", time_scale=cfg.time_scale)
    return float(cfg.time_scale)


def _interp(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Linear interpolation of the rows of ``values`` (T, n) at time ``t`` (clamped to the ends)."""
    return _interp_many(times, values, np.array([t]))[0]


def _interp_many(times: np.ndarray, values: np.ndarray, ts: np.ndarray) -> np.ndarray:
    """:func:`_interp` at each time of ``ts`` (K,) at once: (K, n), the same arithmetic row by row."""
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

    def window(self, start: int) -> np.ndarray:
        """Targets (≤ every, n) of steps ``start`` .. ``start + every − 1``, cut at ``n_steps``; ``start`` is a
        multiple of ``every``."""
        if not self.start <= start < self.start + self.size:
            self.start = start
            steps = np.arange(start, min(start + self.size, self.n_steps + 1))
            self.block = _interp_many(self.times, self.values, steps * self.dt)
        offset = start - self.start
        return self.block[offset: offset + self.every]


def _check_limits(traj: RobotTrajectory, lower: np.ndarray, upper: np.ndarray,
                  names: tuple[str, ...]) -> None:
    tol = 1e-6
    bad = (traj.joint_pos < lower - tol) | (traj.joint_pos > upper + tol)
    if np.any(bad):
        frame, joint = (int(i) for i in np.argwhere(bad)[0])
        raise InputError(
            f"trajectory frame {frame}: joint {names[joint]} = {traj.joint_pos[frame, joint]:.4f} rad is "
            f"outside its limits [{lower[joint]:.4f}, {upper[joint]:.4f}]; clip or re-retarget it",
            frame=frame, joint=names[joint], count=int(bad.sum()))


@hookimpl
def synergy_executors() -> list[type[Executor]]:
    return [MujocoExecutor]
