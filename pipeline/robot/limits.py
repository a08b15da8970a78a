"""The joint-limit check: every frame's joint angles inside the robot's limits (robot.toml / the MJCF ranges).

One definition for everything that plays or streams a trajectory (the mujoco executor, servo playback, the
hardware preflight). ``tol`` [rad] admits rounding at a limit; NaN is outside every range.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from pipeline.errors import InputError
from pipeline.robot.model import Robot

TOLERANCE = 1e-6
"""[rad] how far past a limit a joint angle still counts as at it."""


def check_joint_limits(joint_pos: ArrayLike, robot: Robot, tol: float = TOLERANCE) -> None:
    """Raise InputError naming the first frame and joint of ``joint_pos`` (T, n) outside the limits of ``robot``
    (its value, the limits and the fix; evidence: frame, joint, limit, value, count of bad entries)."""
    q = np.asarray(joint_pos, dtype=float)
    bad = ~((q >= robot.lower - tol) & (q <= robot.upper + tol))  # NaN is outside every range
    if np.any(bad):
        frame, joint = (int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"trajectory frame {frame}: joint {robot.joint_names[joint]} = {q[frame, joint]:.4f} rad "
                         f"is outside its limits [{robot.lower[joint]:.4f}, {robot.upper[joint]:.4f}]; clip or "
                         "re-retarget it", frame=frame, joint=robot.joint_names[joint], limit="position",
                         value=float(q[frame, joint]), count=int(bad.sum()))
