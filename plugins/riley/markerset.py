"""Marker sets: TOML descriptions that turn marker labels into joint centres (keypoints).

A marker set file (shipped: ``plugins/riley/markersets/<name>.toml``; your own: any path, given as
``--set marker_set=PATH``; ``synergy markerset draft CLIP --out PATH`` writes a first one; the format with a
worked example is in docs/marker-sets.md) has:

``version = 2`` (format 2; a file without it is format 1, read the same way with a
:class:`MarkerSetFormatWarning`: convert its limb offsets to segment frames, docs/marker-sets.md).

``[frames.<name>]``: a segment frame from markers (and, in format 2, keypoints defined before the first
keypoint that uses the frame): optional ``origin`` (markers averaged; only for dropout clusters) and two of
``forward``, ``left``, ``up``, each ``{ from = [...], to = [...] }`` (direction from the mean of
``from`` to the mean of ``to``). With ``up`` and ``left``, ``up`` is kept and ``left`` made perpendicular to it
(with ``forward`` and ``left``, ``forward`` is kept; with ``forward`` and ``up``, ``up``); the third axis completes a
right-handed frame. A thigh frame: ``up`` from the knee marker to the hip centre, ``left`` the pelvis's left
direction: the thigh's long axis, its medial-lateral axis perpendicular to it. ``rigid = false`` keeps a frame
whose markers lie on different segments out of the dropout clusters (the default for a frame using a keypoint).

``[keypoints.<name>]``: ``markers = [...]`` (labels or earlier keypoints, averaged), optional
``offset = [x, y, z]`` [m] in the axes of ``frame`` (forward, left, up of the segment frame named; ``"world"`` for
world axes),
optional ``scale = ["A", "B"]`` multiplying the offset by the median A–B distance (e.g. pelvis width
for hip-centre regressions), optional ``optional = true`` (left out when its markers are absent).

Optional top-level ``clusters = [["A", "B", "C", "D"], ...]``: rigid marker groups, besides the segment
frames' markers, from which a dropped marker is rebuilt (:mod:`.dropouts`).

The keypoints a retargeter needs are ``pelvis, left_hip, right_hip, left_knee, right_knee, left_ankle,
right_ankle, left_heel, right_heel, left_toe, right_toe, chest, left_shoulder, right_shoulder,
left_elbow, right_elbow, left_hand, right_hand`` and optionally ``head``.
"""

from __future__ import annotations

import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.artifacts import Motion
from pipeline.errors import DataError
from pipeline.resources import MARKERSETS, bundled
from plugins.riley.markerset_check import check_tables

MARKERSET_DIR = bundled(MARKERSETS, "markersets")
FORMAT = 2
"""The marker-set format this version writes and reads without a warning."""
LIMBS = ("knee", "ankle", "elbow", "hand", "shoulder")
"""Keypoints (by name ending) on a limb: their offsets belong in the limb segment's frame, not the pelvis's."""
REQUIRED = ("pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
            "left_heel", "right_heel", "left_toe", "right_toe", "chest", "left_shoulder", "right_shoulder",
            "left_elbow", "right_elbow", "left_hand", "right_hand")


class MarkerSetFormatWarning(UserWarning):
    """A marker set in an older format: still read, with the conversion to make."""


@dataclass(frozen=True)
class MarkerSet:
    name: str
    path: Path
    frames: Mapping[str, Mapping[str, Any]]
    keypoints: Mapping[str, Mapping[str, Any]]
    clusters: tuple[tuple[str, ...], ...] = ()
    """Extra rigid marker groups (top-level ``clusters = [[...], ...]``) for rebuilding dropouts."""
    version: int = FORMAT

    def frame_names(self, frame: str) -> list[str]:
        """The markers and keypoints frame ``frame`` is built from (origin first)."""
        spec = self.frames[frame]
        names = list(spec.get("origin", []))
        for axis in ("forward", "left", "up"):
            if axis in spec:
                names += list(spec[axis]["from"]) + list(spec[axis]["to"])
        return names

    def rigid_frames(self) -> list[str]:
        """The frames whose markers are one rigid cluster: ``rigid``, by default those using no keypoint."""
        return [f for f, spec in self.frames.items()
                if spec.get("rigid", not any(m in self.keypoints for m in self.frame_names(f)))]

    def labels_needed(self, include_optional: bool = False) -> set[str]:
        """The marker labels a motion must have: those of every keypoint (optional ones only with
        ``include_optional``) and of every frame but one that only optional keypoints use."""
        names: set[str] = set()
        optional_only = {f for f in self.frames if not include_optional
                         and any(spec.get("frame") == f for spec in self.keypoints.values())
                         and all(spec.get("optional") for spec in self.keypoints.values() if spec.get("frame") == f)}
        for frame in self.frames:
            if frame in optional_only:
                continue
            names.update(m for m in self.frame_names(frame) if m not in self.keypoints)
        for spec in self.keypoints.values():
            if spec.get("optional") and not include_optional:
                continue
            names.update(m for m in spec["markers"] if m not in self.keypoints)
            names.update(spec.get("scale", []))
        return names

    def missing(self, labels: set[str]) -> list[str]:
        return sorted(self.labels_needed() - labels)


def available_markersets() -> list[str]:
    return sorted(p.stem for p in MARKERSET_DIR.glob("*.toml"))


def markerset_files(name_or_path: str) -> tuple[Path, ...]:
    """The files a ``marker_set`` option reads: the one it names (a path, or a shipped set by name), or with "auto"
    every shipped set (which one fits depends on all of them)."""
    if name_or_path == "auto":
        return tuple(sorted(MARKERSET_DIR.glob("*.toml")))
    path = Path(name_or_path)
    return (path if path.is_file() else MARKERSET_DIR / f"{name_or_path}.toml",)


def load_markerset(name_or_path: str) -> MarkerSet:
    path = Path(name_or_path)
    if not path.is_file():
        path = MARKERSET_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise DataError(f"unknown marker set {name_or_path!r}; available: {', '.join(available_markersets())} "
                        "(or give the path of a marker-set TOML file)", markerset=name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{path}: not valid TOML ({exc}); fix the line it names (docs/marker-sets.md)",
                        path=str(path)) from None
    check_tables(path, raw)
    missing = [k for k in REQUIRED if k not in raw.get("keypoints", {})]
    if missing:
        raise DataError(f"{path}: marker set lacks keypoints {missing}; every marker set defines "
                        f"{', '.join(REQUIRED)}", path=str(path))
    version = raw.get("version", 1)
    if isinstance(version, bool) or version not in (1, FORMAT):
        raise DataError(f"{path}: version = {version!r} is no marker-set format this Synergy reads; use version = "
                        f"{FORMAT} (docs/marker-sets.md)", path=str(path), key="version")
    if version == 1:
        _warn_format_1(path, raw["keypoints"])
    return MarkerSet(name=str(raw.get("name", path.stem)), path=path, frames=raw.get("frames", {}),
                     keypoints=raw["keypoints"], clusters=tuple(tuple(c) for c in raw.get("clusters", [])),
                     version=int(version))


def _warn_format_1(path: Path, keypoints: Mapping[str, Mapping[str, Any]]) -> None:
    """Format 1 (no ``version``): the limb offsets were given in the pelvis frame; say which and what to do."""
    pelvis_limbs = [k for k, spec in keypoints.items()
                    if "offset" in spec and spec.get("frame") == "pelvis" and k.endswith(LIMBS)]
    what = (f"its limb offsets ({', '.join(pelvis_limbs)}) are in the pelvis frame, which is only right while the "
            "limb points along the pelvis; give each in its segment's frame (thigh, shank, thorax: "
            "docs/marker-sets.md, 'Segment frames') and ") if pelvis_limbs else ""
    warnings.warn(f"{path}: marker-set format 1 (no version key); {what}add version = {FORMAT} at the top. Read as "
                  "written for now.", MarkerSetFormatWarning, stacklevel=3)


def choose_markerset(motion: Motion, requested: str) -> MarkerSet:
    """The requested marker set, or with "auto" the first whose markers are all in the motion."""
    labels = set(motion.labels)
    file = motion.source.get("file", "motion")
    if requested != "auto":
        ms = load_markerset(requested)
        missing = ms.missing(labels)
        if missing:
            raise DataError(f"{file}: markers {missing} of marker set {ms.name!r} are missing; edit a copy of "
                            f"{ms.path} (or run `synergy markerset draft {file} --out my_set.toml`) that maps them "
                            f"to this file's labels ({', '.join(sorted(labels)[:12])}...) and retarget with "
                            "--set marker_set=my_set.toml", path=str(file), missing=missing)
        return ms
    best: tuple[int, MarkerSet] | None = None
    for name in available_markersets():
        ms = load_markerset(name)
        missing = ms.missing(labels)
        if not missing:
            return ms
        if best is None or len(missing) < best[0]:
            best = (len(missing), ms)
    assert best is not None
    ms = best[1]
    raise DataError(f"{file}: no marker set matches its labels; closest is {ms.name!r}, which misses "
                    f"{ms.missing(labels)}; run `synergy markerset draft {file} --out my_set.toml`, check it "
                    "(docs/marker-sets.md) and retarget with --set marker_set=my_set.toml",
                    path=str(file), missing=ms.missing(labels))


def _mean(names: list[str], cols: Mapping[str, np.ndarray]) -> np.ndarray:
    return np.mean([cols[n] for n in names], axis=0)


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.asarray(v / np.where(n > 1e-12, n, 1.0))


def segment_frame(spec: Mapping[str, Any], cols: Mapping[str, np.ndarray]) -> np.ndarray:
    """(T, 3, 3) rotation whose columns are forward, left, up."""
    axes = {a: _unit(_mean(spec[a]["to"], cols) - _mean(spec[a]["from"], cols))
            for a in ("forward", "left", "up") if a in spec}
    if "forward" in axes and "left" in axes:
        x = axes["forward"]
        z = _unit(np.cross(x, axes["left"]))
        y = np.cross(z, x)
    elif "left" in axes and "up" in axes:
        z = axes["up"]
        x = _unit(np.cross(axes["left"], z))
        y = np.cross(z, x)
    elif "forward" in axes and "up" in axes:
        z = axes["up"]
        y = _unit(np.cross(z, axes["forward"]))
        x = np.cross(y, z)
    else:
        raise DataError(f"a segment frame needs two of forward, left, up; got {sorted(axes)}")
    return np.stack([x, y, z], axis=-1)


def compute_keypoints(motion: Motion, ms: MarkerSet) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Keypoint positions name -> (T, 3) [m] and validity name -> (T,) from the motion's markers."""
    cols = {lab: motion.markers[:, k] for k, lab in enumerate(motion.labels)}
    ok = {lab: motion.valid[:, k] for k, lab in enumerate(motion.labels)}
    frames: dict[str, np.ndarray] = {}
    points: dict[str, np.ndarray] = {}
    valid: dict[str, np.ndarray] = {}

    def frame_of(name: str, kp: str) -> np.ndarray:
        """Segment frame ``name``, built when keypoint ``kp`` first needs it (from markers and earlier keypoints)."""
        if name not in frames:
            if name not in ms.frames:
                raise DataError(f"{ms.path}: keypoint {kp!r} has frame = {name!r}, which is no [frames.*] table "
                                f"(frames: {', '.join(ms.frames) or 'none'}; or \"world\")", path=str(ms.path))
            later = [m for m in ms.frame_names(name) if m in ms.keypoints and m not in points]
            if later:
                raise DataError(f"{ms.path}: [frames.{name}] uses keypoints {later}, not defined before keypoint "
                                f"{kp!r}, which needs the frame; define them above it (or use markers)",
                                path=str(ms.path))
            frames[name] = segment_frame(ms.frames[name], {**cols, **points})
        return frames[name]

    for kp, spec in ms.keypoints.items():
        sources = list(spec["markers"])
        frame_name = spec.get("frame", "world")
        frame_markers = [m for m in (ms.frame_names(frame_name) if frame_name in ms.frames else [])
                         if m not in ms.keypoints]  # a frame's keypoints: their order is checked by frame_of
        absent = sorted({m for m in [*sources, *spec.get("scale", []), *frame_markers] if m not in cols
                         and m not in points})
        if absent:
            if spec.get("optional"):
                continue
            via = f" (its frame {frame_name!r} included)" if frame_name in ms.frames else ""
            raise DataError(f"{motion.source.get('file', 'motion')}: keypoint {kp!r} of marker set {ms.path} needs "
                            f"{absent}{via}, which the motion lacks; map them in a copy of the set (or mark the "
                            "keypoint optional = true) and retarget with --set marker_set=my_set.toml",
                            keypoint=kp, missing=absent)
        src = {**cols, **points}
        src_ok = {**ok, **valid}
        p = _mean(sources, src)
        v = np.all([src_ok[m] for m in sources], axis=0)
        if "offset" in spec:
            offset = np.asarray(spec["offset"], dtype=float)
            if "scale" in spec:
                a, b = spec["scale"]
                dist = np.linalg.norm(cols[a] - cols[b], axis=-1)
                offset = offset * float(np.nanmedian(np.where(ok[a] & ok[b], dist, np.nan)))
            p = p + (offset if frame_name == "world" else frame_of(frame_name, kp) @ offset)
        points[kp] = p
        valid[kp] = v & np.all(np.isfinite(p), axis=-1)
    return points, valid
