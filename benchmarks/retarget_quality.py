"""Retarget quality audit (issue #19): the riley retargeter at its defaults on every human clip of the repository
(HOAP-2 unless ``robot=`` is given), one JSON line per clip: keypoint RMS (and over the reachable frames), foot
skate mean, penetration, limit violations, the joints most often at a position limit, the time scale needed, and
the hardware preflight's velocity/torque verdict (ZMP left out) on the clip retargeted with ``time_scale = 0`` (the
search: again at each run's need until the output passes; :mod:`plugins.riley.retime`), the static torque margin
(``1 − |τ_g| / limit`` at its smallest; < 0: a pose too heavy to hold still) and the torque relief's frames
(:mod:`plugins.riley.torque`). Where no time scale helps, ``why`` is the report's diagnosis: the frames and joints
over, their support (single / double / none), the free sole's height and the centre of mass's distance from the
stance sole. ``reach`` (and ``reach_at_scale``, ``reachable_rms_at_scale_cm``: the search's output, at the time
scale found, where #19's targets are judged) summarise the reach report (:func:`reach_summary`); ``trunk_fit``
says how near the robot's trunk, its pelvis placed freely, can come to the human's (:func:`trunk_fit_cm`: on HOAP-2,
which has no trunk yaw, it shows whether a keypoint's miss is the missing yaw or the retarget's choice of pelvis).
``base_acceleration_m_s2`` gives the floating base's acceleration (second differences of its position
times rate², max and 99th percentile) of the first retarget and at the found scale, beside the human's pelvis scaled
by the root ratio (:func:`human_pelvis_acceleration`, at the same rates): a retarget need not be smoother than the
human, but should not be rougher. ``sole_pose`` (and ``sole_pose_at_scale``) say how the held soles sit in the
human's stance frames, which the centre's skate and the lowest corner do not see (:func:`sole_pose_summary`): the
corner slip (rotation included) and per sole the tilt from the floor ([p99, max] degrees). The first retarget is
at ``time_scale = 1`` (riley's default ``torque_relief = "search"``: the relief is off there, on in the search,
which runs even where the first retarget needs ``inf``; ``needed_in_search``, ``static_torque_margin_at_scale`` and
``torque_relief_at_scale`` are the search's); ``torque_relief=on`` turns it on there too, ``torque_relief=off`` off
in both.

Figures (HOAP-2, ``docs/results/retarget_quality_hoap2_*.jsonl``; reachable RMS at the time scale found, cm):
e6ca2b4 PiG walk 1.07, karate 1.53, jump twist 2.29, breakdance 4.24, basketball 0.66, squat 1.20, BVH walk 0.61;
51ead3d 1.07, 1.34, 1.44, 2.63 (78 % of its squared error in flight, 75 % with a joint at a limit; 1.69 over the
rest), 0.66, 0.48 (the squat's trunk keypoints share the stance legs' hip pitch limit), 0.61. The trunk fit puts
karate's shoulders within 0.76 cm where the retarget leaves them 2.6-2.8 cm off. 9536e0c (a sole on the floor
supports the pelvis as a stance does, :mod:`plugins.riley.reach`; the same outputs): 1.07, 1.33, 1.38, 1.98 (47 %
of its squared error in flight, 1.78 over the rest; worst: the shoulders and head, 2.6-2.8), 0.66, 0.48, 0.61.
Those of 50e93be-9536e0c rested on no cause measured in the frame (a supporting leg's joint at a limit excluded the
keypoints riding on the pelvis whatever the error's direction; the trunk class was fitted only where the RMS missed).
3d6d9c8 (the same outputs; a supporting leg's limit excludes a keypoint only where it blocks the way its error
points, the floor only a keypoint above its target; the trunk class on every report; in brackets the RMS with the
classes of e6ca2b4 only, ``reach_at_scale.reachable_rms_e6ca2b4_cm``): 1.07 (1.07), karate 1.415 (1.53), jump twist
**1.56** (1.94), breakdance **2.27** (3.22), 0.66 (0.66), squat 0.80 (1.20), 0.61 (0.61): the jump twist misses the
1.5 cm target again. G1's jump twist at its 34.9: 4.55 cm (4.548; e6ca2b4's classes 4.89; target 4.55).
3455309 (HOAP-2's robot.toml: riley ``trunk_limit_iterations = 6``, :mod:`plugins.riley.trunk_limit`; time scale
found / reachable RMS at it, ``retarget_quality_hoap2_3455309.jsonl``): PiG walk 3.2 / 1.065, karate 6.5 / 1.423
(7.4 / 1.426 before), jump twist 9.3 / 1.348 (9.1 / 1.316: the try at 1 needs 17.5, not 17.1), breakdance 32.5 /
**2.178** (33.0 / 2.192), basketball 3.0 / 0.661, squat 1.0 / 0.733 (0.740), BVH walk 2.8 / 0.614; G1 leaves it off
(with it its jump twist is found at 49.8, 4.695 cm). The breakdance's flight error is not the velocity bound's nor
the iterations' at its scale (docs/results/breakdance_flight_3455309.md). With 4 (ec97156) the breakdance's try at 1
needs 101.4 (a torque-relief jump) and the search stopped, refused (since 7eec8df it tries 100 and finds 33.7).
Since 0ffcca7 HOAP-2's robot.toml sets none (its 29 % on the karate retarget cost issue #24's 3x): the defaults give
6dfe972's rows again (``trunk_limit_iterations=6`` the 3455309 ones).

    python -m benchmarks.retarget_quality [CLIP ...] [robot_name=g1] [OPTION=VALUE ...]

(riley's options, e.g. marker_set=NAME_OR_PATH or touchdown_time=0.05, read as TOML values.)
"""

from __future__ import annotations

import math
import sys
import time
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from benchmarks._data import HUMAN_CLIPS, clip
from pipeline.errors import InputError
from pipeline.plugins import get_registry
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter


def _ingest(path: Path) -> Any:
    registry = get_registry()
    for name in registry.names("ingest"):
        cls = registry.get("ingest", name).cls
        if path.suffix in getattr(cls, "suffixes", ()):
            return cls(cls.Config(plot=False)).read(path, StageContext(show_progress=False))  # type: ignore[attr-defined]
    raise ValueError(f"{path}: no ingester reads {path.suffix}")


def audit(name: str, robot_name: str = "hoap2", **cfg: Any) -> dict[str, Any]:
    """One clip's row (see the module docstring)."""
    from pipeline.bridge.preflight import Limits, preflight

    motion = _ingest(clip(name))
    ctx = StageContext(robot_name=robot_name, show_progress=False)
    traj = RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(motion, ctx)
    rep = traj.report
    need = rep["time_scale_needed"]
    row: dict[str, Any] = {
        "benchmark": "retarget_quality", "clip": name, "robot": robot_name, "frames": traj.n_frames,
        "marker_set": rep["marker_set"], "keypoint_rms_cm": round(rep["keypoint_rms_m"] * 100, 3),
        "reachable_rms_cm": (round(rep["reach"]["reachable_rms_m"] * 100, 3) if "reach" in rep else None),
        "skate_mean_mm": round(rep["foot_skate_mean_mm"], 3), "penetration_max_mm": round(rep["penetration_max_mm"], 3),
        "sole_pose": sole_pose_summary(rep),
        "limit_violations": rep["joint_limit_violations"],
        "frames_at_a_limit": round(rep["frames_at_a_limit_share"], 3),
        "joints_at_limit": {f"{k} ({rep['joint_limit_side'][k]})": round(v, 3)
                            for k, v in list(rep["joint_limit_share"].items())[:3]},
        "reach": reach_summary(rep["reach"]), "trunk_fit": trunk_fit_cm(motion, rep, robot_name),
        "time_scale_needed": need, "time_scale_needed_by": rep["time_scale_needed_by"],
        "static_torque_margin": _static_margin(traj, robot_name), "torque_relief": rep.get("torque_relief"),
        "pin_repair": rep.get("pin_repair"),
        "base_acceleration_m_s2": {"robot": base_acceleration(traj),
                                   "human_pelvis_scaled": human_pelvis_acceleration(motion, rep, traj.rate)},
    }
    if need is not None and not math.isfinite(need):
        row["why"] = rep.get("time_scale_unreachable")
    if need is None or (not math.isfinite(need) and cfg.get("torque_relief") in ("on", "off")):
        row["preflight"] = "no time scale helps"  # the search would retarget the same way once more
        return row
    cpu = time.process_time()
    found = RileyRetargeter(RileyConfig(plot=False, time_scale=0.0, **cfg)).retarget(motion, ctx)  # the search
    search_cpu_s = time.process_time() - cpu
    robot = load_robot(robot_name)
    try:
        preflight(found, robot, Limits(velocity=robot.velocity_limits, effort=robot.effort_limits, check_zmp=False))
        verdict = "pass"
    except InputError as err:
        verdict = f"refused: {err}"
    row.update({"time_scale_found": found.report["time_scale"], "tries": len(found.report["time_scale_search"]),
                "needed_in_search": [t["time_scale_needed"] for t in found.report["time_scale_search"]],
                "scales_in_search": [t["time_scale"] for t in found.report["time_scale_search"]],
                "time_scale_bracket": found.report.get("time_scale_bracket"), "search_cpu_s": round(search_cpu_s, 2),
                "static_torque_margin_at_scale": _static_margin(found, robot_name),
                "torque_relief_at_scale": found.report.get("torque_relief"),
                "preflight": verdict, "rms_at_scale_cm": round(found.report["keypoint_rms_m"] * 100, 3),
                "reachable_rms_at_scale_cm": _cm(found.report["reach"]["reachable_rms_m"]),
                "reach_at_scale": reach_summary(found.report["reach"]),
                "penetration_at_scale_mm": round(found.report["penetration_max_mm"], 3),
                "violations_at_scale": found.report["joint_limit_violations"],
                "skate_at_scale_mm": round(found.report["foot_skate_mean_mm"], 3),
                "sole_pose_at_scale": sole_pose_summary(found.report),
                "base_acceleration_at_scale_m_s2": {
                    "robot": base_acceleration(found),
                    "human_pelvis_scaled": human_pelvis_acceleration(motion, found.report, found.rate)}})
    return row


def sole_pose_summary(report: Mapping[str, Any]) -> dict[str, Any]:
    """The held soles' pose in the human's stance frames (:mod:`plugins.riley.quality`): the corner slip's mean and
    max [mm/frame] and, per sole, the tilt's 99th percentile and max [deg] over every stance frame, then with the
    touchdown leads left out (``after_lead``)."""
    tilt = report["stance_tilt_deg"]
    return {"corner_slip_mean_mm": round(report["corner_slip_mean_mm"], 3),
            "corner_slip_max_mm": round(report["corner_slip_max_mm"], 2),
            "stance_tilt_deg": {side: [round(t["p99"], 2), round(t["max"], 2)] for side, t in tilt.items()},
            "stance_tilt_after_lead_deg": {side: [round(t["p99_after_lead"], 2), round(t["max_after_lead"], 2)]
                                           for side, t in tilt.items() if "p99_after_lead" in t}}


def _cm(value: float | None) -> float | None:
    return None if value is None else round(value * 100, 3)


def reach_summary(reach: Mapping[str, Any]) -> dict[str, Any]:
    """The reach report's (:mod:`plugins.riley.reach`) share of reachable keypoint-frames, where the reachable
    frames' squared error lies (too fast, in flight, in flight with a joint at a position limit; the RMS over the
    rest), the frames beyond the robot's trunk, and the three keypoints worst over their reachable frames [cm]; beside
    the reachable RMS, the RMS with the classes of e6ca2b4 only and with each later class left in, and the
    keypoint-frames each of those classes leaves out."""
    split = reach["reachable_error"]
    worst = sorted(((k, e["reachable_rms_m"]) for k, e in reach["by_keypoint"].items()
                    if e["reachable_rms_m"] is not None), key=lambda kv: -kv[1])[:3]
    trunk = reach.get("trunk")
    return {"reachable_share": round(reach["reachable_share"], 3),
            "reachable_rms_e6ca2b4_cm": _cm(reach.get("reachable_rms_m_e6ca2b4")),
            "reachable_rms_without_cm": {k: _cm(v) for k, v in reach.get("reachable_rms_m_without", {}).items()},
            "class_frames": reach.get("class_frames"),
            "too_fast_share": round(split["too_fast_share"], 3), "flight_share": round(split["flight_share"], 3),
            "flight_at_limit_share": round(split.get("flight_at_limit_share", float("nan")), 3),
            "rms_neither_cm": _cm(split["rms_m_neither"]),
            "trunk_frames_beyond": None if not trunk else trunk["frames_beyond"],
            "worst_reachable_cm": {k: _cm(v) for k, v in worst}}


def trunk_fit_cm(motion: Any, report: Mapping[str, Any], robot_name: str) -> dict[str, Any] | None:
    """The robot's trunk fitted freely to the human's (:func:`plugins.riley.trunk.trunk_fit`) in every frame whose
    trunk keypoints are valid: per trunk keypoint the fit's RMS [cm] (what the robot's trunk could reach, its pelvis
    placed anywhere) beside the retarget's; the share of frames the fit leaves a keypoint beyond the RMS target, and
    the human's twist (median and 90th percentile, degrees) beside the robot's range. None for a robot whose trunk is
    not fitted. The targets are the scaled keypoints (:mod:`plugins.riley.scaling`; the rigid fit ignores riley's
    vertical shift)."""
    import numpy as np

    from plugins.riley import POINT_WEIGHTS, robot_targets
    from plugins.riley.dropouts import fill_dropouts
    from plugins.riley.markerset import choose_markerset, compute_keypoints
    from plugins.riley.reach import chains
    from plugins.riley.scaling import human_lengths, robot_lengths, scale_keypoints
    from plugins.riley.trunk import trunk_fit, trunk_model, twist_angle

    robot = load_robot(robot_name)
    ms = choose_markerset(motion, report["marker_set"])
    filled, _ = fill_dropouts(motion, ms)
    human, ok = compute_keypoints(filled, ms)
    skip = int(report.get("dropped_leading_frames", 0))
    human, ok = {k: np.asarray(v)[skip:] for k, v in human.items()}, {k: np.asarray(v)[skip:] for k, v in ok.items()}
    targets, _, _ = scale_keypoints(human, human_lengths(human, ok), robot_lengths(robot, robot.pose_q("stand")))
    kps = [k for k in POINT_WEIGHTS if k in targets]
    model = trunk_model(robot, kps, chains(robot, kps))
    if model is None:
        return None
    x = np.stack([targets[k] for k in model.keypoints], axis=1)
    valid = np.all([ok[k] for k in model.keypoints], axis=0)
    res = trunk_fit(model, x, valid)[valid]
    goal = robot_targets(robot)["keypoint_rms_m"]
    twist = np.abs(np.degrees(twist_angle(x[valid], model.keypoints)))
    return {"fit_rms_cm": {k: round(float(np.sqrt(np.mean(res[:, i] ** 2))) * 100, 2)
                           for i, k in enumerate(model.keypoints)},
            "retarget_rms_cm": {k: round(report["keypoint_rms_by_name_m"][k] * 100, 2) for k in model.keypoints},
            "frames_beyond_share": round(float(np.mean(np.any(res - model.resolution > goal, axis=1))), 3),
            "human_twist_deg": [round(float(np.median(twist)), 1), round(float(np.percentile(twist, 90)), 1)],
            "robot_twist_range_deg": model.twist_range_deg}


def base_acceleration(traj: Any) -> dict[str, float]:
    """[m/s²] the floating base's acceleration ``|Δ² p| · rate²`` of ``traj``: max and 99th percentile."""
    import numpy as np

    acc = np.linalg.norm(np.diff(np.asarray(traj.base_pos, dtype=float), 2, axis=0), axis=1) * traj.rate**2
    return {"max": round(float(acc.max(initial=0.0)), 1),
            "p99": round(float(np.percentile(acc, 99)) if acc.size else 0.0, 1)}


def human_pelvis_acceleration(motion: Any, report: Mapping[str, Any], rate: float) -> dict[str, float]:
    """[m/s²] the demonstration's pelvis keypoint scaled by the report's ``root_ratio`` (riley's pelvis target), its
    acceleration at ``rate`` (the output's: the clip's over the time scale), max and 99th percentile over the frames
    whose three pelvis samples are valid (after the report's dropped leading frames)."""
    import numpy as np

    from plugins.riley.dropouts import fill_dropouts
    from plugins.riley.markerset import choose_markerset, compute_keypoints

    ms = choose_markerset(motion, report["marker_set"])
    filled, _ = fill_dropouts(motion, ms)
    human, ok = compute_keypoints(filled, ms)
    skip = int(report.get("dropped_leading_frames", 0))
    pelvis, valid = np.asarray(human["pelvis"])[skip:] * report["root_ratio"], np.asarray(ok["pelvis"])[skip:]
    acc = np.linalg.norm(np.diff(pelvis, 2, axis=0), axis=1) * rate**2
    acc = acc[valid[:-2] & valid[1:-1] & valid[2:]]
    return {"max": round(float(acc.max(initial=0.0)), 1),
            "p99": round(float(np.percentile(acc, 99)) if acc.size else 0.0, 1)}


def _static_margin(traj: Any, robot_name: str) -> float:
    """min over frames and joints of 1 − |static torque| / limit (:func:`pipeline.robot.feasibility.torques`): < 0
    where a pose held still needs more than a joint's limit (no time scale helps), ``TORQUE_MARGIN`` where the
    retargeter's torque relief holds them at its cap."""
    import numpy as np

    from pipeline.robot import feasibility

    robot = load_robot(robot_name)
    qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
    still = feasibility.torques(robot, qs, traj.rate)[1]
    return round(float((1 - np.abs(still) / robot.effort_limits).min()), 4)


def run(clips: tuple[str, ...] = HUMAN_CLIPS, **cfg: Any) -> Iterator[dict[str, Any]]:
    for name in clips:
        yield audit(name, **cfg)


def parse_options(args: Sequence[str]) -> dict[str, Any]:
    """``NAME=VALUE`` arguments: ``robot_name`` and riley's options, each value read as TOML (else a string) and
    coerced to the option's type by :func:`pipeline.config.build_options` (a ConfigError names a bad key or value)."""
    from pipeline.config import build_options

    table: dict[str, Any] = {}
    for arg in args:
        key, text = arg.split("=", 1)
        try:
            table[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            table[key] = text
    robot = table.pop("robot_name", None)
    cfg = build_options(RileyConfig, table, "retarget", "riley")
    return {**{k: getattr(cfg, k) for k in table}, **({} if robot is None else {"robot_name": str(robot)})}


if __name__ == "__main__":
    import json

    from pipeline.errors import ConfigError

    names = tuple(a for a in sys.argv[1:] if "=" not in a) or HUMAN_CLIPS
    try:
        options = parse_options([a for a in sys.argv[1:] if "=" in a])
    except ConfigError as err:
        print(f"error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    for line in run(names, **options):
        print(json.dumps(line), flush=True)
