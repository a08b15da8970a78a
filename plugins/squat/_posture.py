"""The demonstration's posture at each squat depth: the target of the squat's null-space pull (``xi_target``).

The squat task (the CoM over the soles, the soles held) leaves the arms, and much of the waist, in its null space:
they barely move the CoM. Eq. 5.7 alone then moves them as little as the basis allows: with a feature space close
to joint space (the default selection) not at all, as the minimum-norm squat (Fig. 5.3), and the rate-level plan
drifts in that null space instead (the posture does not come back). The arm motion of the human's squat is in
that null space, so only the null-space term of eq. 5.8 can bring it in: ξ pulls the posture towards the human's
at the same depth.

The demonstration's joint angles are averaged in ``bins`` equal bins of its normalised CoM lowering
(:func:`plugins.squat._compare.depth_profile`: 0 standing, 1 its deepest, each bin relative to the standing bin);
the target at squat phase p in [0, 1] (the commanded lowering over its maximum) is the robot's start posture plus
the human's displacement at normalised depth p, linear between the bin centres (0 at p = 0, the last bin's beyond
its centre). So the robot stands in its own start pose, and at the bottom of its squat is pulled towards its start
pose moved as the human's joints move from standing to the human's deepest squat. The task keeps priority: only
the part of the pull in the task's null space acts.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from plugins.squat._compare import com_height_above_soles, depth_profile

if TYPE_CHECKING:
    from pipeline.artifacts import RobotTrajectory
    from pipeline.robot.model import Robot

Vec = NDArray[np.float64]

BINS = 20
"""Depth bins of the demonstration's posture table (1346 frames of the shared squat: about 67 a bin)."""


def demonstration_posture(robot: Robot, demo: RobotTrajectory, start: ArrayLike,
                          bins: int = BINS) -> Callable[[float], Vec]:
    """The null-space target (module docstring): phase p in [0, 1] -> joint angles (n,) [rad], ``start`` (n,) the
    robot's start joint angles; raises InputError (from the depth profile) when the demonstration does not squat."""
    qs = np.array([robot.q(p, o, j) for p, o, j in zip(demo.base_pos, demo.base_quat, demo.joint_pos, strict=True)])
    table = depth_profile(demo.joint_pos, com_height_above_soles(robot, qs), bins=bins)
    depths = np.concatenate([[0.0], (np.arange(bins) + 0.5) / bins])
    table = np.vstack([np.zeros(table.shape[1]), table])
    q_start = np.asarray(start, dtype=float)

    def posture(phase: float) -> Vec:
        p = float(np.clip(phase, 0.0, 1.0))
        return np.asarray(q_start + np.array([np.interp(p, depths, column) for column in table.T]))

    return posture
