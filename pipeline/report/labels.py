"""Human-readable names, units and numbers for the report: ``keypoint_rms_m 0.007131`` reads "keypoint RMS
[cm] 0.7131", in the units the plots use; a float never prints in e-notation.

:func:`describe` maps a machine key (``a.b.c``, as :func:`pipeline.report.collect.flatten` makes them) to its
label, unit and the factor that converts the stored value into that unit; :func:`show` formats a value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

NEAR_ZERO = 1e-6
"""Magnitudes below this (in the shown unit) print as "≈ 0": round-off, e.g. a 4e-14 mm penetration."""


@dataclass(frozen=True)
class Label:
    """How one key is shown: ``text`` (with the unit in brackets) and ``scale`` from the stored value."""

    name: str
    unit: str = ""
    scale: float = 1.0

    @property
    def text(self) -> str:
        return f"{self.name} [{self.unit}]" if self.unit else self.name


# Keys (the last dotted part, or the whole key) whose plots use another unit, or whose words need help.
KNOWN: dict[str, Label] = {
    "keypoint_rms_m": Label("keypoint RMS", "cm", 100.0),
    "worst_keypoint_rms_m": Label("worst keypoint RMS", "cm", 100.0),
    "worst_keypoint": Label("worst keypoint"),
    "foot_skate_mean_mm": Label("foot skate, mean", "mm/frame"),
    "penetration_max_mm": Label("floor penetration, max", "mm"),
    "joint_limit_violations": Label("joint-limit violations"),
    "rate_hz": Label("frame rate", "Hz"),
    "points": Label("marker points"),
    "valid_fraction": Label("valid samples", "%", 100.0),
    "repairs.max_frames.of": Label("frames in the source clip"),
    "repairs.max_frames.kept": Label("frames kept (max_frames)"),
    "array recon_error": Label("reconstruction error per M", "rad"),
    "dims": Label("chosen M (features)"),
    "min_support_margin_m": Label("min support margin", "mm", 1000.0),
    "support_margin_min_m": Label("min support margin", "mm", 1000.0),
    "com_over_support_fraction": Label("CoM over the support polygon", "% of frames", 100.0),
    "zmp_inside_fraction": Label("ZMP inside the support polygon", "% of frames", 100.0),
    "feet_on_ground_fraction": Label("a foot on the ground", "% of frames", 100.0),
    "ball_momentum_kg_m_s": Label("ball momentum", "kg·m/s"),
    "com_lowering_pct": Label("CoM lowered", "%"),
    "demonstration_correlation": Label("correlation with the demonstration"),
    "fell": Label("fell"),
    "frames_per_s": Label("speed", "frames/s"),
    "mode": Label("mode"),
}

SUFFIXES: tuple[tuple[str, str, float], ...] = (  # longest first
    ("_kg_m_s", "kg·m/s", 1.0), ("_rad_s", "rad/s", 1.0), ("_m_s", "m/s", 1.0), ("_fraction", "%", 100.0),
    ("_pct", "%", 1.0), ("_rad", "rad", 1.0), ("_deg", "°", 1.0), ("_mm", "mm", 1.0), ("_hz", "Hz", 1.0),
    ("_m", "m", 1.0), ("_s", "s", 1.0), ("_n", "N", 1.0))
WORDS = {"rms": "RMS", "com": "CoM", "zmp": "ZMP", "dt": "Δt", "std": "SD", "max": "max", "min": "min"}


def _words(key: str) -> str:
    return " ".join(WORDS.get(w, w) for w in key.replace("_", " ").split())


GENERIC_PREFIXES = ("", "summary_stats", "report", "motion", "fields")
"""Prefixes that add nothing to a label (``report.keypoint_rms_m`` reads as "keypoint RMS")."""


def describe(key: str) -> Label:
    """The :class:`Label` of a flattened key: a :data:`KNOWN` entry (whole key, then its last part), else its
    words with the unit suffix (``_m``, ``_mm``, ``_s``, ``_hz``, ``_fraction`` ...) turned into ``[unit]``;
    a telling prefix (``time_scale_needed_by.velocity``) is kept in words."""
    if key in KNOWN:
        return KNOWN[key]
    prefix, _, last = key.rpartition(".")
    context = "" if prefix in GENERIC_PREFIXES else _words(prefix.replace(".", " ")) + ": "
    if last in KNOWN:
        known = KNOWN[last]
        return Label(context + known.name, known.unit, known.scale)
    words, unit, scale = last, "", 1.0
    for suffix, name, factor in SUFFIXES:
        if words.endswith(suffix) and len(words) > len(suffix):
            words, unit, scale = words[: -len(suffix)], name, factor
            break
    return Label(context + _words(words), unit, scale)


def number(value: float) -> str:
    """A float for people: 4 significant digits, no e-notation ("≈ 0" below :data:`NEAR_ZERO`, thousands
    grouped from 10 000)."""
    if math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    size = abs(value)
    if size == 0:
        return "0"
    if size < NEAR_ZERO:
        return "≈ 0"
    if size >= 10_000:
        return f"{value:,.0f}"
    digits = max(0, 3 - math.floor(math.log10(size)))
    text = f"{value:.{digits}f}"
    return text.rstrip("0").rstrip(".") if "." in text else text


def show(value: Any, scale: float = 1.0) -> str:
    """``value`` as text, numbers multiplied by ``scale`` (lists element by element, booleans yes/no)."""
    if value is None or value == "":
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int) and scale == 1.0:
        return f"{value:,}" if abs(value) >= 10_000 else str(value)
    if isinstance(value, int | float):
        return number(float(value) * scale)
    if isinstance(value, list | tuple):
        return ", ".join(show(v, scale) for v in value)
    if isinstance(value, str) and scale != 1.0:
        try:
            return number(float(value) * scale)
        except ValueError:
            return value
    return str(value)
