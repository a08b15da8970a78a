"""Gait figures of a rollout: how far each sole slides while it is on the ground, how far the robot went."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Vec = NDArray[np.float64]


def foot_slip(soles: ArrayLike, contacts: ArrayLike) -> tuple[float, float]:
    """Largest and mean sliding [m] of the soles over their stance intervals.

    ``soles`` (T, 2, 2): horizontal sole positions; ``contacts`` (T, 2): sole on the ground. For each
    uninterrupted stance interval, the sliding is the largest horizontal distance of the sole from where it
    touched down. Returns (0, 0) without stance.
    """
    p = np.asarray(soles, dtype=float)
    c = np.asarray(contacts, dtype=bool)
    slides: list[float] = []
    for side in range(c.shape[1]):
        t = 0
        while t < len(c):
            if not c[t, side]:
                t += 1
                continue
            end = t
            while end < len(c) and c[end, side]:
                end += 1
            slides.append(float(np.max(np.linalg.norm(p[t:end, side] - p[t, side], axis=1))))
            t = end
    return (max(slides), float(np.mean(slides))) if slides else (0.0, 0.0)


def travel(base_pos: ArrayLike) -> Vec:
    """Horizontal displacement (2,) [m] of the base from the first to the last sample."""
    b = np.asarray(base_pos, dtype=float)
    return np.asarray(b[-1, :2] - b[0, :2])


def touchdowns(contacts: ArrayLike, rate: float, min_air: float = 0.1) -> int:
    """Number of touch-downs in ``contacts`` (T, 2) sampled at ``rate`` [Hz]: a sole comes down after at least
    ``min_air`` [s] off the ground (shorter gaps are contact chatter, not steps)."""
    c = np.asarray(contacts, dtype=bool)
    need = max(1, round(min_air * rate))
    count = 0
    for side in range(c.shape[1]):
        air = 0
        for on in c[:, side]:
            if on:
                count += int(air >= need)
                air = 0
            else:
                air += 1
    return count
