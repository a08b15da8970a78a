"""Retargeting speed on one core: the riley retargeter on the 5202-frame CMU karate clip, against a plain
unconstrained damped-least-squares IK on the same scaled keypoints (no bounds, no contacts) in the same run, on
HOAP-2 (21 joints) and on the Unitree G1 (29 joints) one after the other, with G1's frames/s over HOAP-2's."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from benchmarks._data import clip
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
from plugins.riley import POINT_WEIGHTS, RileyConfig, RileyRetargeter
from plugins.riley.markerset import choose_markerset, compute_keypoints
from plugins.riley.scaling import human_lengths, robot_lengths, scale_keypoints

FILE = clip("cmu_135_02_karate_empi.c3d")


def _plain_ik(robot: Any, targets: dict[str, np.ndarray], iterations: int = 2, damping: float = 1e-3) -> float:
    names = [k for k in POINT_WEIGHTS if k in targets]
    fids = [robot.frame_id(robot.keypoint_frame(k)) for k in names]
    tgt = np.stack([targets[k] for k in names], axis=1)
    model, data = robot.model, robot.model.createData()
    q = robot.pose_q("stand")
    a = np.empty((3 * len(fids), robot.nv))
    b = np.empty(3 * len(fids))
    start = time.perf_counter()
    for t in range(len(tgt)):
        for _ in range(iterations):
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            for k, fid in enumerate(fids):
                a[3 * k:3 * k + 3] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
                b[3 * k:3 * k + 3] = tgt[t, k] - data.oMf[fid].translation
            dq = np.linalg.solve(a.T @ a + damping * np.eye(robot.nv), a.T @ b)
            q = pin.integrate(model, q, dq)
    return time.perf_counter() - start


ROBOTS = ("hoap2", "g1")
"""The robots timed, in this order (the first is the reference of the ratio)."""


def _time_robot(name: str, motion: Any) -> list[dict[str, Any]]:
    """riley and the plain IK on robot ``name``: frames/s of each, their ratio."""
    robot = load_robot(name)
    frames = motion.markers.shape[0]
    retargeter = RileyRetargeter(RileyConfig(plot=False))
    start = time.perf_counter()
    traj = retargeter.retarget(motion, StageContext(robot_name=name, show_progress=False))
    t_riley = time.perf_counter() - start
    human, ok = compute_keypoints(motion, choose_markerset(motion, "auto"))
    targets, _, _ = scale_keypoints(human, human_lengths(human, ok), robot_lengths(robot, robot.pose_q("stand")))
    t_plain = _plain_ik(robot, targets)
    goal = {"goal_frames_per_s": 2000} if name == ROBOTS[0] else {}
    return [
        {"benchmark": "retarget", "robot": name, "joints": robot.n, "clip": FILE.name, "frames": frames,
         "impl": "riley (bounds, contacts, 2 it/frame)", "frames_per_s": frames / t_riley,
         "keypoint_rms_m": traj.report["keypoint_rms_m"], **goal},
        {"benchmark": "retarget", "robot": name, "joints": robot.n, "clip": FILE.name, "frames": frames,
         "impl": "plain DLS IK (baseline, 2 it/frame)", "frames_per_s": frames / t_plain},
        {"benchmark": "retarget", "robot": name, "ratio_riley_over_plain": t_plain / t_riley},
    ]


def run() -> list[dict[str, Any]]:
    if not FILE.is_file():
        return [{"benchmark": "retarget", "skipped": f"{FILE} not found"}]
    motion = C3dIngester(C3dIngesterConfig(plot=False)).read(FILE, StageContext())
    rows: list[dict[str, Any]] = []
    with threadpool_limits(1):
        for name in ROBOTS:
            rows += _time_robot(name, motion)
    fps = {r["robot"]: r["frames_per_s"] for r in rows if str(r.get("impl", "")).startswith("riley")}
    rows.append({"benchmark": "retarget", "clip": FILE.name,
                 f"ratio_{ROBOTS[1]}_over_{ROBOTS[0]}_frames_per_s": fps[ROBOTS[1]] / fps[ROBOTS[0]]})
    return rows
