"""The squat plan keeps its joint rates within robot.toml [limits] velocity by damping the steps that exceed it.

G1's minimum-norm squat (the kinematic plan alone, no simulation) passes near-singular configurations where the
undamped pseudo-inverse asks a shoulder for about 50 rad/s in one control step; with ``max_rate`` the plan damps
those steps and still lowers the CoM as commanded.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.tasks import get_task
from pipeline.robot import load_robot
from plugins.squat._compare import com_height_above_soles
from plugins.squat._plan import SquatPlan, SquatProfile, _stoppable, plan_squat

MAX_RATE = 5.0  # [rad/s]


def _plan(max_rate: float) -> SquatPlan:
    robot = load_robot("g1")
    q0 = robot.pose_q("stand")
    depth = 0.3 * float(com_height_above_soles(robot, q0[None])[0])
    return plan_squat(robot, get_task("squat", robot).function, q0, SquatProfile(depth, 0.5, 4.0, 1.0),
                      max_rate=max_rate)


def _peak_rate(plan: SquatPlan) -> float:
    return float(np.abs(np.diff(plan.q[:, 7:], axis=0)).max() / np.diff(plan.time).min())


@pytest.mark.parametrize("max_rate", [np.inf, MAX_RATE])
def test_the_squat_plan_keeps_its_joint_rates_within_max_rate(max_rate: float) -> None:
    plan = _plan(max_rate)
    peak = _peak_rate(plan)
    print(f"\nG1 minimum-norm squat plan, max_rate {max_rate}: peak joint rate {peak:.2f} rad/s, CoM error "
          f"{1000 * np.abs(plan.x - plan.x_ref)[:, :6].max():.2f} mm")
    if np.isinf(max_rate):
        assert peak > 2 * MAX_RATE  # undamped, the plan asks for rates no servo follows
    else:
        assert peak <= MAX_RATE * (1 + 1e-9)
    assert np.abs(plan.x - plan.x_ref)[:, :6].max() < 0.005  # [m] the CoM still follows the lowering


@pytest.mark.parametrize(("limit_gain", "deceleration"), [(0.0, 0.0), (1.5, 0.0), (0.0, 2.0)])
def test_the_joints_approach_their_limits_no_faster_than_the_bounds_allow(limit_gain: float,
                                                                          deceleration: float) -> None:
    """G1's ankles reach their dorsiflexion limit at the bottom of the squat. Held still at once (no bound), their
    share passes to other joints in one step; with gain k a joint's rate towards a limit is at most k times its
    distance d from it, with deceleration a at most the rate from which it still stops there (about √(2 a d)), so it
    slows down before and the plan's peak rate falls."""
    robot = load_robot("g1")
    q0 = robot.pose_q("stand")
    depth = 0.3 * float(com_height_above_soles(robot, q0[None])[0])
    margin = 0.02
    plan = plan_squat(robot, get_task("squat", robot).function, q0, SquatProfile(depth, 0.5, 4.0, 1.0),
                      limit_margin=margin, limit_gain=limit_gain, limit_deceleration=deceleration)
    joints, rates = plan.q[:-1, 7:], np.diff(plan.q[:, 7:], axis=0) / np.diff(plan.time)[:, None]
    lower, upper = robot.lower + margin, robot.upper - margin
    assert np.all(plan.q[:, 7:] >= lower - 1e-9) and np.all(plan.q[:, 7:] <= upper + 1e-9)  # never past the margin
    legs = list(robot.joint_group_indices("legs"))
    reaching = [i for i in legs if min(plan.q[:, 7 + i].min() - lower[i], upper[i] - plan.q[:, 7 + i].max()) < 0.01]
    error = 1000 * np.abs(plan.x - plan.x_ref)[:, :6].max()
    print(f"\nlimit_gain {limit_gain}, limit_deceleration {deceleration}: leg joints reaching a limit "
          f"{[robot.joint_names[i] for i in reaching]}, peak joint rate {_peak_rate(plan):.1f} rad/s, CoM error "
          f"{error:.2f} mm")
    if limit_gain > 0:
        assert np.all(rates <= limit_gain * (upper - joints) + 1e-9) and np.all(rates >= limit_gain * (lower - joints)
                                                                                - 1e-9)
    if deceleration > 0:
        dt = float(np.diff(plan.time)[0])
        towards_upper, towards_lower = np.maximum(rates, 0.0), np.maximum(-rates, 0.0)
        # one step at the rate, then braking at the deceleration, stays inside: v dt + v² / 2a <= room
        assert np.all(towards_upper * dt + towards_upper**2 / (2 * deceleration) <= upper - joints + 1e-9)
        assert np.all(towards_lower * dt + towards_lower**2 / (2 * deceleration) <= joints - lower + 1e-9)
    if limit_gain > 0 or deceleration > 0:
        assert _peak_rate(plan) < 10.0 and np.abs(plan.x - plan.x_ref)[:, :6].max() < 0.01
    else:
        assert len(reaching) >= 2 and _peak_rate(plan) > 20.0  # leg joints stop at their limit: the hand-over jumps


def test_the_braking_bound_is_the_fastest_rate_that_still_stops_at_the_limit() -> None:
    """_stoppable solves v dt + v² / 2a = room: zero at the limit, room / dt within a dt² of it, √(2 a room) far off."""
    a, dt = 2.0, 0.005
    room = np.array([0.0, 1e-6, 0.01, 0.1, 1.0])
    v = _stoppable(room, a, dt)
    assert v[0] == 0.0 and np.allclose(v * dt + v**2 / (2 * a), room, rtol=1e-12, atol=1e-15)
    assert v[1] == pytest.approx(room[1] / dt, rel=0.05) and v[-1] == pytest.approx(np.sqrt(2 * a), rel=0.01)
