"""Balanced playback speed: the mujoco executor with balance = "zmp" (offline plan + servo playback with
logging) on a 5 s single-support hold of the retargeted PiG walk (frame 60), against bare ``mj_step`` on the
same robot standing, and the same playback with balance = "off" (which falls, so it is timed on the stand
pose), all in the same run. Real-time factor = simulated seconds / wall seconds."""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import mujoco
import numpy as np

from benchmarks._data import clip
from pipeline.artifacts import RobotTrajectory
from pipeline.planning.balance import plan_balance
from pipeline.robot import load_robot
from pipeline.robot.simulation import Simulation
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
from plugins.mujoco_execute import MujocoExecutor, MujocoExecutorConfig
from plugins.riley import RileyConfig, RileyRetargeter

FILE = clip("btk_pig_fullbody_walk.c3d")
SECONDS = 5.0
FRAME = 60


def run() -> list[dict[str, Any]]:
    robot = load_robot("hoap2")
    ctx = StageContext(show_progress=False)
    motion = C3dIngester(C3dIngesterConfig(plot=False)).read(FILE, ctx)
    walk = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, ctx)
    n = round(SECONDS * walk.rate) + 1

    def held(base_pos: np.ndarray, base_quat: np.ndarray, joint_pos: np.ndarray) -> RobotTrajectory:
        return dataclasses.replace(walk, fit_error=None, base_pos=np.repeat(base_pos[None], n, axis=0),
                                   base_quat=np.repeat(base_quat[None], n, axis=0),
                                   joint_pos=np.repeat(joint_pos[None], n, axis=0))

    pose = held(np.asarray(walk.base_pos[FRAME]), np.asarray(walk.base_quat[FRAME]), np.asarray(walk.joint_pos[FRAME]))
    start = time.perf_counter()
    plan_balance(robot, pose)
    plan_s = time.perf_counter() - start
    start = time.perf_counter()
    on = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="zmp", lead_in=0.0)).execute(pose, ctx)
    zmp_s = time.perf_counter() - start
    stand = held(*robot.split_q(robot.pose_q("stand")))
    start = time.perf_counter()
    MujocoExecutor(MujocoExecutorConfig(plot=False, balance="off")).execute(stand, ctx)
    off_s = time.perf_counter() - start
    bare = Simulation(robot, timestep=0.001)
    bare.reset(robot.pose_q("stand"))
    start = time.perf_counter()
    mujoco.mj_step(bare.model, bare.data, nstep=round(SECONDS / bare.timestep))
    bare_s = time.perf_counter() - start
    return [
        {"benchmark": "balance", "case": f"zmp playback, PiG walk frame {FRAME} held {SECONDS:g} s, 1 ms",
         "real_time_factor": SECONDS / zmp_s, "plan_s": plan_s, "fell": bool(on.fell)},
        {"benchmark": "balance", "case": "off playback, stand pose, 1 ms", "real_time_factor": SECONDS / off_s},
        {"benchmark": "balance", "case": "bare mj_step standing, 1 ms (baseline)",
         "real_time_factor": SECONDS / bare_s},
        {"benchmark": "balance", "ratio_zmp_over_bare": bare_s / zmp_s},
    ]
