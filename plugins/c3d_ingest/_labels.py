"""Point labels of a C3D file: which label belongs to which point, and names that are unique.

- ``POINT:LABELS`` holds up to 255 labels; more points continue in ``POINT:LABELS2``, ``LABELS3``...;
- only the first ``POINT:USED`` labels name points (labels past the used count are stale and ignored);
- a point without a label (no LABELS group, too few labels, a blank label) is named ``P001``, ``P002``...
  after its 1-based index;
- a label that occurs again is kept and made unique by its occurrence: ``LASI``, ``LASI#2``, ``LASI#3``
  (order of the points in the file), so a marker set that asks for ``LASI`` gets the first.
"""

from __future__ import annotations

import re

from plugins.c3d_ingest._params import Parameters

UNLABELLED = re.compile(r"^(\*\d*|P\d{3,}|C_\d+|M\d{3,}|\d+|unlabel+ed.*|unnamed.*|unknown.*|marker\d*)$",
                        re.IGNORECASE)
"""Names of unlabelled points: Vicon's ``*12``, generated ``P001``, numbers, "Unlabeled 3"..."""


def point_labels(params: Parameters, used: int, quirks: list[str]) -> list[str]:
    """Exactly ``used`` labels, in point order (see the module doc)."""
    labels: list[str] = []
    group = 1
    while True:
        key = "POINT:LABELS" if group == 1 else f"POINT:LABELS{group}"
        if params.get(key) is None:
            break
        labels += params.strings(key)
        group += 1
    if params.get("POINT:LABELS") is None and used:
        quirks.append(f"no POINT:LABELS: the {used} points are named P001...")
    elif len(labels) > used:
        quirks.append(f"{len(labels)} labels for {used} used points: the labels past POINT:USED are ignored")
    elif len(labels) < used:
        quirks.append(f"only {len(labels)} labels for {used} points: the rest are named P{len(labels) + 1:03d}...")
    labels = labels[:used] + [""] * max(used - len(labels), 0)
    blank = [i for i, lab in enumerate(labels) if not lab]
    if blank and len(blank) < used and params.get("POINT:LABELS") is not None:
        quirks.append(f"{len(blank)} points have blank labels: named after their index (P{blank[0] + 1:03d}...)")
    return [lab or f"P{i + 1:03d}" for i, lab in enumerate(labels)]


def make_unique(labels: list[str]) -> tuple[list[str], dict[str, str]]:
    """Labels with repeats renamed ``NAME#2``, ``NAME#3``... and the map new name -> original label."""
    taken = set(labels)
    seen: dict[str, int] = {}
    out: list[str] = []
    renamed: dict[str, str] = {}
    for lab in labels:
        seen[lab] = seen.get(lab, 0) + 1
        if seen[lab] == 1:
            out.append(lab)
            continue
        n = seen[lab]
        while f"{lab}#{n}" in taken:
            n += 1
        new = f"{lab}#{n}"
        taken.add(new)
        out.append(new)
        renamed[new] = lab
    return out, renamed


def is_labelled(label: str) -> bool:
    """False for the names of unlabelled points (:data:`UNLABELLED`)."""
    return not UNLABELLED.match(label)
