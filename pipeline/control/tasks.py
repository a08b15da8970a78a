"""Task definitions: the tasks a feature space is selected for and task executors run, by name.

A task is its function ``function(robot, q)`` -> :class:`~pipeline.control.feature_space.TaskState` (task
variables x (m,), their (m, nv) Jacobian, labels) and the robot.toml ``[frames]`` keypoints it reads. The
squat (dissertation 5.3–5.4) is the CoM over both soles, the soles flat
(:func:`pipeline.control.feature_space.squat_task`, the base held still as in eq. 5.4). The punch (ch. 4.5) is
its CoM controller's own model (:func:`support_task`): the right sole fixed in the world, which eliminates the
base, the CoM moved and the left sole held; the punching arm runs outside the space (``outside``, robot.toml
``[tasks.punch] arm``), so the selector evaluates a basis with those rows removed, as the controller uses it.
A task also names the variables it moves (``moved``; the others it holds) and its own selection rule (``rule``,
:mod:`plugins.select_manipulability`).

A task also says how it is executed (``executed``): the same variables re-expressed so that each is one the
controller moves while it holds the others. For the double-support CoM task these are the CoM from the soles'
midpoint, the left sole from the right sole and the soles' Euler angles (:func:`double_support_rows`): the squat
moves the first and holds the rest still, so a feature space must reach each of them with the others held (the
selector's completion, :mod:`plugins.select_manipulability._completion`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from pipeline.control.double_support import com_jacobian_double_support
from pipeline.control.feature_space import SQUAT_LABELS, TaskState, euler_angles, euler_rate_matrix, squat_task
from pipeline.errors import InputError, RobotError
from pipeline.robot.model import Robot


@dataclass(frozen=True)
class TaskDefinition:
    """A task the selector (and task executors) can evaluate: its function and the keypoints it needs."""

    function: Callable[[Robot, ArrayLike], TaskState]
    """``function(robot, q)`` -> TaskState with x (m,), the (m, nv) Jacobian and labels."""
    keypoints: tuple[str, ...]
    """robot.toml [frames] keypoints the task reads."""
    executed: Callable[[TaskState], TaskState] | None = None
    """Maps the function's TaskState to the variables as the task is executed, each moved with the others held
    (an invertible linear map of the rows); None: the function's own variables."""
    moved: tuple[str, ...] = ()
    """Glob patterns of the executed variables the task moves; every other one it holds still. () : it moves all."""
    outside: Callable[[Robot], tuple[str, ...]] | None = None
    """The joints the task's controller keeps outside the feature space (their rows of W are removed); None: none."""
    rule: str = "plateau"
    """The selector's rule when its config says ``rule = "task"`` (:mod:`plugins.select_manipulability`)."""

    def outside_joints(self, robot: Robot) -> tuple[str, ...]:
        """:attr:`outside` of ``robot`` (robot joint order); () when the task keeps every joint in the space."""
        return () if self.outside is None else self.outside(robot)

    def executed_state(self, robot: Robot, q: ArrayLike) -> TaskState:
        """The task at q in its executed variables (:attr:`executed`; the function's own when None)."""
        state = self.function(robot, q)
        return state if self.executed is None else self.executed(state)


DOUBLE_SUPPORT_LABELS: tuple[str, ...] = (
    *(f"com_from_feet_midpoint_{a}" for a in "xyz"), *(f"left_foot_from_right_foot_{a}" for a in "xyz"),
    *SQUAT_LABELS[6:])
"""Variables of the double-support CoM task as executed ([m] for the first six, [rad] for the sole angles)."""


def double_support_rows(state: TaskState) -> TaskState:
    """The squat task's rows [CoM − right sole, CoM − left sole, sole angles] as [CoM − soles' midpoint, left sole
    − right sole, sole angles]: the CoM the squat moves, and the soles' relative placement and angles it holds."""
    if state.labels != SQUAT_LABELS:
        raise InputError(f"double_support_rows: expected the squat task's variables {list(SQUAT_LABELS)}, got "
                         f"{list(state.labels)}", labels=state.labels)
    eye, zero = np.eye(3), np.zeros((3, 3))
    rows = np.block([[eye / 2, eye / 2, zero, zero], [eye, -eye, zero, zero],
                     [np.zeros((6, 6)), np.eye(6)]])
    return TaskState(x=rows @ state.x, jacobian=rows @ state.jacobian, labels=DOUBLE_SUPPORT_LABELS)


SUPPORT_LABELS: tuple[str, ...] = (*(f"com_{a}" for a in "xyz"), *(f"left_sole_{a}" for a in "xyz"),
                                   *(f"left_sole_{a}" for a in ("roll", "pitch", "yaw")))
"""Variables of :func:`support_task` ([m] world CoM and left sole position, [rad] the left sole's angles)."""


def support_task(robot: Robot, q: ArrayLike) -> TaskState:
    """The punch's CoM task as its controller executes it (:mod:`plugins.punch.controller`, ch. 4.3/4.5): the right
    sole fixed in the world eliminates the floating base (:func:`~pipeline.control.double_support.
    com_jacobian_double_support`); x = [CoM, left sole position, left sole roll-pitch-yaw] (world). The Jacobian's
    joint columns are those joints' rates with the base following them so that the right sole stays put; its base
    columns are zero (the base is not free in this task)."""
    ds = com_jacobian_double_support(robot, q)
    pos, rot = robot.frame_placement(robot.keypoint_frame("left_foot"), q)
    euler = euler_angles(rot)
    rows = np.vstack([ds.com, ds.constraint[:3], np.linalg.solve(euler_rate_matrix(euler), ds.constraint[3:])])
    return TaskState(x=np.concatenate([robot.com(q), pos, euler]),
                     jacobian=np.hstack([np.zeros((len(rows), 6)), rows]), labels=SUPPORT_LABELS)


def punching_arm(robot: Robot) -> tuple[str, ...]:
    """The joints of robot.toml ``[tasks.punch] arm`` (a ``[groups]`` key): the arm that punches, outside the space."""
    group = robot.description.tasks.get("punch", {}).get("arm")
    if not isinstance(group, str):
        raise RobotError(f"{robot.description.toml}: [tasks.punch] arm is missing or not a [groups] key; the punch's "
                         'feature space excludes the punching arm; add e.g. arm = "right_arm"', key="tasks.punch.arm")
    return robot.joint_group(group)


TASKS: dict[str, TaskDefinition] = {
    "squat": TaskDefinition(squat_task, ("right_foot", "left_foot"), double_support_rows),
    "punch": TaskDefinition(support_task, ("right_foot", "left_foot"), moved=("com_*",), outside=punching_arm,
                            rule="held"),
}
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
