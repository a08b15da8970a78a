"""riley's acceleration options (issue #19) on every human clip of the repository: one JSON line per clip, robot
and setting (off, then each ``NAME=VALUE[,NAME=VALUE]`` given): keypoint RMS (and over the reachable frames), skate
mean, penetration, limit violations, the time scale needed (and by what), the peak joint acceleration, the
floating base's acceleration beside the human pelvis's scaled to the robot (max and 99th percentile,
:func:`benchmarks.retarget_quality.base_acceleration`) and frames/s (wall-clock on a shared machine: compare
within one run only). No time-scale search (see ``benchmarks.retarget_quality`` for the preflight verdict).

    python -m benchmarks.retarget_acceleration [robot=hoap2|g1] [acceleration_limit=200 ...] [liftoff_time=0 ...]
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


def _setting(text: str) -> dict[str, float]:
    return {k: float(v) for k, v in (item.split("=", 1) for item in text.split(",") if item)}


def run(robot_name: str = "hoap2", settings: tuple[str, ...] = ("", "acceleration_limit=200"),
        clips: tuple[str, ...] = HUMAN_CLIPS) -> Iterator[dict[str, Any]]:
    for name in clips:
        motion = _ingest(clip(name))
        for text in settings:
            start = time.perf_counter()
            traj = RileyRetargeter(RileyConfig(plot=False, **_setting(text))).retarget(  # type: ignore[arg-type]
                motion, StageContext(robot_name=robot_name, show_progress=False))
            seconds = time.perf_counter() - start
            rep = traj.report
            need = rep["time_scale_needed"]
            yield {"benchmark": "retarget_acceleration", "clip": name, "robot": robot_name, "setting": text or "off",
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
                   "human_pelvis_acceleration_m_s2": human_pelvis_acceleration(motion, rep, traj.rate)}


if __name__ == "__main__":
    import json

    args = dict(a.split("=", 1) for a in sys.argv[1:] if a.startswith("robot="))
    given = tuple(a for a in sys.argv[1:] if not a.startswith("robot="))
    for line in run(args.get("robot", "hoap2"), ("", *given)):
        print(json.dumps(line), flush=True)
