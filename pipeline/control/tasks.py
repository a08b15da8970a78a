"""Task definitions: the tasks a feature space is selected for and task executors run, by name.

A task is its function ``function(robot, q)`` -> :class:`~pipeline.control.feature_space.TaskState` (task
variables x (m,), their (m, nv) Jacobian, labels) and the robot.toml ``[frames]`` keypoints it reads. The
squat (dissertation 5.3–5.4) and the punch's CoM controller (ch. 4.5) share one: the CoM over both soles,
the soles flat (:func:`pipeline.control.feature_space.squat_task`; the punch itself runs outside the space).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numpy.typing import ArrayLike

from pipeline.control.feature_space import TaskState, squat_task
from pipeline.errors import InputError
from pipeline.robot.model import Robot


@dataclass(frozen=True)
class TaskDefinition:
    """A task the selector (and task executors) can evaluate: its function and the keypoints it needs."""

    function: Callable[[Robot, ArrayLike], TaskState]
    """``function(robot, q)`` -> TaskState with x (m,), the (m, nv) Jacobian and labels."""
    keypoints: tuple[str, ...]
    """robot.toml [frames] keypoints the task reads."""


_DOUBLE_SUPPORT_COM = TaskDefinition(squat_task, ("right_foot", "left_foot"))
TASKS: dict[str, TaskDefinition] = {"squat": _DOUBLE_SUPPORT_COM, "punch": _DOUBLE_SUPPORT_COM}
"""Tasks by name; add an entry to make a new task selectable."""


def get_task(name: str, robot: Robot) -> TaskDefinition:
    """The task ``name``, after checking that ``robot`` has the frames it reads; InputError naming the unknown
    task (and the known ones) or the missing keypoint frames otherwise."""
    if name not in TASKS:
        raise InputError(f"[select] unknown task {name!r}; tasks: {', '.join(sorted(TASKS))}", task=name)
    task = TASKS[name]
    frames = robot.description.frames
    missing = [k for k in task.keypoints if k not in frames or not robot.model.existFrame(frames[k])]
    if missing:
        raise InputError(f"task {name!r} needs the keypoint frames {list(task.keypoints)} but robot "
                         f"{robot.name!r} lacks {missing}; add them to robot.toml [frames] (keypoint -> site name)",
                         task=name, missing=missing)
    return task
