"""Robot models: descriptions, Pinocchio kinematics, the matching MuJoCo model.

The names are imported on first use, so that ``pipeline.robot.description`` (finding a robot by name, as a config
check does) loads neither MuJoCo nor Pinocchio (issue #24: ``synergy batch``'s main process).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from pipeline.robot.description import RobotDescription, available_robots, load_description
    from pipeline.robot.model import Robot, load_robot

_HOME = {"RobotDescription": "description", "available_robots": "description", "load_description": "description",
         "Robot": "model", "load_robot": "model"}


def __getattr__(name: str) -> Any:
    """The package's names, imported on first use."""
    if name not in _HOME:
        raise AttributeError(f"module 'pipeline.robot' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"pipeline.robot.{_HOME[name]}"), name)


__all__ = ["Robot", "RobotDescription", "available_robots", "load_description", "load_robot"]
