"""``bvh`` ingester: Biovision BVH skeleton motion into a Motion of world joint centres, metres, z up.

- HIERARCHY: ROOT/JOINT/End Site, OFFSET and CHANNELS (any subset, any order, any rotation order per
  joint, names case-insensitive). A joint's local transform is translation (OFFSET + its position
  channels) then the rotations in the listed order: ``Zrotation Yrotation Xrotation`` means
  ``R = Rz @ Ry @ Rx`` (degrees). Forward kinematics is vectorised over frames.
- Points: one per joint (labels = joint names), plus End Sites as ``"<parent>_end"`` when
  ``end_sites`` is True (default). Every point is valid; with ``allow_nan`` a NaN channel only masks
  the points that depend on it (otherwise NaN is an error).
- Rate: ``1 / Frame Time``, snapped to the whole number of Hz whose frame time rounds to the printed
  value (``.0083333`` -> 120 Hz, not 120.0005); ``first_frame`` is 0 (BVH has no frame numbers).
- Up axis: ``up_axis`` ("y" by default, as BVH usually is; "auto" = the tallest extent over the clip,
  :func:`pipeline.axes.detect_up_axis`), rotated to z up with :func:`pipeline.axes.to_z_up`.
- Units -> metres (``scale_to_m`` in ``source``): "m", "cm", "mm", "inch", or "cmu" (the cgspeed
  conversion of the CMU database, 1/0.45 inch = 0.05644 m per unit, as in the CMU FAQ); "height"
  scales so that the rest-pose skeleton's extent along the up axis (joints and End Sites, all
  channels zero) equals ``height``; "auto" (default) takes that rest height H in file units and picks
  the unit above whose scale makes H closest to ``height`` (ratio in log scale), and falls back to
  "height" when even the best unit is off by more than a factor 1.5. cgspeed CMU files (hips about
  16 units high, rest height 24 units) come out as "cmu".
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import Motion
from pipeline.axes import LENGTH_UNITS, detect_up_axis, to_z_up
from pipeline.errors import DataError
from pipeline.gaps import GapOptions
from pipeline.stages import Ingester, StageContext
from pipeline.store import file_sha256

UNIT_SCALE = {**LENGTH_UNITS, "inch": 0.0254, "cmu": 0.0254 / 0.45}
"""Metres per file unit; "cmu" is the cgspeed/CMU ASF length unit (mocap.cs.cmu.edu FAQ: /0.45*0.0254)."""
AUTO_TOLERANCE = 1.5
""""auto" accepts a unit when the rest height it gives is within this factor of ``height``."""
CHANNELS = {f"{a}{kind}": (kind, i) for i, a in enumerate("xyz") for kind in ("position", "rotation")}


@dataclass(frozen=True)
class BvhIngesterConfig(GapOptions):
    up_axis: Literal["auto", "x", "y", "z"] = "y"
    """Vertical axis of the file; "auto" detects it from the joint cloud's largest extent."""
    units: Literal["auto", "m", "cm", "mm", "inch", "cmu", "height"] = "auto"
    """Length unit of OFFSET and position channels (see the module docstring for "auto" and "height")."""
    height: float = 1.7
    """[m] rest-pose skeleton height used by units "auto" (to choose a unit) and "height" (to scale)."""
    end_sites: bool = True
    """Include End Sites as points named "<parent>_end"."""
    allow_nan: bool = False
    """NaN channel values mask the points that depend on them instead of being an error."""
    plot: bool = False
    """Write markers.png beside the artifact."""


@dataclass
class _Joint:
    name: str
    parent: int  # index into the joint list, -1 for the root
    line: int
    end_site: bool = False
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    channels: list[str] = field(default_factory=list)  # names as written, file order
    first: int = 0  # column of the first channel in a frame row


_fail = DataError.in_file


def _parse_hierarchy(source: Path, lines: list[str], start: int, stop: int) -> list[_Joint]:
    """Joints (and End Sites) in file order from ``lines[start:stop]`` (0-based line indices)."""
    tokens = [(tok, n + 1) for n in range(start, stop) for tok in lines[n].split()]
    joints: list[_Joint] = []
    stack: list[int] = []
    pending: int | None = None
    n_channels = 0
    i = 0

    def need(count: int, what: str, line: int) -> list[str]:
        got = [t for t, _ in tokens[i + 1: i + 1 + count]]
        if len(got) < count:
            raise _fail(source, f"line {line}: {what} is incomplete", "complete the HIERARCHY", line=line)
        return got

    while i < len(tokens):
        tok, line = tokens[i]
        key = tok.upper()
        if pending is not None and tok != "{":
            raise _fail(source, f"line {line}: expected '{{' after {joints[pending].name!r}, got {tok!r}",
                        "add the opening brace", line=line)
        if key in ("ROOT", "JOINT", "END"):
            if (key == "ROOT") != (not stack) or (key == "ROOT" and joints) or (stack and joints[stack[-1]].end_site):
                raise _fail(source, f"line {line}: {tok} is not allowed here", "one ROOT first, JOINTs inside "
                            "it, nothing inside an End Site", line=line)
            (name,) = need(1, tok, line)
            if key == "END" and name.upper() != "SITE":
                raise _fail(source, f"line {line}: 'End {name}' should read 'End Site'", "fix the keyword", line=line)
            if key == "END":
                parent = joints[stack[-1]].name
                taken = {j.name for j in joints}
                name = next(c for c in (f"{parent}_end{k or ''}" for k in range(len(joints) + 1)) if c not in taken)
            elif name in {j.name for j in joints}:
                raise _fail(source, f"line {line}: joint name {name!r} is used twice", "rename one", line=line)
            joints.append(_Joint(name, stack[-1] if stack else -1, line, end_site=key == "END"))
            pending, i = len(joints) - 1, i + 2
            continue
        if tok == "{" and pending is not None:
            stack.append(pending)
            pending = None
        elif tok == "}" and stack:
            stack.pop()
        elif key == "OFFSET" and stack:
            values = need(3, "OFFSET", line)
            try:
                joints[stack[-1]].offset = (float(values[0]), float(values[1]), float(values[2]))
            except ValueError:
                raise _fail(source, f"line {line}: OFFSET {' '.join(values)} is not three numbers",
                            "fix the OFFSET line", line=line) from None
            i += 3
        elif key == "CHANNELS" and stack and not joints[stack[-1]].end_site:
            (count,) = need(1, "CHANNELS", line)
            if not count.isdigit():
                raise _fail(source, f"line {line}: CHANNELS count {count!r} is not a number",
                            "write CHANNELS <n> <names>", line=line)
            names = need(int(count) + 1, "CHANNELS", line)[1:]
            for name in names:
                if name.lower() not in CHANNELS:
                    raise _fail(source, f"line {line}: unknown channel name {name!r}", "use Xposition, "
                                "Yposition, Zposition, Xrotation, Yrotation or Zrotation", line=line,
                                channel=name)
            joints[stack[-1]].channels = names
            joints[stack[-1]].first = n_channels
            n_channels += len(names)
            i += len(names) + 1
        else:
            raise _fail(source, f"line {line}: unexpected {tok!r} in HIERARCHY", "check the braces and keywords "
                        "(ROOT, JOINT, End Site, OFFSET, CHANNELS)", line=line)
        i += 1
    if not joints or stack or pending is not None:
        k = stack[-1] if stack else pending
        where = "no ROOT joint" if k is None else f"{joints[k].name!r} (line {joints[k].line}) is never closed"
        raise _fail(source, f"HIERARCHY is incomplete: {where}", "fix the braces", line=stop)
    return joints


def _parse_motion(source: Path, lines: list[str], start: int, joints: list[_Joint]) -> tuple[np.ndarray, str]:
    """(T, C) channel values and the Frame Time text from the MOTION section after ``lines[start]``."""
    header: list[tuple[int, str]] = [(n, s.strip()) for n, s in enumerate(lines[start + 1:], start + 1) if s.strip()]
    frames_m = re.fullmatch(r"Frames:\s*(\d+)", header[0][1], re.I) if header else None
    time_m = re.fullmatch(r"Frame\s+Time:\s*(\S+)", header[1][1], re.I) if len(header) > 1 else None
    if frames_m is None or time_m is None:
        line = header[0][0] + 1 if header else start + 1
        raise _fail(source, f"lines after MOTION (line {line}) must be 'Frames: <n>' and 'Frame Time: <s>'",
                    "add them, as in any BVH file", line=line)
    expected = int(frames_m.group(1))
    rows = [(n, s.split()) for n, s in header[2:]]
    names = [f"{j.name} {c}" for j in joints for c in j.channels]
    width = len(names)
    for f, (n, row) in enumerate(rows):
        if len(row) != width:
            last = f == len(rows) - 1 and len(row) < width
            hint = "the file is truncated: re-export or re-copy it" if last else "fix or remove that row"
            raise _fail(source, f"frame {f} (line {n + 1}) has {len(row)} values, expected {width} (one per "
                        "channel of the HIERARCHY)", hint, frame=f, line=n + 1)
    if len(rows) != expected or not rows:
        what = "truncated: " if len(rows) < expected else ""
        raise _fail(source, f"{what}header says Frames: {expected} but the file holds {len(rows)} frame rows",
                    "re-export or re-copy the file, or correct the Frames: line (there must be at least one)",
                    frames=len(rows))
    try:
        data = np.array([row for _, row in rows], dtype=float).reshape(len(rows), width)
    except ValueError:
        f, c = next((f, c) for f, (_, row) in enumerate(rows) for c, v in enumerate(row) if not _is_float(v))
        raise _fail(source, f"frame {f} (line {rows[f][0] + 1}) has non-numeric value {rows[f][1][c]!r} for "
                    f"channel {names[c]}", "fix the value", frame=f, line=rows[f][0] + 1) from None
    return data, time_m.group(1)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _axis_rotation(axis: int, degrees: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices about axis 0/1/2 by ``degrees`` (T,)."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros((len(a), 3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3  # cyclic, so that R_y = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    out[:, axis, axis] = 1.0
    out[:, i, i], out[:, i, j], out[:, j, i], out[:, j, j] = c, -s, s, c
    return out


def forward_kinematics(joints: list[_Joint], data: np.ndarray) -> np.ndarray:
    """World positions (T, J, 3) in file units and axes of every joint and End Site; ``data`` is (T, C)."""
    t = data.shape[0]
    pos = np.zeros((t, len(joints), 3))
    rot = np.zeros((t, len(joints), 3, 3))
    for k, joint in enumerate(joints):
        local = np.tile(np.array(joint.offset), (t, 1))
        r = np.broadcast_to(np.eye(3), (t, 3, 3))
        for c, name in enumerate(joint.channels):
            kind, axis = CHANNELS[name.lower()]
            if kind == "position":
                local[:, axis] += data[:, joint.first + c]
            else:
                r = r @ _axis_rotation(axis, data[:, joint.first + c])
        if joint.parent < 0:
            pos[:, k], rot[:, k] = local, r
        else:
            pos[:, k] = pos[:, joint.parent] + np.einsum("tij,tj->ti", rot[:, joint.parent], local)
            rot[:, k] = rot[:, joint.parent] @ r
    return pos


def _rate(frame_time: str) -> float:
    """Hz from the Frame Time text, snapped to whole Hz when that rounds to the printed value."""
    dt = float(frame_time)
    digits = re.fullmatch(r"0*\.(\d+)", frame_time)
    whole = round(1.0 / dt)
    if digits and whole > 0 and abs(1.0 / whole - dt) <= 0.5 * 10.0 ** -len(digits.group(1)):
        return float(whole)
    return 1.0 / dt


def choose_scale(rest_height: float, units: str, height: float) -> tuple[str, float]:
    """(units, metres per file unit) for a rest-pose height in file units (see the module docstring)."""
    if units in UNIT_SCALE:
        return units, UNIT_SCALE[units]
    if units == "auto":
        best = min(UNIT_SCALE, key=lambda u: abs(math.log(rest_height * UNIT_SCALE[u] / height)))
        if abs(math.log(rest_height * UNIT_SCALE[best] / height)) <= math.log(AUTO_TOLERANCE):
            return best, UNIT_SCALE[best]
    return "height", height / rest_height


class BvhIngester(Ingester):
    """Read a BVH skeleton animation (forward kinematics, any units) into joint centres in metres, z up."""

    name = "bvh"
    version = "0.1.0"
    suffixes = (".bvh",)
    Config = BvhIngesterConfig
    config: BvhIngesterConfig

    def ingest(self, source: Path, ctx: StageContext) -> Motion:
        cfg = self.config
        lines = self.text_lines(source)
        first = next((n for n, s in enumerate(lines) if s.strip()), None)
        if first is None:
            raise _fail(source, "the file is empty", "re-export or re-copy it")
        motion_at = next((n for n, s in enumerate(lines) if s.split()[:1] == ["MOTION"]), None)
        if lines[first].split()[:1] != ["HIERARCHY"] or motion_at is None:
            part = "HIERARCHY (first line)" if lines[first].split()[:1] != ["HIERARCHY"] else "MOTION section"
            raise _fail(source, f"missing {part} (line {first + 1} reads {lines[first].strip()[:40]!r})",
                        "is this really a BVH file? Re-export it", line=first + 1)
        joints = _parse_hierarchy(source, lines, first + 1, motion_at)
        data, frame_time = _parse_motion(source, lines, motion_at, joints)
        if not (_is_float(frame_time) and float(frame_time) > 0 and math.isfinite(float(frame_time))):
            raise _fail(source, f"Frame Time is {frame_time!r}", "write the seconds per frame (> 0)")
        bad = np.argwhere(~np.isfinite(data))
        if len(bad) and not cfg.allow_nan:
            f, c = (int(x) for x in bad[0])
            chan = [f"{j.name} {ch}" for j in joints for ch in j.channels][c]
            raise _fail(source, f"{len(bad)} non-finite channel values, first at frame {f} ({chan})",
                        "repair the file, or set allow_nan = true in [ingest] to mask the affected points",
                        frame=f, channel=chan)
        points = forward_kinematics(joints, data)
        valid = np.all(np.isfinite(points), axis=-1)
        up = detect_up_axis(points, valid) if cfg.up_axis == "auto" else cfg.up_axis
        rest = forward_kinematics(joints, np.zeros((1, data.shape[1])))[0, :, "xyz".index(up)]
        rest_height = float(rest.max() - rest.min())
        if rest_height <= 0 and cfg.units in ("auto", "height"):
            raise _fail(source, f"the rest-pose skeleton has no extent along {up}", "set [ingest] units")
        units, scale = choose_scale(rest_height, cfg.units, cfg.height)
        keep = [k for k, j in enumerate(joints) if cfg.end_sites or not j.end_site]
        markers = to_z_up(points[:, keep] * scale, up)
        markers[~valid[:, keep]] = np.nan
        motion = Motion(
            markers=markers, valid=valid[:, keep], labels=tuple(joints[k].name for k in keep),
            rate=_rate(frame_time), first_frame=0,
            source={"file": str(source), "sha256": file_sha256(source), "format": "bvh", "units": units,
                    "units_config": cfg.units, "scale_to_m": scale, "rest_height_file_units": rest_height,
                    "rest_height_m": rest_height * scale, "up_axis": up, "up_axis_detected": cfg.up_axis == "auto",
                    "frame_time_s": float(frame_time), "root": joints[0].name,
                    "joints": sum(not j.end_site for j in joints), "end_sites": sum(j.end_site for j in joints),
                    "channels": int(data.shape[1]), "non_finite_values": len(bad)},
        )
        path = ctx.extra_path("markers.png") if cfg.plot else None
        if path is not None:
            from pipeline.plots import plot_markers  # Matplotlib only when plotting

            plot_markers(motion, path)
        return motion


@hookimpl
def synergy_ingesters() -> list[type[Ingester]]:
    return [BvhIngester]
