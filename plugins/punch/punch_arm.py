"""The robot's punching arm, read from robot.toml ``[tasks.punch]``: no joint, site or geom name lives in code.

``arm`` names a ``[groups]`` group (the arm's joints), ``hand`` and ``shoulder`` name ``[frames]`` keypoints,
``fist_geom`` the collision geom whose most forward point places the ball, ``ready_arm`` (joint -> angle [rad], the
arm's joints only) the start of the ready-pose IK, and ``length_scale`` (default 1) the factor on the punch's
distances (:class:`~plugins.punch.options.PunchMotionConfig` bias, amplitude and hand drop, stated for the
dissertation's HOAP-2 arm) for this robot's arm, and ``servo_compliance`` (default false) whether the punch
offsets the servo targets by their static deflection (:class:`~plugins.punch.options.PunchEnvConfig` ``compliance``;
a heavy robot on soft servos sags and rocks on its ankles without it). A missing or bad entry is a RobotError
naming robot.toml, the key and the fix.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco

from pipeline.errors import RobotError
from pipeline.robot.model import Robot

REQUIRED = ("arm", "hand", "shoulder", "fist_geom", "ready_arm")
EXAMPLE = 'e.g. [tasks.punch] arm = "right_arm", hand = "right_hand" (see models/kid/robot.toml)'


@dataclass(frozen=True)
class PunchArm:
    joints: tuple[str, ...]
    """The punching arm's joints, in the robot's joint order."""
    indices: tuple[int, ...]
    """Their indices in the joint vector."""
    hand_frame: str
    """Site of the hand the punch moves."""
    shoulder_frame: str
    """Site of the punching arm's shoulder."""
    fist_geom: str
    """MuJoCo geom of the fist."""
    ready: Mapping[str, float]
    """Joint -> angle [rad] the ready-pose IK starts from (arm joints only)."""
    length_scale: float
    """Factor on the punch's distances for this robot's arm (1 for the arm they are stated for)."""
    servo_compliance: bool = False
    """The punch compensates this robot's servo compliance (whatever ``[learn.env] compliance`` says)."""


@functools.lru_cache(maxsize=16)
def punch_arm(robot: Robot) -> PunchArm:
    """The punching arm of ``robot`` from its robot.toml ``[tasks.punch]`` (module docstring), checked once per
    robot."""
    toml = robot.description.toml
    table: Mapping[str, Any] = robot.description.tasks.get("punch", {})
    missing = [k for k in REQUIRED if k not in table]
    if missing:
        raise RobotError(f"{toml}: [tasks.punch] lacks {', '.join(missing)}; the punch needs {', '.join(REQUIRED)}; "
                         f"{EXAMPLE}", path=str(toml), key=f"tasks.punch.{missing[0]}")
    joints = robot.joint_group(str(table["arm"]))
    ready = table["ready_arm"]
    if not isinstance(ready, Mapping) or set(ready) - set(joints) or not all(
            isinstance(v, int | float) for v in ready.values()):
        raise RobotError(f"{toml}: [tasks.punch] ready_arm must map joints of the {table['arm']} group "
                         f"({', '.join(joints)}) to angles [rad]; got {ready!r}", path=str(toml),
                         key="tasks.punch.ready_arm")
    scale = table.get("length_scale", 1.0)
    if not isinstance(scale, int | float) or not scale > 0:
        raise RobotError(f"{toml}: [tasks.punch] length_scale must be a number > 0 (1: the punch's distances as "
                         f"stated), got {scale!r}", path=str(toml), key="tasks.punch.length_scale")
    compliance = table.get("servo_compliance", False)
    if not isinstance(compliance, bool):
        raise RobotError(f"{toml}: [tasks.punch] servo_compliance must be true or false, got {compliance!r}",
                         path=str(toml), key="tasks.punch.servo_compliance")
    fist = str(table["fist_geom"])
    if mujoco.mj_name2id(robot.mj_model, mujoco.mjtObj.mjOBJ_GEOM, fist) < 0:
        raise RobotError(f"{toml}: [tasks.punch] fist_geom = {fist!r} is no geom of {robot.description.mjcf.name}; "
                         "name the hand's collision geom", path=str(toml), key="tasks.punch.fist_geom")
    return PunchArm(joints=joints, indices=robot.joint_group_indices(str(table["arm"])),
                    hand_frame=robot.keypoint_frame(str(table["hand"])),
                    shoulder_frame=robot.keypoint_frame(str(table["shoulder"])), fist_geom=fist,
                    ready={str(k): float(v) for k, v in ready.items()}, length_scale=float(scale),
                    servo_compliance=compliance)
