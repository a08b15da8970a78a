"""``synergy markerset draft FILE --out my_set.toml``: a first marker set for a clip's labels.

The clip's labels (any subject prefix such as ``Justin:`` is ignored; anatomical words such as OptiTrack's
``WaistLFront`` or ``LKneeOut`` read as the abbreviations of :data:`WORDS`) are compared with every shipped marker set:
the set whose marker names match best is the template, and each of its markers is mapped to the clip label with
the most similar name (case, separators and ``L``/``Left``/``R``/``Right`` spellings normalised; the names of the
markers at the same place in the other shipped sets count as synonyms). A standing frame (the frame whose feet
are lowest and whose markers are all present) checks the anatomy: a label mapped to a left-side marker must lie
on the left of the pelvis. Every guess is commented in the TOML; a clip label is guessed for one marker only
(the most similar pair first: a sparser lab's ``LWRA`` is not also its missing ``LWRB``). A marker with no match
is left out of a list that has others (an average, an axis end; with a ``CHECK`` comment), an optional keypoint
none of whose markers matches is left out (commented), and any other is left as ``TODO``.
"""

from __future__ import annotations

import difflib
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.artifacts import Motion
from pipeline.errors import DataError
from plugins.riley.markerset import FORMAT, LIMBS, MarkerSet, available_markersets, load_markerset

MATCH = 0.75
"""Least name similarity (0..1, difflib ratio of normalised names) for a guess."""
SYNONYM_MATCH = 0.9
"""Least similarity to a synonym (the same marker's name in another shipped set) for a guess."""


def _other_side(a: str, b: str) -> bool:
    """True when normalised names start with opposite side letters (l vs r)."""
    return {a, b} == {"l", "r"}


@dataclass(frozen=True)
class Draft:
    text: str
    template: str
    todo: list[str]
    guesses: dict[str, tuple[str, float]]


WORDS = {"waistfront": "fwt", "frontwaist": "fwt", "waistback": "bwt", "backwaist": "bwt", "asis": "asi",
         "psis": "psi", "knee": "kne", "kneeout": "kne", "ankle": "ank", "ankleout": "ank", "heel": "hee",
         "toe": "toe", "toein": "toe", "toetip": "toe", "toeout": "mt5", "thigh": "thi", "shin": "shn",
         "shoulder": "sho", "shouldertop": "sho", "elbow": "elb", "elbowout": "elb", "wristout": "wra",
         "wristin": "wrb", "handout": "fin", "uarmhigh": "upa", "upperarm": "upa", "farm": "frm", "forearm": "frm",
         "backtop": "c7", "chest": "clav", "sternum": "strn", "headfront": "fhd", "headback": "bhd"}
"""Anatomical words (with the side taken out, e.g. OptiTrack's ``WaistLFront``, ``LKneeOut``) -> the Vicon-style
abbreviation the shipped sets use; a name that is no such word is compared as written."""


def _norm(name: str) -> str:
    """A label compared by name: subject prefix dropped, lower case, the side as a leading ``l`` / ``r`` (also from
    a side word inside the name), separators removed, an anatomical word of :data:`WORDS` abbreviated."""
    name = name.split(":")[-1]
    words = re.findall(r"[A-Z]?[a-z]+|[A-Z]+(?![a-z])|\d+", name)
    sides = [w for w in words if w.lower() in ("l", "r", "left", "right")]
    rest = "".join(w for w in words if w not in sides).lower()
    if len(sides) == 1 and rest in WORDS:
        return sides[0][0].lower() + WORDS[rest]
    if not sides and rest in WORDS:
        return WORDS[rest]
    name = name.lower()
    name = re.sub(r"^(left|l)[\W_]*", "l", name)
    name = re.sub(r"^(right|r)[\W_]*", "r", name)
    return re.sub(r"[\W_]+", "", name)


def _markers(ms: MarkerSet) -> list[str]:
    """The set's raw marker labels, in file order (keypoints referring to other keypoints left out)."""
    out: list[str] = []
    for frame in ms.frames:
        out += [m for m in ms.frame_names(frame) if m not in ms.keypoints]
    for spec in ms.keypoints.values():
        out += [m for m in spec["markers"] if m not in ms.keypoints] + list(spec.get("scale", []))
    return list(dict.fromkeys(out))


def _synonyms(sets: list[MarkerSet]) -> dict[str, set[str]]:
    """Marker name -> names of the markers in the same keypoint slot of the other shipped sets."""
    slots: dict[tuple[str, int], set[str]] = {}
    for ms in sets:
        for kp, spec in ms.keypoints.items():
            raw = [m for m in spec["markers"] if m not in ms.keypoints]
            for i, m in enumerate(raw):
                slots.setdefault((kp, i if len(raw) > 1 else 0), set()).add(m)
    out: dict[str, set[str]] = {}
    for names in slots.values():
        for n in names:
            out.setdefault(n, set()).update(names)
    return out


def standing_frame(motion: Motion) -> int:
    """A frame with every marker present whose lowest marker is nearest the clip's floor (feet down)."""
    full = np.flatnonzero(motion.valid.all(axis=1))
    frames = full if full.size else np.arange(len(motion.markers))
    low = np.nanmin(motion.markers[frames, :, 2], axis=1)
    spread = np.nanmax(motion.markers[frames, :, 2], axis=1) - low  # standing: tallest
    return int(frames[int(np.argmax(spread - 5 * np.abs(low - np.nanmin(low))))])


def draft(motion: Motion) -> Draft:
    """The draft marker set for ``motion``'s labels (see the module docstring)."""
    file = motion.source.get("file", "motion")
    if not motion.labels:
        raise DataError(f"{file}: has no marker labels (a joint-space clip); `markerset draft` needs a marker "
                        "clip (C3D, TRC or BVH)", path=str(file))
    labels = list(motion.labels)
    norm = {lab: _norm(lab) for lab in labels}
    sets = [load_markerset(n) for n in available_markersets()]
    synonyms = _synonyms(sets)

    def best(name: str, keys: set[str], exclude: set[str]) -> tuple[str | None, float]:
        side = _norm(name)[:1]
        scored = [(max(difflib.SequenceMatcher(None, k, norm[lab]).ratio() for k in keys), lab) for lab in labels
                  if lab not in exclude and not _other_side(side, norm[lab][:1])]
        score, lab = max(scored, default=(0.0, ""))
        return (lab, score) if score >= MATCH else (None, score)

    def coverage(ms: MarkerSet) -> float:  # the template: the set whose own names are closest to the labels
        return float(np.mean([best(m, {_norm(m)}, set())[1] for m in _markers(ms)]))

    template = max(sets, key=coverage)
    frame = standing_frame(motion)
    pos = {lab: motion.markers[frame, k] for k, lab in enumerate(labels)}
    guesses: dict[str, tuple[str, float]] = {}
    pairs = sorted(((difflib.SequenceMatcher(None, _norm(m), norm[lab]).ratio(), -i, m, lab)
                    for i, m in enumerate(_markers(template)) for lab in labels
                    if not _other_side(_norm(m)[:1], norm[lab][:1])), reverse=True)
    used: set[str] = set()
    for score, _, m, lab in pairs:  # first by the template's own names, each label for one marker only ...
        if score < MATCH:
            break
        if m not in guesses and lab not in used:
            guesses[m] = (lab, score)
            used.add(lab)
    todo: list[str] = []
    for m in _markers(template):  # ... then by the names of the same markers in the other sets, stricter
        if m not in guesses:
            found, score = best(m, {_norm(x) for x in synonyms.get(m, set()) - {m}} or {_norm(m)}, used)
            if found is not None and score >= SYNONYM_MATCH:
                guesses[m] = (found, score)
                used.add(found)
            else:
                todo.append(m)
    side_notes = _side_check(template, guesses, pos)
    text, todo = _write(template, guesses, todo, side_notes, file, frame)
    return Draft(text=text, template=template.name, todo=todo, guesses=guesses)


def _side_check(ms: MarkerSet, guesses: dict[str, tuple[str, float]], pos: dict[str, np.ndarray]) -> dict[str, str]:
    """Marker -> a warning where the guessed label lies on the wrong side of the body in the standing frame."""
    lefts = [g[0] for m, g in guesses.items() if _norm(m).startswith("l")]
    rights = [g[0] for m, g in guesses.items() if _norm(m).startswith("r")]
    if not lefts or not rights:
        return {}
    centre_l, centre_r = np.mean([pos[x] for x in lefts], axis=0), np.mean([pos[x] for x in rights], axis=0)
    axis = centre_l - centre_r
    axis[2] = 0.0
    if np.linalg.norm(axis) < 1e-6:
        return {}
    mid = (centre_l + centre_r) / 2
    notes = {}
    for m, (lab, _) in guesses.items():
        side = float((pos[lab] - mid) @ axis)
        if (_norm(m).startswith("l") and side < 0) or (_norm(m).startswith("r") and side > 0):
            notes[m] = f"CHECK: {lab} lies on the other side of the body in the standing frame"
    return notes


def _write(ms: MarkerSet, guesses: dict[str, tuple[str, float]], todo: list[str], notes: dict[str, str],
           file: object, frame: int) -> tuple[str, list[str]]:
    """The draft's TOML text and the markers still left as ``TODO_<name>``: a marker with no label is left out
    of a list that has others (an average, an axis end, a cluster; commented), and an optional keypoint none of
    whose markers has a label is left out (commented); the rest stay ``TODO``."""
    raw = tomllib.loads(ms.path.read_text())

    def name(m: str) -> str:
        return guesses[m][0] if m in guesses else f"TODO_{m}"

    def names(ms_: list[str]) -> str:
        found = [m for m in ms_ if m in guesses or m in raw["keypoints"]]
        kept = found if found else ms_
        return "[" + ", ".join(f'"{name(m) if m not in raw["keypoints"] else m}"' for m in kept) + "]"

    def missing(ms_: list[str]) -> list[str]:
        return [m for m in ms_ if m not in guesses and m not in raw["keypoints"]]

    def unlabelled_optional(spec: Any) -> bool:
        return bool(spec.get("optional")) and not [m for m in spec["markers"] if m in guesses or m in raw["keypoints"]]

    lines = [f"# Draft marker set for {Path(str(file)).name} (synergy markerset draft), standing frame {frame}.",
             f"# Template: the shipped set {ms.name!r} (its markers matched this clip's labels best).",
             "# Check every line marked CHECK or TODO, then retarget with --set marker_set=PATH",
             "# (docs/marker-sets.md describes the format)."]
    old_format = raw.get("version", 1) == 1  # read as written: the same frames, only the version is new
    body = [f"version = {FORMAT}", f'name = "{Path(str(file)).stem}_draft"', ""]
    for fname, spec in raw.get("frames", {}).items():
        body.append(f"[frames.{fname}]")
        lists = [spec.get("origin", [])] + [spec[a][e] for a in ("forward", "left", "up") if a in spec
                                            for e in ("from", "to")]
        gone = sorted({m for group in lists for m in missing(group) if len(missing(group)) < len(group)})
        if gone:
            body.append(f"# CHECK: no label resembles {', '.join(gone)}; left out of this frame's averages")
        if "origin" in spec:
            body.append(f"origin = {names(spec['origin'])}")
        for axis in ("forward", "left", "up"):
            if axis in spec:
                body.append(f"{axis} = {{ from = {names(spec[axis]['from'])}, to = {names(spec[axis]['to'])} }}")
        if "rigid" in spec:
            body.append(f"rigid = {_toml_value(spec['rigid'])}")
        body.append("")
    for kp, spec in raw["keypoints"].items():
        if unlabelled_optional(spec):
            body += [f"# keypoints.{kp} (optional) left out: no label resembles {', '.join(spec['markers'])}", ""]
            continue
        body.append(f"[keypoints.{kp}]")
        for m in spec["markers"]:
            if m in guesses and guesses[m][0] != m:
                body.append(f"# guessed: {guesses[m][0]} for {ms.name}'s {m} (name similarity {guesses[m][1]:.2f})")
            if m in notes:
                body.append(f"# {notes[m]}")
        gone = missing(list(spec["markers"]))
        if gone and len(gone) < len(spec["markers"]):
            body.append(f"# CHECK: no label resembles {', '.join(gone)}; averaged over the other markers")
        body.append(f"markers = {names(list(spec['markers']))}")
        if old_format and "offset" in spec and spec.get("frame") == "pelvis" and kp.endswith(LIMBS):
            body.append(f"# CHECK: the template ({ms.name}, format 1) gives this limb offset in the pelvis frame, "
                        "right only while the limb points along the pelvis; format 2 gives it in the limb's "
                        "segment frame (docs/marker-sets.md, 'Segment frames')")
        for key in ("frame", "offset", "optional"):
            if key in spec:
                body.append(f"{key} = {_toml_value(spec[key])}")
        if "scale" in spec:
            body.append(f"scale = {names(list(spec['scale']))}")
        body.append("")
    text = "\n".join(body)
    still = [m for m in todo if f'"TODO_{m}"' in text]
    if still:
        lines.append(f"# TODO: no label resembles {', '.join(still)}; put the right label in place of TODO_<name>.")
    return "\n".join([*lines, text]), still


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)
