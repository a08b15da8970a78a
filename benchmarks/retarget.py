"""Retargeting speed on one core: the riley retargeter on the 5202-frame CMU karate clip against two baselines
measured in the same run, on HOAP-2 (21 joints) and on the Unitree G1 (29 joints) one after the other:

* a plain unconstrained damped-least-squares IK on the scaled keypoints (no bounds, no contacts, 2 it/frame);
* mink (``pip install mink``, the ``dev`` extra): per-frame differential IK on the robot's MuJoCo model with the
  same sites and the very targets and weights riley solves for (recorded from a riley run: keypoints, soles,
  sole and pelvis orientations), a :class:`mink.PostureTask`, :class:`mink.ConfigurationLimit` (joint position
  limits) and :class:`mink.VelocityLimit` (riley's planning velocity), solved with daqp as mink's examples do
  (``solve_ik`` + ``integrate_inplace``), twice: with 2 steps a frame (riley's count) on the whole clip, and to
  convergence (until a step moves no joint more than ``MINK_TOL``, at most ``MINK_ITERATIONS`` steps) on the first
  ``CONVERGED_FRAMES`` frames; with n steps a frame each step is ``dt / n`` long, so the velocity limit holds over
  the frame. mink starts at riley's solution of frame 0 and solves the other frames; its soles and floor are soft
  (weights), where riley's are hard.

Printed: frames/s of each, riley over each baseline (#24's goal: riley ≥ 1.5× mink, issue #19), the keypoint RMS of
riley and mink measured the same way (MuJoCo site positions against the recorded targets), mink's iterations per
frame, and G1's riley frames/s over HOAP-2's."""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from threadpoolctl import threadpool_limits

from benchmarks._data import clip
from pipeline.robot import feasibility, load_robot
from pipeline.robot.ik import frame_ik
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
from plugins.riley import POINT_WEIGHTS, RileyConfig, RileyRetargeter
from plugins.riley.markerset import choose_markerset, compute_keypoints
from plugins.riley.scaling import human_lengths, robot_lengths, scale_keypoints

FILE = clip("cmu_135_02_karate_empi.c3d")
MINK_ITERATIONS = 10
"""mink's steps per frame at most."""
MINK_TOL = 1e-4
"""[rad] mink's convergence test: a frame ends once a step moves no joint more than this."""
CONVERGED_FRAMES = 1000
"""mink to convergence runs on the clip's first this many frames (≈ 8 steps a frame: minutes on the whole clip)."""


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


@dataclass
class Recorded:
    """What riley's IK was given, frame by frame (from one riley run)."""

    point_frames: list[str]
    orientation_frames: list[str]
    points: np.ndarray  # (T, P, 3) [m]
    point_weights: np.ndarray  # (T, P)
    rotations: np.ndarray  # (T, O, 3, 3)
    rotation_weights: np.ndarray  # (T, O)
    dt: np.ndarray  # (T,) [s]
    qs: np.ndarray  # (T, nq) riley's solutions
    keypoints: int  # the first ``keypoints`` point frames are the keypoints (the rest: soles)


def record(motion: Any, name: str) -> Recorded:
    """Run riley once with :meth:`FrameIK.solve` wrapped to record its targets (an untimed run)."""
    rows: list[tuple[Any, ...]] = []
    original = frame_ik.FrameIK.solve
    owner: list[frame_ik.FrameIK] = []

    def recording(self: frame_ik.FrameIK, q: np.ndarray, targets: frame_ik.FrameTargets, q_prev: np.ndarray,
                  dt: float, iterations: int | None = None, q_before: np.ndarray | None = None) -> np.ndarray:
        owner[:] = [self]
        out = original(self, q, targets, q_prev, dt, iterations, q_before)
        rows.append((np.array(targets.points, float), np.array(targets.point_weights, float),
                     np.array(targets.rotations, float), np.array(targets.rotation_weights, float), dt, out.copy()))
        return out

    frame_ik.FrameIK.solve = recording  # type: ignore[method-assign]
    try:
        RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name=name, show_progress=False))
    finally:
        frame_ik.FrameIK.solve = original  # type: ignore[method-assign]
    ik = owner[0]
    names = [ik.robot.model.frames[t.frame].name for t in ik.points]
    return Recorded(point_frames=names, orientation_frames=[ik.robot.model.frames[t.frame].name
                                                            for t in ik.orientations],
                    points=np.stack([r[0] for r in rows]), point_weights=np.stack([r[1] for r in rows]),
                    rotations=np.stack([r[2] for r in rows]), rotation_weights=np.stack([r[3] for r in rows]),
                    dt=np.array([r[4] for r in rows]), qs=np.stack([r[5] for r in rows]),
                    keypoints=len(names) - 2)


def keypoint_rms(robot: Any, qs: np.ndarray, rec: Recorded) -> float:
    """[m] RMS distance of the keypoint sites (MuJoCo) from the recorded targets, over frames and keypoints
    (weights ignored, as riley's report does)."""
    import mujoco

    model = robot.mj_model
    data = mujoco.MjData(model)
    sites = [model.site(n).id for n in rec.point_frames[: rec.keypoints]]
    sq = 0.0
    for t, q in enumerate(qs):
        data.qpos[:] = robot.mj_qpos(q)
        mujoco.mj_kinematics(model, data)
        sq += float(((data.site_xpos[sites] - rec.points[t, : rec.keypoints]) ** 2).sum())
    return float(np.sqrt(sq / (len(qs) * rec.keypoints)))


def mink_ik(robot: Any, rec: Recorded, velocity_limit: float, iterations: int, tol: float = 0.0,
            frames: int | None = None) -> tuple[float, np.ndarray, float]:
    """mink on the recorded targets of the first ``frames`` frames (None: all; module docstring): up to
    ``iterations`` steps per frame, each ``dt / iterations``, a frame ending once a step moves no joint more than
    ``tol`` [rad]. Returns (seconds, (T, nq) solutions, mean steps per frame)."""
    import mink

    model = robot.mj_model
    configuration = mink.Configuration(model, robot.mj_qpos(rec.qs[0]))
    points = [mink.FrameTask(n, "site", position_cost=1.0, orientation_cost=0.0) for n in rec.point_frames]
    rotations = [mink.FrameTask(n, "site", position_cost=0.0, orientation_cost=1.0) for n in rec.orientation_frames]
    posture = mink.PostureTask(model, cost=np.sqrt(1e-5))
    posture.set_target(robot.mj_qpos(robot.pose_q("stand")))
    tasks = [*points, *rotations, posture]
    limits = [mink.ConfigurationLimit(model),
              mink.VelocityLimit(model, {j: velocity_limit for j in robot.joint_names})]
    se3, so3 = mink.SE3, mink.SO3
    n = len(rec.qs) if frames is None else min(frames, len(rec.qs))
    qs = np.empty((n, rec.qs.shape[1]))
    qs[0] = rec.qs[0]
    steps = 0
    start = time.perf_counter()
    for t in range(1, n):
        for k, task in enumerate(points):
            task.set_position_cost(np.sqrt(rec.point_weights[t, k]))
            task.set_target(se3.from_rotation_and_translation(so3.identity(), rec.points[t, k]))
        for k, task in enumerate(rotations):
            task.set_orientation_cost(np.sqrt(rec.rotation_weights[t, k]))
            task.set_target(se3.from_rotation_and_translation(so3.from_matrix(rec.rotations[t, k]), np.zeros(3)))
        dt = float(rec.dt[t]) / iterations
        for _ in range(iterations):
            vel = mink.solve_ik(configuration, tasks, dt, "daqp", damping=1e-2, limits=limits)
            configuration.integrate_inplace(vel, dt)
            steps += 1
            if float(np.abs(vel[6:]).max()) * dt < tol:
                break
        qs[t] = robot.q_from_mj(configuration.q)
    return time.perf_counter() - start, qs, steps / (n - 1)


ROBOTS = ("hoap2", "g1")
"""The robots timed, in this order (the first is the reference of the ratio)."""


def _time_robot(name: str, motion: Any) -> list[dict[str, Any]]:
    """riley, the plain IK and mink on robot ``name``: frames/s of each, their ratios, the keypoint RMS."""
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
    common = {"benchmark": "retarget", "robot": name, "joints": robot.n, "clip": FILE.name, "frames": frames}
    rows = [
        {**common, "impl": "riley (bounds, contacts, 2 it/frame)", "frames_per_s": frames / t_riley,
         "keypoint_rms_m": traj.report["keypoint_rms_m"], **goal},
        {**common, "impl": "plain DLS IK (baseline, 2 it/frame)", "frames_per_s": frames / t_plain},
        {"benchmark": "retarget", "robot": name, "ratio_riley_over_plain": t_plain / t_riley},
    ]
    try:
        import mink  # noqa: F401
    except ImportError:
        return [*rows, {"benchmark": "retarget", "robot": name, "mink": "skipped: pip install mink (dev extra)"}]
    rec = record(motion, name)
    vmax = feasibility.planning_velocity(robot.description.velocity_limit)
    riley_fps = frames / t_riley
    out = [*rows, {"benchmark": "retarget", "robot": name,
                   "riley_keypoint_rms_m_same_measure": keypoint_rms(robot, rec.qs, rec)}]
    for label, iterations, tol, first in (("2 it/frame", 2, 0.0, None),
                                          (f"to convergence: ≤{MINK_ITERATIONS} it/frame, step < {MINK_TOL} rad",
                                           MINK_ITERATIONS, MINK_TOL, CONVERGED_FRAMES)):
        t_mink, qs_mink, steps = mink_ik(robot, rec, vmax, iterations, tol, first)
        mink_fps = (len(qs_mink) - 1) / t_mink
        out += [{**common, "frames": len(qs_mink), "impl": f"mink {_version('mink')} (daqp, position and velocity "
                 f"limits, {label})", "frames_per_s": mink_fps, "iterations_per_frame": steps,
                 "keypoint_rms_m": keypoint_rms(robot, qs_mink, rec),
                 "riley_keypoint_rms_m_same_frames": keypoint_rms(robot, rec.qs[: len(qs_mink)], rec)},
                {"benchmark": "retarget", "robot": name, f"ratio_riley_over_mink ({label})": riley_fps / mink_fps,
                 "goal": 1.5}]
    return out


def _version(package: str) -> str:
    from importlib.metadata import version

    return version(package)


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
