"""Robot descriptions: a folder under ``models/`` with an MJCF file and a ``robot.toml``.

A robot is data, not code: a second humanoid is a new folder. ``robot.toml`` names the MJCF (read by
both Pinocchio and MuJoCo), the simulation scene, the floating-base body, the soles, semantic
keypoint frames (sites), named poses, the actuator limits (``[limits]``: scalar ``velocity`` [rad/s] and
``effort`` [N·m] for every joint, and optional ``[limits.velocity_per_joint]`` / ``[limits.effort_per_joint]``
tables, joint name -> value, for the joints that differ), the joint groups (``[groups]``: each of
:data:`REQUIRED_GROUPS`, plus any others, a list of joint names) and per-task choices (``[tasks.<task>]``,
read by the task's plugin). Loading checks the groups' form here and their joint names in
:class:`~pipeline.robot.model.Robot`.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pipeline.errors import RobotError
from pipeline.resources import DEFAULT_ROBOT, MODELS, bundled

REQUIRED_GROUPS = ("legs", "left_leg", "right_leg", "arms", "left_arm", "right_arm", "waist", "upper_body")
"""Joint groups every robot.toml declares in ``[groups]`` (the code asks for them); ``hands`` too if it has hand
joints."""

COMPOSED_GROUPS = {"legs": ("left_leg", "right_leg"), "arms": ("left_arm", "right_arm")}
"""A group that is exactly the union of two disjoint others."""

MODELS_DIR = bundled(MODELS)
"""The bundled robots: ``models/`` in a checkout, ``synergy_assets/models`` in an installed wheel."""


@dataclass(frozen=True)
class Pose:
    """A named pose: base position [m], base orientation (w, x, y, z), joint angles [rad] by name."""

    base_pos: tuple[float, float, float]
    base_quat: tuple[float, float, float, float]
    joints: Mapping[str, float]


@dataclass(frozen=True)
class Feet:
    left_sole_site: str
    right_sole_site: str
    left_sole_geom: str
    right_sole_geom: str
    sole_size: tuple[float, float]


@dataclass(frozen=True)
class RobotDescription:
    name: str
    folder: Path
    description: str
    mjcf: Path
    scene: Path
    base_body: str
    base_joint: str
    feet: Feet
    frames: Mapping[str, str]
    poses: Mapping[str, Pose]
    velocity_limit: float
    """[rad/s] ``[limits] velocity``: every joint's velocity limit unless ``velocity_per_joint`` names it."""
    effort_limit: float
    """[N m] ``[limits] effort``: every joint's torque limit unless ``effort_per_joint`` names it."""
    extra: Mapping[str, Any] = field(default_factory=dict)
    groups: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    """Joint group name -> joint names as declared in robot.toml ``[groups]`` (checked against the MJCF by
    :class:`~pipeline.robot.model.Robot`)."""
    tasks: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Task name -> its robot.toml ``[tasks.<task>]`` table (read by the task's plugin)."""
    toml: Path = Path("robot.toml")
    """The robot.toml file this description was read from (error messages name it)."""
    velocity_per_joint: Mapping[str, float] = field(default_factory=dict)
    """Joint name -> [rad/s] from ``[limits.velocity_per_joint]`` (joint names checked by
    :class:`~pipeline.robot.model.Robot`, which exposes the per-joint array ``velocity_limits``)."""
    effort_per_joint: Mapping[str, float] = field(default_factory=dict)
    """Joint name -> [N m] from ``[limits.effort_per_joint]`` (``Robot.effort_limits``)."""


def search_path() -> list[Path]:
    """Folders searched for robots by name: ``$SYNERGY_MODEL_PATH`` (os.pathsep list), then models/."""
    extra = [Path(p) for p in os.environ.get("SYNERGY_MODEL_PATH", "").split(os.pathsep) if p]
    return [*extra, MODELS_DIR]


def available_robots() -> list[str]:
    names: set[str] = set()
    for folder in search_path():
        if folder.is_dir():
            names.update(p.parent.name for p in folder.glob("*/robot.toml"))
    return sorted(names)


def find_robot(name_or_path: str | Path) -> Path:
    """The ``robot.toml`` for a robot name or a folder/file path."""
    candidate = Path(name_or_path)
    if candidate.is_file():
        return candidate
    if (candidate / "robot.toml").is_file():
        return candidate / "robot.toml"
    for folder in search_path():
        toml = folder / str(name_or_path) / "robot.toml"
        if toml.is_file():
            return toml
    raise RobotError(f"unknown robot {str(name_or_path)!r}; available robots: "
                     f"{', '.join(available_robots()) or '(none)'} — or give a folder with a robot.toml",
                     robot=str(name_or_path))


def _req(table: Mapping[str, Any], key: str, path: Path, where: str = "") -> Any:
    if key not in table:
        raise RobotError(f"{path}: missing key {where}{key!r}; see models/{DEFAULT_ROBOT}/robot.toml for the "
                         "format",
                         path=str(path), key=key)
    return table[key]


def _groups(raw: Mapping[str, Any], path: Path) -> dict[str, tuple[str, ...]]:
    """``[groups]``: every required group, each a list of distinct joint names; composed groups are their parts."""
    table = _req(raw, "groups", path)
    fix = "each a list of the MJCF's joint names, as in models/kid/robot.toml"
    if not isinstance(table, Mapping):
        raise RobotError(f"{path}: [groups] must be a table of joint-name lists; {fix}", path=str(path), key="groups")
    groups: dict[str, tuple[str, ...]] = {}
    for name, joints in table.items():
        if not isinstance(joints, list) or not all(isinstance(j, str) for j in joints):
            raise RobotError(f"{path}: [groups] {name} must be a list of joint names; {fix}", path=str(path),
                             key=f"groups.{name}")
        repeated = sorted({j for j in joints if joints.count(j) > 1})
        if repeated:
            raise RobotError(f"{path}: [groups] {name} lists {repeated} more than once; list each joint once",
                             path=str(path), key=f"groups.{name}")
        groups[str(name)] = tuple(joints)
    missing = [g for g in REQUIRED_GROUPS if g not in groups]
    if missing:
        raise RobotError(f"{path}: [groups] lacks {', '.join(missing)}; every robot declares "
                         f"{', '.join(REQUIRED_GROUPS)} (lists of joint names; {fix})", path=str(path),
                         key=f"groups.{missing[0]}")
    for whole, (a, b) in COMPOSED_GROUPS.items():
        if set(groups[a]) & set(groups[b]) or set(groups[whole]) != set(groups[a]) | set(groups[b]):
            raise RobotError(f"{path}: [groups] {whole} must be exactly {a} and {b} together, and {a} and {b} "
                             "must share no joint", path=str(path), key=f"groups.{whole}")
    return groups


def _limit(value: Any, path: Path, key: str, finite: bool = True) -> float:
    """A limit value: a number > 0, finite unless ``finite`` is False (the scalar defaults: ``inf`` means none)."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and float(value) > 0
    if not ok or (finite and not math.isfinite(float(value))):
        raise RobotError(f"{path}: {key} = {value!r} is not a valid limit; give a finite number > 0",
                         path=str(path), key=key, value=str(value))
    return float(value)


def _per_joint(limits: Mapping[str, Any], name: str, path: Path) -> dict[str, float]:
    """``[limits.<name>]``: joint name -> a finite number > 0 (the names are checked against the MJCF later)."""
    table = limits.get(name, {})
    if not isinstance(table, Mapping):
        raise RobotError(f"{path}: [limits.{name}] must be a table of joint name = value, e.g. "
                         f"[limits.{name}] knee = 20.0", path=str(path), key=f"limits.{name}")
    return {str(j): _limit(v, path, f"limits.{name}.{j}") for j, v in table.items()}


def _tasks(raw: Mapping[str, Any], path: Path) -> dict[str, Mapping[str, Any]]:
    tasks = raw.get("tasks", {})
    if not isinstance(tasks, Mapping) or not all(isinstance(t, Mapping) for t in tasks.values()):
        raise RobotError(f"{path}: [tasks] must hold one table per task, e.g. [tasks.punch] arm = \"right_arm\"",
                         path=str(path), key="tasks")
    return {str(k): dict(v) for k, v in tasks.items()}


def load_description(name_or_path: str | Path) -> RobotDescription:
    path = find_robot(name_or_path)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise RobotError(f"{path}: not valid TOML ({exc})", path=str(path)) from None
    folder = path.parent
    feet_raw = _req(raw, "feet", path)
    feet = Feet(
        left_sole_site=_req(feet_raw, "left_sole_site", path, "feet."),
        right_sole_site=_req(feet_raw, "right_sole_site", path, "feet."),
        left_sole_geom=_req(feet_raw, "left_sole_geom", path, "feet."),
        right_sole_geom=_req(feet_raw, "right_sole_geom", path, "feet."),
        sole_size=tuple(_req(feet_raw, "sole_size", path, "feet.")),
    )
    poses = {}
    for pose_name, pose in raw.get("poses", {}).items():
        poses[pose_name] = Pose(base_pos=tuple(_req(pose, "base_pos", path, f"poses.{pose_name}.")),
                                base_quat=tuple(_req(pose, "base_quat", path, f"poses.{pose_name}.")),
                                joints=dict(pose.get("joints", {})))
    limits = raw.get("limits", {})
    if not isinstance(limits, Mapping):
        raise RobotError(f"{path}: [limits] must be a table (velocity = ..., effort = ...)", path=str(path),
                         key="limits")
    mjcf = folder / _req(raw, "mjcf", path)
    scene = folder / raw.get("scene", _req(raw, "mjcf", path))
    for file in (mjcf, scene):
        if not file.is_file():
            raise RobotError(f"{path}: names {file.name}, which does not exist in {folder}", path=str(path))
    known = {"name", "description", "mjcf", "scene", "base_body", "base_joint", "feet", "frames", "poses",
             "limits", "groups", "tasks"}
    return RobotDescription(
        name=str(raw.get("name", folder.name)), folder=folder, description=str(raw.get("description", "")),
        mjcf=mjcf, scene=scene, base_body=_req(raw, "base_body", path),
        base_joint=_req(raw, "base_joint", path), feet=feet, frames=dict(raw.get("frames", {})),
        poses=poses, velocity_limit=_limit(limits.get("velocity", math.inf), path, "limits.velocity", False),
        effort_limit=_limit(limits.get("effort", math.inf), path, "limits.effort", False),
        extra={k: v for k, v in raw.items() if k not in known}, groups=_groups(raw, path), tasks=_tasks(raw, path),
        toml=path, velocity_per_joint=_per_joint(limits, "velocity_per_joint", path),
        effort_per_joint=_per_joint(limits, "effort_per_joint", path),
    )
