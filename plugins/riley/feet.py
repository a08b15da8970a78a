"""Stance detection from the human foot markers, and sole targets that neither slide nor sink.

A foot is in stance when its centre (mean of heel and toe) moves slower than ``speed`` [m/s] and its
lowest marker is within ``height`` [m] of the clip's floor (:func:`stance_floor`: where the stance feet
rest); runs shorter than ``min_frames`` are dropped and swing gaps as short are closed.

In stance the robot's sole target is locked on the ground (z = 0), flat: with ``lock = "start"`` where the
stance began, with the human foot's heading at that instant; with ``lock = "median"`` at the median over the
stance of where the scaled ankle puts the sole, and the median heading. The scaled ankle is the chain of the
robot's segment lengths along the human's directions from the scaled pelvis (:mod:`.scaling`), so while the
human's foot rests and the knee bends it moves (the thigh and shank ratios differ): locked at the stance's first
frame the pin is right for that frame only, and the whole leg, the pelvis with it, is pulled off its targets for
the rest of the stance. In swing the target follows the scaled ankle, carried to the sole by the robot's own
ankle-to-sole offset, never below the ground; after lift-off it blends from the locked pose to the swing target
over ``blend`` frames, and with ``lock = "median"`` its position on the floor and its heading blend onto the locked
pose over the ``blend`` swing frames before touchdown (fewer where the swing is shorter; its height stays the swing
target's, so the lead adds no frame held on the floor): the start lock is where the swing target arrives, the median
one is not.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.axes import yaw_rotation
from pipeline.morphology import binary_closing, binary_opening


@dataclass(frozen=True)
class StanceConfig:
    """How stance is found in the demonstration and how a foot leaves it (the retargeter's stance options)."""

    speed: float = 0.35
    """[m/s] a foot may be in stance while its heel-toe centre moves slower than this horizontally."""
    height: float = 0.06
    """[m] ... and while its lowest marker is less than this above the floor."""
    min_frames: int = 4
    """[frames] stance runs shorter than this are dropped, and swing gaps as short are closed."""
    blend: int = 12
    """[frames] after lift-off the sole target blends from the locked pose to the swing target over this many (and,
    with the median lock, before touchdown from the swing target onto the locked pose: :func:`sole_targets`)."""


def detect_stance(heel: np.ndarray, toe: np.ndarray, rate: float, floor: float,
                  settings: StanceConfig) -> np.ndarray:
    """(T,) bool: the foot is on the ground."""
    centre = (heel + toe) / 2
    vel = np.gradient(centre, axis=0) * rate
    speed = np.linalg.norm(vel[:, :2], axis=-1)
    low = np.minimum(heel[:, 2], toe[:, 2]) < floor + settings.height
    stance = (speed < settings.speed) & low
    stance = binary_closing(stance, settings.min_frames) | stance  # scipy.ndimage's, in numpy (pipeline.morphology)
    return binary_opening(stance, settings.min_frames)


def floor_height(heels: list[np.ndarray], toes: list[np.ndarray]) -> float:
    lowest = np.concatenate([np.minimum(h[:, 2], t[:, 2]) for h, t in zip(heels, toes, strict=True)])
    return float(np.nanpercentile(lowest, 5))


def stance_floor(heels: list[np.ndarray], toes: list[np.ndarray], rate: float, settings: StanceConfig) -> float:
    """[m] the floor height of the demonstration: the median lowest marker of the feet in stance.

    A first guess (:func:`floor_height`, the 5th percentile of the lowest foot marker) finds the stance
    frames; the floor is then where the stance feet actually rest, so neither a first frame below the floor
    nor swing frames bias it. Falls back to the first guess when no foot is ever in stance.
    """
    guess = floor_height(heels, toes)
    low = [np.minimum(h[:, 2], t[:, 2])[detect_stance(h, t, rate, guess, settings)]
           for h, t in zip(heels, toes, strict=True)]
    rest = np.concatenate(low)
    rest = rest[np.isfinite(rest)]
    return float(np.median(rest)) if rest.size else guess


LOCKS = ("start", "median")
"""Where a stance's pin is (the module docstring)."""


def sole_targets(ankle: np.ndarray, heading: np.ndarray, stance: np.ndarray, ankle_to_sole: np.ndarray,
                 blend: int, lock: str = "start") -> tuple[np.ndarray, np.ndarray]:
    """Sole positions (T, 3) and rotations (T, 3, 3) from scaled ankle targets and foot headings, each stance
    pinned by ``lock`` (:data:`LOCKS`)."""
    if lock not in LOCKS:
        raise ValueError(f"lock must be one of {', '.join(LOCKS)}, got {lock!r}")
    rot = yaw_rotation(heading)
    pos = ankle + rot @ ankle_to_sole
    pos[:, 2] = np.maximum(pos[:, 2], 0.0)
    out_pos, out_rot = pos.copy(), rot.copy()
    out_h = np.array(heading, dtype=float)  # the target's heading as blended so far ("median": its touchdown leads)
    n = len(stance)
    t = 0
    while t < n:
        if not stance[t]:
            t += 1
            continue
        start = t
        while t < n and stance[t]:
            t += 1
        if lock == "start":
            lock_p, lock_h = np.array([pos[start, 0], pos[start, 1], 0.0]), float(heading[start])
            out_rot[start:t] = rot[start]
        else:
            lock_p = np.array([np.median(pos[start:t, 0]), np.median(pos[start:t, 1]), 0.0])
            lock_h = float(np.median(heading[start:t]))
            out_rot[start:t] = yaw_rotation(np.asarray(lock_h))
            out_h[start:t] = lock_h
            lead = 0  # touchdown: onto the locked pose over the swing frames before it (at most blend)
            while lead < min(blend, start) and not stance[start - lead - 1]:
                lead += 1
            for k in range(start - lead, start):
                a = (start - k) / (lead + 1)  # the swing target's share (as blended after the last lift-off)
                out_pos[k, :2] = a * out_pos[k, :2] + (1 - a) * lock_p[:2]  # its height stays the swing target's
                out_h[k] = a * out_h[k] + (1 - a) * lock_h
                out_rot[k] = yaw_rotation(np.asarray(out_h[k]))
        out_pos[start:t] = lock_p
        for k in range(t, min(n, t + blend)):  # lift-off: blend from the locked pose to the swing target
            if stance[k]:
                break
            a = (k - t + 1) / (blend + 1)
            out_pos[k] = (1 - a) * lock_p + a * pos[k]
            out_h[k] = (1 - a) * lock_h + a * heading[k]
            out_rot[k] = yaw_rotation((1 - a) * lock_h + a * heading[k])
    return out_pos, out_rot


def heading_of(heel: np.ndarray, toe: np.ndarray, min_share: float = 0.5) -> np.ndarray:
    """(T,) yaw [rad] of the heel-to-toe direction, unwrapped.

    Where the foot points steeply up or down (its horizontal heel-to-toe length under ``min_share`` of the
    clip's median), the direction is noise and can swing through 180° in a frame: the yaw is interpolated
    there from the frames around it instead."""
    d = toe - heel
    length = np.hypot(d[:, 0], d[:, 1])
    good = length >= min_share * float(np.median(length))
    yaw = np.unwrap(np.arctan2(d[good, 1], d[good, 0])) if good.any() else np.zeros(0)
    if good.sum() < 2:
        return np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    return np.asarray(np.interp(np.arange(len(d)), np.flatnonzero(good), yaw))
