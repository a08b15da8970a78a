"""The gain of the squat's null-space pull ξ for a robot: the option given, or its robot.toml's, or 0.

``xi_gain = "auto"`` (the squat executor's default) reads robot.toml ``[tasks.squat] xi_gain``; a robot that
states none gets :data:`DEFAULT_XI_GAIN`, 0: ξ = 0, the feature space alone (eq. 5.7), the dissertation's
headline as issue #22 asks of it. A robot whose arms lie in the squat task's null space and that wants them moved
as the human's states its gain there (eq. 5.8's null-space term; the pattern of riley's ``trunk_lean_share``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Literal

from pipeline.errors import RobotError

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

DEFAULT_XI_GAIN = 0.0
"""[1/s] The gain where neither the option nor robot.toml states one: no pull (eq. 5.7 alone)."""

KEY = "xi_gain"
"""The key of robot.toml ``[tasks.squat]`` read for ``xi_gain = "auto"``."""


def squat_xi_gain(robot: Robot, value: float | Literal["auto"]) -> tuple[float, str]:
    """(gain [1/s], where it came from, in words) for the squat on ``robot``: ``value`` when it is a number (the
    option), else robot.toml ``[tasks.squat] xi_gain`` when the robot states it (a number >= 0, else a
    :class:`RobotError` naming the file and the key), else :data:`DEFAULT_XI_GAIN`."""
    if value != "auto":
        return float(value), "the option xi_gain"
    table = robot.description.tasks.get("squat", {})
    toml = robot.description.toml
    if KEY not in table:
        return DEFAULT_XI_GAIN, f"the default: {robot.name}'s robot.toml [tasks.squat] states no {KEY}"
    found = table[KEY]
    if isinstance(found, bool) or not isinstance(found, float | int) or not 0 <= found < math.inf:
        raise RobotError(f"{toml}: [tasks.squat] {KEY} = {found!r} must be a number >= 0 (the squat's null-space "
                         "pull gain [1/s]; 0: no pull), or leave it out for 0", path=str(toml),
                         key=f"tasks.squat.{KEY}", value=found)
    return float(found), f"{robot.name}'s robot.toml [tasks.squat] {KEY}"
