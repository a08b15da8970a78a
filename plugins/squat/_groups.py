"""Range of motion per joint group, robot against the demonstration (the claim of dissertation sec. 5.4).

"The squatting motion [in joint space, minimum norm] was achieved without using the arms, while keeping body in
upright. On the contrary, the motion operated in the feature space does use arms and other joints as in the
human's demonstration." Measured directly: each joint's range of motion is the spread between the 1st and the
99th percentile of its angle over a trajectory [rad] (robust to single-frame spikes); a group's range is the sum
over its joints. ``ratio`` is the robot's group range over the retargeted demonstration's (1: as much motion as
the human in that group; None when the human does not move it; the robot's squat is usually shallower, so compare
a group's ratio with the legs').

Groups are robot.toml ``[groups]`` legs, waist, arms and, when declared, hands; joints in none of them form
``other``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from pipeline.robot.model import Robot


Vec = NDArray[np.float64]

ROM_GROUPS = ("legs", "waist", "arms", "hands")
"""The robot.toml groups whose range of motion is reported (first group wins for a joint in two)."""


def joint_groups(robot: Robot) -> dict[str, list[int]]:
    """Group name -> joint indices of :data:`ROM_GROUPS` (those declared) and ``other``; no empty groups."""
    declared = [g for g in ROM_GROUPS if g in robot.description.groups]
    out: dict[str, list[int]] = {g: [] for g in (*declared, "other")}
    members = {g: set(robot.joint_group(g)) for g in declared}
    for j, name in enumerate(robot.joint_names):
        out[next((g for g in declared if name in members[g]), "other")].append(j)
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
