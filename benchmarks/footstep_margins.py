"""Footstep walking margins (issue #25): how far each option can move from the defaults before the robot falls.

For each robot (HOAP-2, G1) and shared walk (the CMU BVH walk, the PiG C3D walk), retargeted by riley with its
defaults, the mujoco executor's footstep mode at its defaults (lead-in 0.5 s; ``upper_body``, ``step_scale`` and
``leg_stiffness`` "auto") and then one ``[execute.footsteps]`` option at a time swept over a range, the others at
the defaults. The sweeps of ``leg_stiffness`` and ``feedback_gain`` give the step scale the defaults chose (the upper
body is decided again, as it depends on the step scale; the same as the defaults' here). Each row: the robot, walk,
option and value, whether it fell (and when), touch-downs against the plan's steps, the toe-out kept (1: the
demonstration's; 0: the soles turned along the walk, :mod:`pipeline.planning.footstep_auto`), travel against the
plan's, the largest stance-foot slip, the share of time the contact ZMP is inside the support, and the run's CPU time.

Run ``python -m benchmarks.footstep_margins [robot ...]`` (2-6 s a rollout on one core of the development
machine; the default both robots, about 120 rollouts, 8-10 min).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys
import time
from typing import Any

import numpy as np

from benchmarks._data import clip
from pipeline.artifacts import RobotTrajectory
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester
from plugins.c3d_ingest import C3dIngester
from plugins.mujoco_execute import FootstepConfig, MujocoExecutor, MujocoExecutorConfig
from plugins.riley import RileyConfig, RileyRetargeter

SWEEPS: dict[str, tuple[float, ...]] = {
    "leg_stiffness": (0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 15.0, 20.0, 30.0),
    "step_scale": (0.2, 0.25, 0.3, 0.35, 0.4, 0.45, 0.5, 0.55, 0.6, 0.7),
    "feedback_gain": (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0),
}
"""The values tried per option."""


def walks(robot: str) -> dict[str, RobotTrajectory]:
    """The two shared walks retargeted to ``robot``."""
    riley = RileyRetargeter(RileyConfig(plot=False))
    ctx = StageContext(robot_name=robot, show_progress=False)
    bvh = BvhIngester(BvhIngester.Config(plot=False)).read(clip("cmu_12_01_walk.bvh"), StageContext())
    pig = C3dIngester(C3dIngester.Config(plot=False)).read(clip("btk_pig_fullbody_walk.c3d"), StageContext())
    return {"bvh_walk": riley.retarget(bvh, ctx), "pig_walk": riley.retarget(pig, ctx)}


def rollout(robot: str, traj: RobotTrajectory, **footsteps: Any) -> dict[str, Any]:
    """One footstep walk at the executor's defaults but ``footsteps``; its figures."""
    start = time.process_time()
    stats = MujocoExecutor(MujocoExecutorConfig(plot=False, balance="footsteps",
                                                footsteps=FootstepConfig(**footsteps))).execute(
        traj, StageContext(robot_name=robot, show_progress=False)).summary_stats
    plan = stats["balance_plan"]
    return {"fell": bool(stats["fell"]), "fall_time_s": stats["fall_time_s"], "touchdowns": stats["touchdowns"],
            "steps": plan["steps"], "upper_body": stats["upper_body"], "upper_body_scale": stats["upper_body_scale"],
            "step_scale": stats["step_scale"], "toe_out": plan["toe_out"],
            "plan_zmp_inside": plan["plan_zmp_inside_fraction"],
            "travel_m": float(np.linalg.norm(stats["travel_m"])),
            "planned_travel_m": float(stats["step_scale"] * np.linalg.norm(stats["reference_travel_m"])),
            "foot_slip_max_mm": stats["foot_slip_max_mm"], "zmp_inside_fraction": stats["zmp_inside_fraction"],
            "cpu_s": time.process_time() - start}


def run(robots: tuple[str, ...] = ("hoap2", "g1")) -> list[dict[str, Any]]:
    """The defaults' row and the sweeps' rows of every robot and walk (module docstring)."""
    rows = []
    for robot in robots:
        for name, traj in walks(robot).items():
            default = rollout(robot, traj)
            rows.append({"benchmark": "footstep_margins", "robot": robot, "walk": name, "option": "defaults",
                         "value": None, **default})
            chosen = {"step_scale": default["step_scale"]}
            for option, values in SWEEPS.items():
                for value in values:
                    fixed = {k: v for k, v in chosen.items() if k != option}
                    row = rollout(robot, traj, **fixed, **{option: value})
                    rows.append({"benchmark": "footstep_margins", "robot": robot, "walk": name, "option": option,
                                 "value": value, **row})
                    outcome = f"falls {row['fall_time_s']} s" if row["fell"] else "walks"
                    print(f"{robot} {name} {option} = {value}: {outcome}, slip {row['foot_slip_max_mm']:.1f} mm, "
                          f"inside {row['zmp_inside_fraction']:.3f}", file=sys.stderr, flush=True)
    return rows


if __name__ == "__main__":
    from pipeline.versions import results_line

    for r in run(tuple(sys.argv[1:]) or ("hoap2", "g1")):
        print(results_line(r), flush=True)
