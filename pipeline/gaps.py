"""Gaps in mocap: found, reported, and never silently dropped.

A gap is a run of invalid samples of one marker. Every ingester's config carries the policy
(:class:`GapOptions`), applied after the file is read:

- ``"mask"`` (default): gaps stay invalid (NaN, ``valid`` False) and are listed in ``motion.repairs``;
- ``"error"``: any gap is an error naming the markers and frame ranges;
- ``"fill"``: interior gaps up to ``max_gap`` seconds are filled by a cubic spline through the valid
  samples of that marker and marked valid; what was filled (and what could not be) is recorded.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from pipeline.artifacts import Motion
from pipeline.errors import DataError


@dataclass(frozen=True)
class GapOptions:
    """Gap handling shared by every ingester (inherit it in the plugin's Config)."""

    gaps: Literal["mask", "error", "fill"] = "mask"
    """What to do with invalid samples: keep them masked, fail, or fill short interior gaps."""
    max_gap: float = 0.1
    """[s] longest gap that "fill" fills."""


def find_gaps(valid: np.ndarray) -> list[tuple[int, int]]:
    """Runs of False in a (T,) mask as half-open frame ranges [start, end)."""
    edges = np.diff(np.r_[0, (~np.asarray(valid, bool)).astype(np.int8), 0])
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def gap_table(motion: Motion) -> dict[str, list[list[int]]]:
    """Marker -> list of [first_frame, last_frame] (inclusive, file frame numbers) of its gaps."""
    out: dict[str, list[list[int]]] = {}
    for k, label in enumerate(motion.labels):
        runs = find_gaps(motion.valid[:, k])
        if runs:
            out[label] = [[motion.first_frame + s, motion.first_frame + e - 1] for s, e in runs]
    return out


def _describe(table: dict[str, list[list[int]]], limit: int = 4) -> str:
    parts = []
    for label, runs in list(table.items())[:limit]:
        spans = ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in runs[:3])
        parts.append(f"{label} (frames {spans}{', ...' if len(runs) > 3 else ''})")
    more = f" and {len(table) - limit} more markers" if len(table) > limit else ""
    return "; ".join(parts) + more


def apply_gap_policy(motion: Motion, options: Any) -> Motion:
    """Apply the config's gap policy (options without gap fields mean "mask")."""
    policy = getattr(options, "gaps", "mask")
    max_gap = float(getattr(options, "max_gap", 0.1))
    table = gap_table(motion)
    file = motion.source.get("file", "motion")
    if not table:
        return dataclasses.replace(motion, repairs={**motion.repairs, "gaps": {}, "gap_policy": policy})
    if policy == "error":
        raise DataError(f"{file}: gaps in {len(table)} markers: {_describe(table)}; set [ingest] gaps = \"fill\" "
                        "(with max_gap) to fill short gaps, or gaps = \"mask\" to keep them masked",
                        path=str(file), gaps=table)
    if policy == "mask":
        return dataclasses.replace(motion, repairs={**motion.repairs, "gaps": table, "gap_policy": "mask"})
    markers = np.array(motion.markers)
    valid = np.array(motion.valid)
    limit = max(1, round(max_gap * motion.rate))
    t = np.arange(markers.shape[0], dtype=float)
    filled: dict[str, list[list[int]]] = {}
    for k, label in enumerate(motion.labels):
        ok = valid[:, k]
        if ok.sum() < 4:
            continue
        spline = None
        for start, end in find_gaps(ok):
            interior = start > 0 and end < len(ok)
            if not interior or end - start > limit:
                continue
            if spline is None:
                from scipy.interpolate import CubicSpline  # SciPy on first use: `synergy plugins` needs none

                spline = CubicSpline(t[ok], markers[ok, k], axis=0)
            markers[start:end, k] = spline(t[start:end])
            valid[start:end, k] = True
            filled.setdefault(label, []).append([motion.first_frame + start, motion.first_frame + end - 1])
    repaired = dataclasses.replace(motion, markers=markers, valid=valid)
    left = gap_table(repaired)
    return dataclasses.replace(repaired, repairs={**motion.repairs, "gap_policy": "fill", "max_gap_s": max_gap,
                                                  "method": "cubic spline per marker over its valid samples",
                                                  "filled": filled, "gaps": left})


def motion_summary(motion: Motion) -> dict[str, Any]:
    """What ``synergy ingest`` prints: points, frames, rate, duration, gaps per marker, units, axes."""
    table = gap_table(motion)
    return {
        "points": len(motion.labels),
        "frames": int(motion.markers.shape[0]),
        "rate_hz": motion.rate,
        "duration_s": round(motion.duration, 6),
        "first_frame": motion.first_frame,
        "valid_fraction": float(motion.valid.mean()) if motion.valid.size else 0.0,
        "gaps_per_marker": {label: len(runs) for label, runs in table.items()},
        "units": motion.source.get("units"),
        "up_axis": motion.source.get("up_axis"),
        "up_axis_rule": motion.source.get("up_axis_rule"),
        "format": motion.source.get("format"),
        "repaired": list(motion.repairs.get("quirks", [])),
        "warnings": list(motion.repairs.get("warnings", [])),
    }
