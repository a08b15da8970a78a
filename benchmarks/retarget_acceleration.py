"""riley's acceleration options (issue #19) on every human clip of the repository: one JSON line per clip, robot
and setting (off, then each ``NAME=VALUE[,NAME=VALUE]`` given): keypoint RMS (and over the reachable frames), skate
mean, penetration, limit violations, the time scale needed (and by what), the peak joint acceleration, the
floating base's acceleration beside the human pelvis's scaled to the robot (max and 99th percentile,
:func:`benchmarks.retarget_quality.base_acceleration`) and frames/s (wall-clock on a shared machine: compare
within one run only). Each row also gives the held soles against their pins (frames one is more than 1 mm off,
the largest distance: the report's ``held_soles``) and the frames whose exact step relaxed the velocity bound or the
pins, or left a held sole off its pin with no step relaxed (the report's ``active_set``); ``--search`` adds the
time-scale search (``time_scale = 0``), the scale it finds and the hardware preflight's velocity / torque verdict on
its output (as ``benchmarks.retarget_quality``), with its torque relief's counts.

    python -m benchmarks.retarget_acceleration [robot=hoap2|g1] [clips=A.c3d,B.bvh] [--search]
                                               [acceleration_limit=200 ...] [active_set=exact ...]
                                               [held_line_search=5 ...]

At the found scale (``--search``) the row also gives the held soles' largest distance, the skate, penetration, limit
violations and reachable RMS there, the frames whose step the held line search shrank or refused
(:mod:`pipeline.robot.ik.held_search`) and the search's CPU seconds.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from typing import Any

from benchmarks._data import HUMAN_CLIPS, clip
from benchmarks.retarget_quality import _ingest, base_acceleration, human_pelvis_acceleration
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter


def _setting(text: str) -> dict[str, float | int | str]:
    """``NAME=VALUE[,NAME=VALUE]``: each value an integer or a number where it reads as one, else a string
    (``active_set=exact``, ``held_line_search=5``)."""
    out: dict[str, float | int | str] = {}
    for key, value in (item.split("=", 1) for item in text.split(",") if item):
        try:
            out[key] = int(value)
        except ValueError:
            try:
                out[key] = float(value)
            except ValueError:
                out[key] = value
    return out


def _search(motion: Any, robot_name: str, options: dict[str, float | int | str]) -> dict[str, Any]:
    """The time-scale search (``time_scale = 0``) with ``options``: the scale found, the tries' needs, the hardware
    preflight's velocity / torque verdict (ZMP left out) on its output, and that output's held soles."""
    from pipeline.bridge.preflight import Limits, preflight
    from pipeline.errors import InputError
    from pipeline.robot import load_robot

    cpu = time.process_time()
    found = RileyRetargeter(RileyConfig(plot=False, **{**options, "time_scale": 0.0})).retarget(  # type: ignore[arg-type]
        motion, StageContext(robot_name=robot_name, show_progress=False))
    cpu = time.process_time() - cpu
    robot = load_robot(robot_name)
    try:
        preflight(found, robot, Limits(velocity=robot.velocity_limits, effort=robot.effort_limits, check_zmp=False))
        verdict = "pass"
    except InputError as err:
        verdict = f"refused: {err}"
    rep = found.report
    return {"time_scale_found": rep["time_scale"], "needed_in_search": [
                None if t["time_scale_needed"] is None else round(t["time_scale_needed"], 2)
                for t in rep["time_scale_search"]],
            "preflight": verdict, "held_soles_off_at_scale": rep["held_soles"]["frames_off"],
            "held_soles_max_off_at_scale_mm": round(rep["held_soles"]["max_off_mm"], 2),
            "unheld_at_scale": rep["active_set"].get("unheld_frames"),
            "line_search_at_scale": {k: rep["active_set"].get(f"line_search_{k}_frames")
                                     for k in ("shrunk", "refused")},
            "skate_at_scale_mm": round(rep["foot_skate_mean_mm"], 3),
            "penetration_at_scale_mm": round(rep["penetration_max_mm"], 3),
            "violations_at_scale": rep["joint_limit_violations"],
            "reachable_rms_at_scale_cm": round(rep["reach"]["reachable_rms_m"] * 100, 3) if "reach" in rep else None,
            "relief_at_scale": {k: v for k, v in rep.get("torque_relief", {}).items() if not k.endswith("ranges")},
            "rms_at_scale_cm": round(rep["keypoint_rms_m"] * 100, 3), "cpu_s_search": round(cpu, 2)}


def run(robot_name: str = "hoap2", settings: tuple[str, ...] = ("", "acceleration_limit=200"),
        clips: tuple[str, ...] = HUMAN_CLIPS, search: bool = False) -> Iterator[dict[str, Any]]:
    for name in clips:
        motion = _ingest(clip(name))
        for text in settings:
            start = time.perf_counter()
            traj = RileyRetargeter(RileyConfig(plot=False, **_setting(text))).retarget(  # type: ignore[arg-type]
                motion, StageContext(robot_name=robot_name, show_progress=False))
            seconds = time.perf_counter() - start
            rep = traj.report
            need = rep["time_scale_needed"]
            held = rep["held_soles"]
            row = {"benchmark": "retarget_acceleration", "clip": name, "robot": robot_name, "setting": text or "off",
                   "frames": traj.n_frames, "frames_per_s": round(traj.n_frames / seconds, 1),
                   "keypoint_rms_cm": round(rep["keypoint_rms_m"] * 100, 3),
                   "reachable_rms_cm": round(rep["reach"]["reachable_rms_m"] * 100, 3) if "reach" in rep else None,
                   "skate_mean_mm": round(rep["foot_skate_mean_mm"], 3),
                   "penetration_max_mm": round(rep["penetration_max_mm"], 3),
                   "limit_violations": rep["joint_limit_violations"],
                   "time_scale_needed": None if need is None else round(need, 2),
                   "time_scale_needed_by": {k: round(v, 2) for k, v in (rep.get("time_scale_needed_by") or {}).items()},
                   "joint_acceleration_peak_rad_s2": round(rep["joint_acceleration_peak_rad_s2"], 1),
                   "base_acceleration_m_s2": base_acceleration(traj),
                   "human_pelvis_acceleration_m_s2": human_pelvis_acceleration(motion, rep, traj.rate),
                   "held_frames": held["frames_held"], "held_soles_off_1mm": held["frames_off"],
                   "held_soles_max_off_mm": round(held["max_off_mm"], 2),
                   "velocity_relaxed_frames": rep["active_set"]["velocity_relaxed_frames"],
                   "pins_relaxed_frames": rep["active_set"]["pins_relaxed_frames"],
                   "unheld_frames": rep["active_set"].get("unheld_frames")}
            if search:
                row.update(_search(motion, robot_name, _setting(text)))
            yield row


if __name__ == "__main__":
    import json

    args = dict(a.split("=", 1) for a in sys.argv[1:] if a.startswith(("robot=", "clips=")))
    given = tuple(a for a in sys.argv[1:] if not a.startswith(("robot=", "clips=", "--")))
    names = tuple(args["clips"].split(",")) if "clips" in args else HUMAN_CLIPS
    for line in run(args.get("robot", "hoap2"), ("", *given), names, search="--search" in sys.argv):
        print(json.dumps(line), flush=True)
