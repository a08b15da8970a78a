"""Is a bag's data really z up? A ground plane fitted to the lowest points over time says.

ROS frames are z up (REP-103), but a bag may carry a camera or mocap frame that is y up. For each frame of
the resampled grid the lowest valid point (along the configured up axis) is taken; a plane is fitted to
those points over time (least squares: the normal is the direction of least spread). The check is made only
when the points spread at least ``MIN_SPREAD_M`` in two directions and are flat (third spread under a fifth
of the second); a normal more than ``MAX_TILT_DEG`` from the configured up axis is reported with the axis
nearest to it, to be set as ``[ingest] up_axis``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

MIN_SPREAD_M = 0.1
MAX_TILT_DEG = 30.0
AXES = {"x": 0, "y": 1, "z": 2}


def ground_plane_check(markers: np.ndarray, valid: np.ndarray, up_axis: str) -> dict[str, Any]:
    """``markers`` (T, K, 3) in the bag's axes, ``valid`` (T, K): the fit, and ``warning`` when it disagrees."""
    up = AXES[up_axis]
    rows = valid.any(axis=1)
    if rows.sum() < 10:
        return {"checked": False, "reason": "fewer than 10 frames with a valid point"}
    heights = np.where(valid[rows], markers[rows][..., up], np.inf)
    lowest = markers[rows][np.arange(int(rows.sum())), np.argmin(heights, axis=1)]
    centred = lowest - lowest.mean(axis=0)
    _, spread, vt = np.linalg.svd(centred, full_matrices=False)
    spread = spread / np.sqrt(len(lowest))
    if spread[1] < MIN_SPREAD_M or spread[2] > 0.2 * spread[1]:
        return {"checked": False, "reason": f"the lowest points do not span a plane (spreads "
                f"{', '.join(f'{s:.3f}' for s in spread)} m)"}
    normal = vt[2]
    sign_axis = up if abs(normal[up]) > 1e-6 else int(np.argmax(np.abs(normal)))  # a stable orientation
    normal = normal * (1.0 if normal[sign_axis] >= 0 else -1.0) + 0.0
    tilt = float(np.degrees(np.arccos(min(1.0, abs(float(normal[up]))))))
    nearest = "xyz"[int(np.argmax(np.abs(normal)))]
    out: dict[str, Any] = {"checked": True, "normal": [round(float(v), 4) for v in normal],
                           "tilt_from_up_deg": round(tilt, 2), "nearest_axis": nearest, "frames": len(lowest)}
    if tilt > MAX_TILT_DEG:
        out["warning"] = (f"the ground plane fitted to the lowest points over time has its normal "
                          f"({', '.join(f'{v:.2f}' for v in normal)}) {tilt:.0f} deg from {up_axis}: the bag "
                          f"looks {nearest} up; set [ingest] up_axis = \"{nearest}\" if it is")
    return out
