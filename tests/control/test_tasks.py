"""Task definitions by name (pipeline.control.tasks): what the selector and the task executors look up."""

from __future__ import annotations

import copy
import dataclasses

import numpy as np
import pytest

from pipeline.control.double_support import com_jacobian_double_support
from pipeline.control.feature_space import SQUAT_LABELS, squat_task
from pipeline.control.tasks import (
    DOUBLE_SUPPORT_LABELS,
    SUPPORT_LABELS,
    TASKS,
    double_support_rows,
    get_task,
    punching_arm,
    support_task,
)
from pipeline.errors import InputError, RobotError
from pipeline.robot import Robot, load_robot


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("hoap2")


def test_the_squat_is_the_double_support_com_task_with_the_base_held(robot: Robot) -> None:
    task = get_task("squat", robot)
    assert task.function is squat_task and task.keypoints == ("right_foot", "left_foot")
    assert task.rule == "plateau" and task.moved == () and task.outside_joints(robot) == ()
    state = task.function(robot, robot.pose_q("stand"))
    assert state.labels == SQUAT_LABELS and state.jacobian.shape == (len(SQUAT_LABELS), robot.nv)
    assert np.all(np.isfinite(state.x))


def test_the_punch_is_its_controllers_model_with_the_punching_arm_outside(robot: Robot) -> None:
    task = get_task("punch", robot)
    assert task.function is support_task and task.executed is None and task.rule == "held"
    assert task.moved == ("com_*",) and task.outside_joints(robot) == robot.joint_group("right_arm")
    q = robot.random_q(np.random.default_rng(7))
    state = task.function(robot, q)
    assert state.labels == SUPPORT_LABELS and state.jacobian.shape == (9, robot.nv)
    assert np.allclose(state.x[:3], robot.com(q)) and not state.jacobian[:, :6].any()
    # a joint motion with the base following so that the right sole stays put moves x by J v (finite differences)
    ds = com_jacobian_double_support(robot, q)
    v = np.random.default_rng(8).normal(size=robot.n)
    step = 1e-6
    ahead_q = robot.integrate(q, step * ds.velocity(v))
    right = robot.keypoint_frame("right_foot")
    assert np.allclose(robot.frame_placement(right, ahead_q)[0], robot.frame_placement(right, q)[0], atol=1e-9)
    ahead = task.function(robot, ahead_q).x
    assert np.allclose((ahead - state.x) / step, state.joint_jacobian @ v, atol=1e-4)


def test_a_robot_without_a_punching_arm_is_refused_with_the_fix(robot: Robot) -> None:
    armless = copy.copy(robot)
    armless.description = dataclasses.replace(robot.description, tasks={})
    with pytest.raises(RobotError, match=r"\[tasks.punch\] arm is missing or not a \[groups\] key; .* add e.g. arm = "):
        punching_arm(armless)


def test_an_unknown_task_lists_the_known_ones(robot: Robot) -> None:
    with pytest.raises(InputError) as info:
        get_task("cartwheel", robot)
    assert str(info.value) == f"[select] unknown task 'cartwheel'; tasks: {', '.join(sorted(TASKS))}"


def test_a_robot_without_the_tasks_keypoints_is_refused_with_the_fix(robot: Robot) -> None:
    frames = {k: v for k, v in robot.description.frames.items() if k != "left_foot"}
    footless = copy.copy(robot)  # a shallow copy: the shared model is not touched
    footless.description = dataclasses.replace(robot.description, frames=frames)
    with pytest.raises(InputError) as info:
        get_task("squat", footless)
    message = str(info.value)
    assert message.startswith("task 'squat' needs the keypoint frames ['right_foot', 'left_foot'] but robot 'hoap2' "
                              "lacks ['left_foot']")
    assert message.endswith("add them to robot.toml [frames] (keypoint -> site name)")
    assert info.value.evidence["missing"] == ["left_foot"]
    get_task("squat", robot)  # the original robot still has them


def test_the_double_support_task_is_executed_as_the_com_over_the_soles_midpoint_and_the_soles_held(
        robot: Robot) -> None:
    task = get_task("squat", robot)
    q = robot.random_q(np.random.default_rng(2))
    state, executed = task.function(robot, q), task.executed_state(robot, q)
    assert executed.labels == DOUBLE_SUPPORT_LABELS and executed.labels[6:] == SQUAT_LABELS[6:]
    right, left = (robot.frame_placement(robot.keypoint_frame(f"{s}_foot"), q)[0] for s in ("right", "left"))
    assert np.allclose(executed.x[:3], robot.com(q) - (right + left) / 2)
    assert np.allclose(executed.x[3:6], left - right) and np.array_equal(executed.x[6:], state.x[6:])
    # the rows' Jacobian is the derivative of the rows: a finite-difference check along a random joint motion
    v = np.concatenate([np.zeros(6), np.random.default_rng(3).normal(size=robot.n)])
    step = 1e-6
    ahead = task.executed_state(robot, robot.integrate(q, step * v)).x
    assert np.allclose((ahead - executed.x) / step, executed.jacobian @ v, atol=1e-4)


def test_executed_rows_need_the_squat_task_s_variables(robot: Robot) -> None:
    state = squat_task(robot, robot.pose_q("stand"))
    other = dataclasses.replace(state, labels=tuple(reversed(state.labels)))
    with pytest.raises(InputError, match=r"double_support_rows: expected the squat task's variables"):
        double_support_rows(other)
