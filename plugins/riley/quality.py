"""The retargeting quality report: keypoint error, limits, velocities, foot skate, penetration; plots.

``joint_acceleration_peak_rad_s2`` is the largest joint acceleration (second differences times rate²), at
``joint_acceleration_peak_frame`` (the middle frame of the three) on ``joint_acceleration_peak_joint``: the
frame-to-frame velocity flips that riley's ``acceleration`` / ``acceleration_limit`` options remove.

``joint_limit_share`` gives, per joint, the fraction of frames it sits at a position limit (within 1e-6 rad; joints
never at one are left out), ``joint_limit_side`` which of its limits that is (``lower``, ``upper`` or ``both``; e.g.
a waist that cannot lean back sits at its lower one), ``frames_at_a_limit_share`` the fraction with any joint at
one. ``joint_limit_human`` (:mod:`.limits`) says per joint at a limit whether the human is beyond the robot's range
there (a real limit) or inside it (an artefact of the retarget): ``at_limit``, ``human_beyond`` /
``upstream_beyond`` / ``human_inside`` (shares of the frames at the limit), ``human_beyond_range`` (share of all
frames); a joint at a limit in more than :data:`plugins.riley.limits.NOTE_SHARE` of the frames gets a note.
``reach`` (:mod:`.reach`) says per keypoint in which frames its target is out of the robot's reach or its chain
at a limit (a keypoint riding on the pelvis: where a leg that stands, or whose sole is on the floor, has a joint at a
limit that blocks it the way its error points), or beyond what the robot's trunk can do (:mod:`.trunk`), and gives
the RMS over the reachable frames (beside it ``reachable_rms_m_e6ca2b4``, with the classes of e6ca2b4 only, and
``reachable_rms_m_without``, with each later class left in),
the issue's "RMS where reachable" (target ``reachable_keypoint_rms_m``, the same goal as ``keypoint_rms_m``); a
keypoint missing the RMS target gets a note saying why. Each retarget's report is of its own output: in a
``time_scale = 0`` search, the output kept (and its report) is the retarget at the time scale reported, so the
targets are judged there, where the velocity bound no longer holds the joints back as it does at time scale 1.

Foot skate (``foot_skate_mean_mm`` / ``_max_mm``) is the sole *centre's* horizontal motion [mm/frame] between
consecutive frames of the human's stance, penetration the lowest sole corner. Neither sees a "held" sole that tilts
or turns about its centre: ``corner_slip_mean_mm`` / ``_p99_mm`` / ``_max_mm`` are, over the same frame pairs, the
largest horizontal motion of any of the sole's 4 corners (rotation included: a yaw of a pinned sole moves its
corners, not its centre), and ``stance_tilt_deg`` per sole (``left``, ``right``) the 99th percentile and the largest
angle [deg] between the sole's normal and the vertical over the human's stance frames (``p99``, ``max``; ``frames``
their count), touchdown leads included; beside them the same with each stance's first ``lead_frames`` (riley's
``touchdown_time``, over which the pinned sole is led onto its locked pose) left out (``p99_after_lead``, ...).
(The human's stance start stands for the pin's, which a sole target on the floor can begin earlier.) Measured on
G1's breakdance at its found time scale 93.4 (8d9fc6f): centre skate 17.6 mm/frame and penetration 0, while the soles
tilt up to 161° and 152° (p99 56° / 66°; 43° / 62° after the leads) and a corner slips 571 mm in a frame at the 99th
percentile (2.45 m at most; mean 19.6 beside the centre's 17.6); at time scale 1 the p99 is 18° (6.6° / 9.5° after
the leads). HOAP-2's walks: < 0.01°. No target: the issue's four (:data:`TARGETS`) stand as they are.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from plugins.riley.limits import limit_breakdown, limit_notes
from plugins.riley.reach import FLOOR_TOL, Chain, Kinematics, reach_notes, reach_report
from plugins.riley.trunk import TrunkModel

# What a good retarget reaches on HOAP-2 (the targets); the report says which are met.
TARGETS = {"keypoint_rms_m": 0.015, "foot_skate_mean_mm": 5.0, "penetration_max_mm": 2.0, "joint_limit_violations": 0}


def quality_report(*, keypoints: list[str], errors: np.ndarray, joint_pos: np.ndarray, joint_names: tuple[str, ...],
                   lower: np.ndarray, upper: np.ndarray, rate: float, sole_pos: np.ndarray, sole_rot: np.ndarray,
                   sole_size: tuple[float, float], stance: np.ndarray,
                   chains: dict[str, Chain], keypoint_targets: np.ndarray, keypoint_positions: np.ndarray,
                   targets: dict[str, float] | None = None, velocity_limit: float = float("inf"),
                   human_angles: tuple[tuple[int, ...], np.ndarray, np.ndarray | None] | None = None,
                   trunk: Callable[[], TrunkModel | None] | None = None,
                   kinematics: Kinematics | None = None, lead_frames: int = 0) -> dict[str, Any]:
    """``errors`` (T, P) [m] keypoint errors; ``sole_pos`` (2, T, 3), ``sole_rot`` (2, T, 3, 3), ``stance`` (2, T);
    ``chains`` (:func:`plugins.riley.reach.chains`), ``keypoint_targets`` and ``keypoint_positions`` (T, P, 3) [m]
    the targets and where the robot put the keypoints; ``human_angles`` (joint indices, (T, J) [rad], (T, J) or
    None) the human's own and world angle of those joints (:func:`plugins.riley.limits.human_joint_angles`), for
    ``joint_limit_human``; ``trunk`` builds the robot's trunk (:func:`plugins.riley.trunk.trunk_model`) for the reach
    report's ``beyond_trunk`` class, fitted whenever given, whatever the RMS (riley gives it for an output that passes
    the feasibility checks at its own time scale, where the targets are judged: a retarget at time scale 1 that needs
    11 pays no fit; the report's ``reachable_rms_m_without`` gives the RMS with the class left in);
    ``kinematics`` the output's configurations, for the supporting legs' limits
    (:class:`plugins.riley.reach.Kinematics`: without it no keypoint is at a limit by a supporting leg);
    ``lead_frames`` the frames of riley's touchdown lead, for ``stance_tilt_deg``'s figures without them."""
    per_kp = np.sqrt(np.mean(errors**2, axis=0))
    worst = int(np.argmax(per_kp))
    violations = int(np.sum((joint_pos < lower - 1e-9) | (joint_pos > upper + 1e-9)))
    vel = np.abs(np.diff(joint_pos, axis=0)) * rate if len(joint_pos) > 1 else np.zeros((1, len(joint_names)))
    peak = vel.max(axis=0)
    acc = np.abs(np.diff(joint_pos, 2, axis=0)) * rate**2 if len(joint_pos) > 2 else np.zeros((1, len(joint_names)))
    acc_at = np.unravel_index(int(np.argmax(acc)), acc.shape)
    corners = batched_sole_corners(sole_pos, sole_rot, sole_size)
    skate_all, slip_all = stance_steps(sole_pos, corners, stance)
    lowest = lowest_corners(sole_pos, sole_rot, sole_size, corners)
    at_limit = (joint_pos <= lower + 1e-6) | (joint_pos >= upper - 1e-6)
    limit_share = at_limit.mean(axis=0)
    goal = {**TARGETS, **(targets or {})}
    rms = float(np.sqrt(np.mean(errors**2)))
    skate_mean = float(skate_all.mean() * 1000) if skate_all.size else 0.0
    penetration = float(max(0.0, -lowest.min()) * 1000)
    at_vel = np.zeros(joint_pos.shape, bool)
    at_vel[1:] = vel >= 0.99 * velocity_limit
    on_floor = lowest <= FLOOR_TOL  # a sole the floor rows hold: it supports the keypoints above their targets
    reach = reach_report(keypoints, chains, keypoint_targets, keypoint_positions, errors, joint_pos, lower, upper,
                         at_vel, goal["keypoint_rms_m"], joint_names, stance=np.asarray(stance, bool),
                         on_floor=on_floor, trunk=None if trunk is None else trunk(), kinematics=kinematics)
    reachable_rms = reach["reachable_rms_m"] if reach["reachable_rms_m"] is not None else float("inf")
    values = (("keypoint_rms_m", rms, "keypoint_rms_m"), ("reachable_keypoint_rms_m", reachable_rms, "keypoint_rms_m"),
              ("foot_skate_mean_mm", skate_mean, "foot_skate_mean_mm"),
              ("penetration_max_mm", penetration, "penetration_max_mm"),
              ("joint_limit_violations", violations, "joint_limit_violations"))
    met = {name: bool(value <= goal[key]) for name, value, key in values}
    notes = [] if all(met.values()) else _why(joint_pos, joint_names, lower, upper, vel, velocity_limit)
    human = {} if human_angles is None else limit_breakdown(joint_pos, lower, upper, human_angles[1],
                                                            human_angles[0], joint_names, human_angles[2])
    notes += limit_notes(human)
    if not met["keypoint_rms_m"]:
        notes += reach_notes(reach, goal["keypoint_rms_m"])
    return {
        "notes": notes,
        "targets": {name: {"value": value, "target": goal[key], "met": met[name]} for name, value, key in values},
        "reach": reach,
        "keypoint_rms_m": rms,
        "keypoint_max_m": float(errors.max()),
        "worst_keypoint": keypoints[worst],
        "worst_keypoint_rms_m": float(per_kp[worst]),
        "keypoint_rms_by_name_m": {k: float(v) for k, v in zip(keypoints, per_kp, strict=True)},
        "joint_limit_violations": violations,
        "joint_velocity_peak_rad_s": float(peak.max()),
        "joint_velocity_peak_joint": joint_names[int(np.argmax(peak))],
        "joint_acceleration_peak_rad_s2": float(acc.max()),
        "joint_acceleration_peak_joint": joint_names[int(acc_at[1])],
        "joint_acceleration_peak_frame": int(acc_at[0]) + 1,
        "foot_skate_mean_mm": skate_mean,
        "foot_skate_max_mm": float(skate_all.max() * 1000) if skate_all.size else 0.0,
        "corner_slip_mean_mm": float(slip_all.mean() * 1000) if slip_all.size else 0.0,
        "corner_slip_p99_mm": float(np.percentile(slip_all, 99) * 1000) if slip_all.size else 0.0,
        "corner_slip_max_mm": float(slip_all.max() * 1000) if slip_all.size else 0.0,
        "stance_tilt_deg": stance_tilt(sole_tilt_deg(sole_rot), stance, lead_frames),
        "penetration_max_mm": penetration,
        "stance_fraction": [float(stance[0].mean()), float(stance[1].mean())],
        "joint_limit_share": {joint_names[j]: float(limit_share[j]) for j in np.argsort(-limit_share)
                              if limit_share[j] > 0},
        "joint_limit_side": _sides(joint_pos, joint_names, lower, upper),
        "frames_at_a_limit_share": float(at_limit.any(axis=1).mean()) if len(joint_pos) else 0.0,
        "joint_limit_human": human,
    }


def _sides(joint_pos: np.ndarray, names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray) -> dict[str, str]:
    """For each joint ever at a position limit: ``lower``, ``upper`` or ``both``."""
    low = np.asarray((joint_pos <= lower + 1e-6).any(axis=0))
    high = np.asarray((joint_pos >= upper - 1e-6).any(axis=0))
    return {names[j]: "both" if low[j] and high[j] else "lower" if low[j] else "upper"
            for j in range(len(names)) if low[j] or high[j]}


def _why(joint_pos: np.ndarray, names: tuple[str, ...], lower: np.ndarray, upper: np.ndarray, vel: np.ndarray,
         velocity_limit: float) -> list[str]:
    """Data-driven reasons for missed targets: joints held at their velocity bound or at a position limit."""
    notes = []
    at_vel = vel >= 0.99 * velocity_limit
    if at_vel.any():
        share = at_vel.mean(axis=0)
        top = ", ".join(f"{names[j]} {share[j]:.0%}" for j in np.argsort(share)[::-1][:3] if share[j] > 0)
        notes.append(f"a joint is at the {velocity_limit:g} rad/s velocity bound in {at_vel.any(axis=1).mean():.0%} "
                     f"of frames (most: {top}): the demonstration is faster than the robot's joints can follow")
    at_pos = (joint_pos <= lower + 1e-6) | (joint_pos >= upper - 1e-6)
    if at_pos.any():
        share = at_pos.mean(axis=0)
        side = _sides(joint_pos, names, lower, upper)
        top = ", ".join(f"{names[j]} {share[j]:.0%} ({side[names[j]]})" for j in np.argsort(share)[::-1][:3]
                        if share[j] > 0)
        notes.append(f"a joint is at a position limit in {at_pos.any(axis=1).mean():.0%} of frames (most: {top}): "
                     "the joint notes say where the human is beyond the robot's range (a real limit) and where not")
    return notes


def plot_report(path: Path, *, rate: float, fit_error: np.ndarray, report: dict[str, Any], sole_pos: np.ndarray,
                stance: np.ndarray, title: str) -> Path:
    t = np.arange(len(fit_error)) / rate
    import matplotlib  # Matplotlib only when plotting: `synergy plugins` imports none of it

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pipeline.plots import legend, save_figure

    fig, axes = plt.subplots(3, 1, figsize=(9, 8))
    axes[0].plot(t, fit_error * 100)
    axes[0].set_ylabel("keypoint RMS [cm]")
    axes[0].set_xlabel("time [s]")
    axes[0].grid(True, alpha=0.3)
    names = list(report["keypoint_rms_by_name_m"])
    axes[1].bar(range(len(names)), [report["keypoint_rms_by_name_m"][n] * 100 for n in names])
    axes[1].set_xticks(range(len(names)), names, rotation=45, ha="right", fontsize=8)
    axes[1].set_ylabel("RMS per keypoint [cm]")
    for side, label in ((0, "left"), (1, "right")):
        axes[2].plot(t, sole_pos[side][:, 2] * 1000, label=f"{label} sole height")
        axes[2].fill_between(t, 0, np.where(stance[side], 5 + 5 * side, np.nan), alpha=0.3, step="mid",
                             label=f"{label} stance")
    axes[2].set_ylabel("sole height [mm]")
    axes[2].set_xlabel("time [s]")
    legend(axes[2], fontsize=8, loc="upper right")
    axes[2].grid(True, alpha=0.3)
    tilt = report.get("stance_tilt_deg", {})
    soles = []  # the second line: how the held soles' corners and normals move (the first stays as wide as before)
    if "corner_slip_mean_mm" in report:
        soles.append(f"corner slip {report['corner_slip_mean_mm']:.2f} mm/frame")
    if tilt:
        soles.append("stance tilt p99 / max " + ", ".join(
            f"{side} {tilt[side]['p99']:.0f}° / {tilt[side]['max']:.0f}°" for side in ("left", "right")))
    second = "\n" + ", ".join(soles) if soles else ""
    fig.suptitle(f"{title}: RMS {report['keypoint_rms_m'] * 100:.2f} cm, skate {report['foot_skate_mean_mm']:.2f} "
                 f"mm/frame, penetration {report['penetration_max_mm']:.2f} mm{second}")
    fig.tight_layout()
    return save_figure(fig, path, dpi=90)


def batched_sole_corners(sole_pos: np.ndarray, sole_rot: np.ndarray, sole_size: tuple[float, float]) -> np.ndarray:
    """(S, T, 4, 3) [m] each sole's four corners (:func:`pipeline.control.support.sole_corners`, same order) in every
    frame of ``sole_pos`` (S, T, 3) and ``sole_rot`` (S, T, 3, 3), in one batched product (the same numbers)."""
    sole_pos, sole_rot = np.asarray(sole_pos, dtype=float), np.asarray(sole_rot, dtype=float)
    hx, hy = sole_size[0] / 2, sole_size[1] / 2
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])  # as sole_corners's
    if sole_pos.shape[1] == 0:
        return np.zeros((*sole_pos.shape[:2], 4, 3))
    return np.asarray(sole_pos[:, :, None, :] + np.matmul(local, np.swapaxes(sole_rot, -1, -2)))


def lowest_corners(sole_pos: np.ndarray, sole_rot: np.ndarray, sole_size: tuple[float, float],
                   corners: np.ndarray | None = None) -> np.ndarray:
    """(S, T) [m] the height of each sole's lowest corner in every frame of ``sole_pos`` (S, T, 3) and ``sole_rot``
    (S, T, 3, 3); ``corners``: their :func:`batched_sole_corners`, where already computed."""
    if corners is None:
        corners = batched_sole_corners(sole_pos, sole_rot, sole_size)
    if corners.shape[1] == 0:
        return np.zeros(corners.shape[:2])
    return np.asarray(corners[..., 2].min(axis=-1))


def stance_steps(sole_pos: np.ndarray, corners: np.ndarray, stance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[m] over every pair of consecutive frames both in a sole's ``stance`` (S, T), both soles' in turn: the
    horizontal motion of the sole's centre (``sole_pos`` (S, T, 3); the foot skate) and the largest horizontal motion
    of any of its ``corners`` (S, T, 4, 3) (:func:`batched_sole_corners`; the corner slip)."""
    skate, slip = [], []
    for side in range(len(stance)):
        both = stance[side][1:] & stance[side][:-1]
        skate.append(np.linalg.norm(np.diff(sole_pos[side][:, :2], axis=0), axis=-1)[both])
        corner_step = np.linalg.norm(np.diff(corners[side][..., :2], axis=0), axis=-1)  # (T - 1, 4)
        slip.append(corner_step[both].max(axis=-1) if both.any() else np.zeros(0))
    return np.concatenate(skate), np.concatenate(slip)


def sole_tilt_deg(sole_rot: np.ndarray) -> np.ndarray:
    """(S, T) [deg] the angle between each sole's normal (its frame's z axis) and the vertical, 0-180 (180: upside
    down), from ``sole_rot`` (S, T, 3, 3)."""
    return np.degrees(np.arccos(np.clip(np.asarray(sole_rot)[..., 2, 2], -1.0, 1.0)))


def after_lead(stance: np.ndarray, lead_frames: int) -> np.ndarray:
    """(S, T) ``stance`` less the first ``lead_frames`` frames of each stance (those over which riley's touchdown
    leads the pinned sole onto its locked pose, :mod:`plugins.riley.touchdown`); a stance at frame 0 has no lead."""
    stance = np.asarray(stance, bool)
    if lead_frames <= 0 or stance.shape[1] == 0:
        return stance.copy()
    t = np.arange(stance.shape[1])
    starts = stance & np.concatenate([np.zeros((len(stance), 1), bool), ~stance[:, :-1]], axis=1)
    starts[:, 0] = False
    begun = np.maximum.accumulate(np.where(starts, t, -lead_frames), axis=1)  # the frame the latest lead began
    return stance & (t - begun >= lead_frames)


def stance_tilt(tilt: np.ndarray, stance: np.ndarray, lead_frames: int = 0) -> dict[str, dict[str, float | int]]:
    """Per sole (``left``, ``right``) the 99th percentile and the largest of ``tilt`` (S, T) [deg] over its
    ``stance`` (S, T) frames (touchdown leads included), ``frames`` their count (0: no stance, the figures 0); with
    ``lead_frames`` > 0 the same again with each stance's first ``lead_frames`` frames left out (``p99_after_lead``,
    ``max_after_lead``, ``frames_after_lead``, ``lead_frames``)."""
    def stats(mask: np.ndarray, side: int, suffix: str) -> dict[str, float | int]:
        values = tilt[side][mask[side]]
        return {f"p99{suffix}": float(np.percentile(values, 99)) if values.size else 0.0,
                f"max{suffix}": float(values.max()) if values.size else 0.0, f"frames{suffix}": int(values.size)}

    stance = np.asarray(stance, bool)
    out = {}
    for side, name in enumerate(("left", "right")):
        out[name] = stats(stance, side, "")
        if lead_frames > 0:
            out[name] |= {**stats(after_lead(stance, lead_frames), side, "_after_lead"), "lead_frames": lead_frames}
    return out
