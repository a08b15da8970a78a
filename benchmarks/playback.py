"""Playback speed (issue #24): the mujoco executor against bare ``mj_step`` of the same robot, in the same run.

Cases, 1 ms physics, recording at 100 Hz as the executor does by default:

* ``dynamic``: a 5 s arm wave on the stand pose (every joint target changes every physics step);
* ``hold``: the stand pose held 5 s (constant targets);
* ``kinematic``: the same wave replayed kinematically at 30 Hz, against bare ``mj_kinematics`` + ``mj_comPos``
  of its frames.

``ratio`` is the executor's time over the bare library's for the same simulated steps (goal ≤ 2). Times are CPU
time of this process (``time.process_time``: waiting for a shared core does not count), the executor and the bare
library alternated, each figure the best of ``REPEAT``; the load (``os.getloadavg``) is printed because the machine
is shared.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from pipeline.artifacts import RobotTrajectory
from pipeline.robot import load_robot
from pipeline.robot.model import Robot
from pipeline.robot.simulation import Simulation
from pipeline.stages import StageContext
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig

SECONDS = 5.0
RATE = 30.0
REPEAT = 5


def wave(robot: Robot, seconds: float = SECONDS, rate: float = RATE) -> RobotTrajectory:
    """The stand pose with both arms waving (0.4 rad, 0.7–1.7 Hz, seeded phases); the robot stays standing."""
    base, quat, joints = robot.split_q(robot.pose_q("stand"))
    t = np.arange(int(seconds * rate) + 1) / rate
    q = np.tile(joints, (len(t), 1))
    rng = np.random.default_rng(5)
    for j, name in enumerate(robot.joint_names):
        if "shoulder" in name or "elbow" in name:
            q[:, j] += 0.4 * np.sin(2 * np.pi * (0.7 + rng.uniform()) * t + rng.uniform(0, 6))
    return RobotTrajectory(robot=robot.name, joint_names=robot.joint_names, rate=rate,
                           base_pos=np.tile(base, (len(t), 1)), base_quat=np.tile(quat, (len(t), 1)),
                           joint_pos=np.clip(q, robot.lower, robot.upper))


def _best(*fns: Callable[[], object]) -> list[float]:
    """The best CPU time [s] of each of ``fns`` over ``REPEAT`` rounds, the functions alternated in each round."""
    best = [float("inf")] * len(fns)
    for _ in range(REPEAT):
        for i, fn in enumerate(fns):
            start = time.process_time()
            fn()
            best[i] = min(best[i], time.process_time() - start)
    return best


def _bare_step(robot: Robot, seconds: float) -> Callable[[], None]:
    """``seconds`` of bare ``mj_step`` (1 ms) from the stand pose, in one call."""
    sim = Simulation(robot, timestep=0.001)

    def go() -> None:
        sim.reset(robot.pose_q("stand"))
        mujoco.mj_step(sim.model, sim.data, nstep=round(seconds / sim.timestep))

    return go


def _bare_kinematics(robot: Robot, traj: RobotTrajectory) -> Callable[[], None]:
    """Bare ``mj_kinematics`` + ``mj_comPos`` of every frame of ``traj``."""
    model = robot.mj_model
    data = mujoco.MjData(model)
    qpos = np.hstack([traj.base_pos, traj.base_quat, traj.joint_pos])

    def go() -> None:
        for row in qpos:
            data.qpos[:] = row
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)

    return go


def run() -> list[dict[str, Any]]:
    robot = load_robot("hoap2")
    ctx = StageContext(show_progress=False)
    traj = wave(robot)
    dynamic = MujocoExecutor(MujocoExecutorConfig(plot=False))
    hold = MujocoExecutor(MujocoExecutorConfig(plot=False, duration=SECONDS))
    kinematic = MujocoExecutor(MujocoExecutorConfig(plot=False, mode="kinematic"))
    rows: list[dict[str, Any]] = []
    bare_step = _bare_step(robot, SECONDS)
    for case, fn in (("dynamic", lambda: dynamic.execute(traj, ctx)), ("hold", lambda: hold.execute(None, ctx))):
        wall, bare = _best(fn, bare_step)
        rows.append({"benchmark": "playback", "case": f"{case}, {SECONDS:g} s at 1 ms", "cpu_s": wall,
                     "bare_mj_step_s": bare, "real_time_factor": SECONDS / wall, "rtf_bare_mj_step": SECONDS / bare,
                     "ratio": wall / bare, "goal": 2.0, "load_1min": os.getloadavg()[0]})
    wall, bare_k = _best(lambda: kinematic.execute(traj, ctx), _bare_kinematics(robot, traj))
    rows.append({"benchmark": "playback", "case": f"kinematic, {traj.n_frames} frames", "cpu_s": wall,
                 "bare_mj_kinematics_s": bare_k, "ratio": wall / bare_k, "load_1min": os.getloadavg()[0]})
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    for row in run():
        print(results_line(row), flush=True)
