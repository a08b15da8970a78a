"""Which way is up in a C3D file, and the rule that decided it.

1. the config's ``up_axis`` when it is not "auto";
2. ``POINT:Y_SCREEN`` (C3D User Guide: X_SCREEN is the file axis drawn pointing right on screen, Y_SCREEN
   the one drawn pointing up, e.g. "+Z"), unless the labelled head stands at least 0.25 m BELOW the feet
   along it (median over frames) and rule 3 is confident: then rule 3 decides (a screen axis that is
   merely horizontal to the head-feet line is trusted: a subject may lie down);
3. anatomy on labelled markers: the signed axis along which head markers (``*FHD``, ``*BHD``, ``HEAD``,
   ``C7``...) stand highest above foot markers (``*TOE``, ``*HEE``, ``*ANK``...), median over frames;
   confident when it is at least 0.25 m and twice any other axis;
4. the largest robust spread (5th-95th percentile, median over frames) of the labelled markers only
   (unlabelled points far away cannot dominate it); positive sign.

Up axes are "x", "y", "z" or "-x", "-y", "-z".
"""

from __future__ import annotations

import re

import numpy as np

from pipeline.axes import to_z_up

UPPER = re.compile(r"(FHD|BHD|HEAD|VERTEX|^C7$|TOPH)", re.IGNORECASE)
LOWER = re.compile(r"(TOE|HEE|ANK|MT[1-5]|MTH|MET[1-5]|FOOT)", re.IGNORECASE)
_SCREEN = re.compile(r"^\s*([+-]?)\s*([XYZ])\s*$", re.IGNORECASE)


def screen_up(y_screen: str) -> str | None:
    """The up axis that a ``POINT:Y_SCREEN`` value names ("+Z" -> "z", "-Y" -> "-y"), None if unreadable."""
    m = _SCREEN.match(y_screen)
    if m is None:
        return None
    return ("-" if m.group(1) == "-" else "") + m.group(2).lower()


def anatomical_up(points: np.ndarray, valid: np.ndarray,
                  labels: list[str]) -> tuple[str, bool, np.ndarray] | None:
    """Rule 3 on (T, K, 3) points in metres: (axis, confident, median head-minus-feet vector), None when head
    or feet are not labelled."""
    upper = [k for k, lab in enumerate(labels) if UPPER.search(lab)]
    lower = [k for k, lab in enumerate(labels) if LOWER.search(lab)]
    if not upper or not lower:
        return None
    idx = np.arange(0, points.shape[0], max(1, points.shape[0] // 400))
    up_mean, low_mean = _masked_mean(points[idx][:, upper], valid[idx][:, upper]), \
        _masked_mean(points[idx][:, lower], valid[idx][:, lower])
    diffs = (up_mean - low_mean)[np.isfinite(up_mean[:, 0]) & np.isfinite(low_mean[:, 0])]
    if not len(diffs):
        return None
    med = np.median(diffs, axis=0)
    order = np.argsort(-np.abs(med))
    best, second = float(abs(med[order[0]])), float(abs(med[order[1]]))
    axis = ("-" if med[order[0]] < 0 else "") + "xyz"[int(order[0])]
    return axis, best >= 0.25 and best >= 2.0 * second, med


def _masked_mean(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(T, 3) mean of the valid points of each frame, NaN where none is valid."""
    n = valid.sum(axis=1)
    total = np.where(valid[..., None], np.nan_to_num(points), 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n[:, None] > 0, total / np.maximum(n, 1)[:, None], np.nan)


def spread_up(points: np.ndarray, valid: np.ndarray) -> str:
    """Rule 4: the axis of largest robust spread of the given points ("z" when nothing is valid)."""
    spreads = []
    for t in range(0, points.shape[0], max(1, points.shape[0] // 200)):
        p = points[t][valid[t]]
        if len(p) >= 3:
            spreads.append(np.percentile(p, 95, axis=0) - np.percentile(p, 5, axis=0))
    if not spreads:
        return "z"
    return "xyz"[int(np.argmax(np.median(np.array(spreads), axis=0)))]


def decide_up(points: np.ndarray, valid: np.ndarray, labels: list[str], labelled: list[bool],
              y_screen: str | None, quirks: list[str]) -> tuple[str, str]:
    """(up axis, rule) by rules 2-4 of the module doc; a screen value overruled by anatomy is a quirk."""
    keep = [k for k, ok in enumerate(labelled) if ok]
    whole = len(keep) == len(labels)
    pts, ok = (points, valid) if whole else (points[:, keep], valid[:, keep])
    names = [labels[k] for k in keep]
    anatomy = anatomical_up(pts, ok, names) if keep else None
    screen = screen_up(y_screen) if y_screen is not None else None
    if y_screen is not None and screen is None:
        quirks.append(f"POINT:Y_SCREEN {y_screen!r} is not an axis; ignored")
    if screen is not None and y_screen is not None:
        along = float(anatomy[2]["xyz".index(screen[-1])]) * (-1.0 if screen.startswith("-") else 1.0) \
            if anatomy is not None else 0.0
        if anatomy is not None and anatomy[1] and anatomy[0] != screen and along <= -0.25:
            quirks.append(f"POINT:Y_SCREEN says {y_screen.strip()} but the head is above the feet along "
                          f"{anatomy[0]}; {anatomy[0]} is used")
            return anatomy[0], "head above feet (labelled markers; POINT:Y_SCREEN overruled)"
        return screen, f"POINT:Y_SCREEN {y_screen.strip()}"
    if anatomy is not None and anatomy[1]:
        return anatomy[0], "head above feet (labelled markers)"
    if keep:
        return spread_up(pts, ok), "largest spread of the labelled markers"
    return spread_up(points, valid), "largest spread of all points (none is labelled)"


def rotate_to_z_up(points: np.ndarray, up: str) -> np.ndarray:
    """Rotate (..., 3) points so that ``up`` ("y", "-z"...) becomes +z; a proper rotation."""
    axis = up.lstrip("-")
    if up.startswith("-"):  # 180 degrees about x (or y for x): the negative axis becomes positive
        sign = np.array([-1.0, 1.0, -1.0]) if axis == "x" else np.array([1.0, -1.0, -1.0])
        points = points * sign
    return to_z_up(points, axis)
