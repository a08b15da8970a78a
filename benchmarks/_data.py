"""Where the benchmarks find real data: the repository's ``data/`` and ``tests/data/`` (provenance in their
README.md files), never a folder outside the checkout; the optional real evo bags only through
``SYNERGY_EXTERNAL_BAGS`` (GPL-3.0, not in the repository; see tests/plugins/test_rosbag_external.py)."""

from __future__ import annotations

import os
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
FOLDERS = (REPO / "data", REPO / "tests" / "data")
HUMAN_CLIPS = ("btk_pig_fullbody_walk.c3d", "cmu_135_02_karate_empi.c3d", "cmu_85_02_jumptwist.c3d",
               "cmu_85_12_breakdance_sequence.c3d", "cmu_basketball_dribble_shoot.c3d",
               "addbiomech_subject4_squats1.trc", "cmu_12_01_walk.bvh")
"""The 7 human clips of the repository (motion capture of people; the PR2 bag is a robot's joints)."""


def clip(name: str) -> Path:
    """The in-repository path of the data file ``name``: ``data/`` first, then ``tests/data/``; a name in neither
    gives the ``data/`` path, which does not exist (a benchmark then reports itself skipped)."""
    for folder in FOLDERS:
        if (folder / name).exists():
            return folder / name
    return FOLDERS[0] / name


def external_bag(relative: str) -> Path | None:
    """``$SYNERGY_EXTERNAL_BAGS/relative`` when the variable is set and the file exists, else None."""
    root = os.environ.get("SYNERGY_EXTERNAL_BAGS", "")
    path = Path(root) / relative if root else None
    return path if path is not None and path.exists() else None
