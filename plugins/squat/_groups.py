"""Range of motion per joint group, robot against the demonstration (the claim of dissertation sec. 5.4).

"The squatting motion [in joint space, minimum norm] was achieved without using the arms, while keeping body in
upright. On the contrary, the motion operated in the feature space does use arms and other joints as in the
human's demonstration." Measured directly: each joint's range of motion is the spread between the 1st and the
99th percentile of its angle over a trajectory [rad] (robust to single-frame spikes); a group's range is the sum
over its joints. ``ratio`` is the robot's group range over the retargeted demonstration's (1: as much motion as
the human in that group; None when the human does not move it; the robot's squat is usually shallower, so compare
a group's ratio with the legs').

Groups come from robot.toml ``[groups]`` (group name -> list of joint names or glob patterns) when it has one,
otherwise from joint-name patterns (:data:`NAME_GROUPS`); joints in no group form ``other``.
"""

from __future__ import annotations

import fnmatch
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError

Vec = NDArray[np.float64]

NAME_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("legs", ("*hip*", "*knee*", "*ankle*", "*toe*")),
    ("waist", ("*waist*", "*torso*", "*chest*", "*trunk*", "*spine*")),
    ("arms", ("*shoulder*", "*elbow*", "*wrist*")),
    ("head", ("*neck*", "*head*")),
)
"""Default groups by joint-name pattern, first match wins (HOAP-2: 12 leg joints, waist_pitch, 8 arm joints)."""


def joint_groups(joint_names: Sequence[str], declared: Mapping[str, Any] | None = None) -> dict[str, list[int]]:
    """Group name -> joint indices from ``declared`` (robot.toml [groups]) or :data:`NAME_GROUPS`; no empty groups."""
    if declared:
        bad = [g for g, v in declared.items() if not isinstance(v, list | tuple) or not all(isinstance(p, str)
                                                                                          for p in v)]
        if bad:
            raise InputError(f"robot.toml [groups] {bad} must each be a list of joint names or glob patterns, e.g. "
                             "arms = [\"*shoulder*\", \"*elbow*\"]", groups=bad)
        rules = tuple((str(g), tuple(v)) for g, v in declared.items())
    else:
        rules = NAME_GROUPS
    out: dict[str, list[int]] = {g: [] for g, _ in rules}
    out["other"] = []
    for j, name in enumerate(joint_names):
        group = next((g for g, pats in rules if any(fnmatch.fnmatchcase(name, p) for p in pats)), "other")
        out[group].append(j)
    return {g: idx for g, idx in out.items() if idx}


def joint_ranges(joints: ArrayLike) -> Vec:
    """(n,) [rad] 1st-to-99th-percentile range of each joint over the frames of ``joints`` (T, n)."""
    j = np.asarray(joints, dtype=float)
    return np.asarray(np.percentile(j, 99, axis=0) - np.percentile(j, 1, axis=0))


def group_ranges(robot_joints: ArrayLike, demo_joints: ArrayLike, groups: Mapping[str, Sequence[int]]
                 ) -> dict[str, float | None]:
    """Summary entries ``rom_<group>_rad``, ``rom_<group>_demo_rad`` and ``rom_<group>_ratio`` (module docstring)."""
    mine, theirs = joint_ranges(robot_joints), joint_ranges(demo_joints)
    out: dict[str, float | None] = {}
    for g, idx in groups.items():
        a, b = float(mine[list(idx)].sum()), float(theirs[list(idx)].sum())
        out[f"rom_{g}_rad"] = a
        out[f"rom_{g}_demo_rad"] = b
        out[f"rom_{g}_ratio"] = a / b if b > 0 else None
    return out
