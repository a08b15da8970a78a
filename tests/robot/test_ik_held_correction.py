"""The held line search's second-order correction (pipeline/robot/ik/held_search.py, issues #19, #25) is the step's
own bounded problem: on HOAP-2 it stays inside a velocity box that the least-norm correction (its form up to
16f5ac3, computed here as the comparison) leaves, and meets the hard rows there where the least-norm one, clipped
into the box, breaks them by mm; it holds the floor points the step holds where the least-norm one takes them below
the floor; it keeps frozen variables; and a solve whose steps it corrects keeps a free sole's corners on the floor
(no raise) while a hard sole stays on its pin and far soft targets are still approached."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robot import load_robot
from pipeline.robot.ik import (
    Damping,
    FramePosition,
    IKConfig,
    IKProblem,
    JointBounds,
    Kinematics,
    VelocityBounds,
    held_search,
)
from pipeline.robot.ik.constraints import FloorPoints
from pipeline.robot.model import Robot

CORNERS = np.array([[0.05, 0.03, 0.0], [0.05, -0.03, 0.0], [-0.05, 0.03, 0.0], [-0.05, -0.03, 0.0]])
"""[m] four points around a sole frame (HOAP-2's sole is about 10 x 6 cm)."""


@pytest.fixture(scope="module")
def robot() -> Robot:
    return load_robot("hoap2")


def _least_norm(kin: Kinematics, q: np.ndarray, hard: list[FramePosition]) -> np.ndarray:
    """The correction as it was up to 16f5ac3: the least-norm ``dc`` with ``J dc = r`` over every variable."""
    kin.update(q)
    jac, err = np.zeros((3 * len(hard), kin.nv)), np.zeros(3 * len(hard))
    for k, t in enumerate(hard):
        t.compute(kin, q, jac[3 * k:3 * k + 3], err[3 * k:3 * k + 3])
    return jac.T @ np.linalg.solve(jac @ jac.T, err)


def _clipped(kin: Kinematics, q: np.ndarray, dc: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    moved = pin.integrate(kin.model, q, dc)
    moved[7:] = np.clip(moved[7:], lo, hi)
    return moved


def _violations(search: held_search.HeldSearch, q: np.ndarray, size: int) -> np.ndarray:
    out = np.zeros(size)
    search._place(q)
    search._violations(q, out)
    return out


def test_the_correction_stays_in_the_velocity_box_and_meets_the_hard_rows_there(robot: Robot) -> None:
    """Both soles' targets 6-7 mm off at the stand pose; the three joints the least-norm correction moves most get a
    velocity box of ±1e-4 rad (the others ±10 rad): the correction stays inside the box and, clipped into it, leaves
    the soles within 0.5 mm of their targets, where the least-norm one leaves the box by 0.01 rad and more and, clipped,
    leaves them 3 mm and more off."""
    kin = Kinematics(robot)
    stand = robot.pose_q("stand")
    pin.framesForwardKinematics(kin.model, kin.data, stand)
    soles = [robot.frame_id(s) for s in ("l_sole", "r_sole")]
    hard = [FramePosition(soles[0], kin.translation(soles[0]) + np.array([0.006, 0.0, 0.004]), hard=True),
            FramePosition(soles[1], kin.translation(soles[1]) + np.array([-0.006, 0.0, 0.0]), hard=True)]
    plain = _least_norm(kin, stand, hard)
    limit = np.full(robot.n, 10.0)
    limit[np.argsort(-np.abs(plain[6:]))[:3]] = 1e-4
    box = VelocityBounds(robot, limit)
    box.reference = stand.copy()
    lo, hi = np.maximum(robot.lower, box.box()[0]), np.minimum(robot.upper, box.box()[1])
    search = held_search.HeldSearch(kin)
    assert search.start(hard, held_search.StepShare(eps=np.full(6, 1e-10)))
    before = _violations(search, stand, 3)
    assert before[:2].min() > 5e-3
    dc = search.correction(stand, lo, hi)
    assert np.all(dc[6:] >= lo - stand[7:] - 1e-12) and np.all(dc[6:] <= hi - stand[7:] + 1e-12)
    assert _violations(search, _clipped(kin, stand, dc, lo, hi), 3)[:2].max() < 5e-4
    assert np.max(np.maximum(plain[6:] - (hi - stand[7:]), lo - stand[7:] - plain[6:])) > 1e-2
    assert _violations(search, _clipped(kin, stand, plain, lo, hi), 3)[:2].min() > 3e-3


def test_the_correction_holds_the_floor_points_the_step_holds(robot: Robot) -> None:
    """The left sole's target 3 mm forward and 3 mm down, the right sole's corners floor points (on the floor at the
    stand pose): the correction keeps their linearised heights at >= 0 and, at the pose reached, the lowest within
    0.3 mm of the floor with the left sole within 0.2 mm of its target; the least-norm one (the whole body lowered)
    takes a corner 2 mm and more below the floor."""
    kin = Kinematics(robot)
    stand = robot.pose_q("stand")
    pin.framesForwardKinematics(kin.model, kin.data, stand)
    left, right = robot.frame_id("l_sole"), robot.frame_id("r_sole")
    hard = [FramePosition(left, kin.translation(left) + np.array([0.003, 0.0, -0.003]), hard=True)]
    floor = FloorPoints(right, CORNERS)
    assert abs(floor.lowest(kin, stand)) < 1e-6
    search = held_search.HeldSearch(kin)
    assert search.start(hard, held_search.StepShare(eps=np.full(3, 1e-10), floors=[floor]))
    dc = search.correction(stand, robot.lower, robot.upper)
    kin.update(stand)
    rows, z = floor.rows(kin)
    assert (z + rows @ dc).min() >= -1e-9
    reached = pin.integrate(kin.model, stand, dc)
    assert floor.lowest(kin, reached) > -3e-4
    assert _violations(search, reached, 2)[0] < 2e-4
    assert floor.lowest(kin, pin.integrate(kin.model, stand, _least_norm(kin, stand, hard))) < -2e-3


def test_the_correction_keeps_the_frozen_variables(robot: Robot) -> None:
    """With the floating base frozen, the correction moves only joints (the base's 6 entries exactly 0) and still
    brings a sole 3 mm off back to within 0.2 mm."""
    kin = Kinematics(robot)
    stand = robot.pose_q("stand")
    pin.framesForwardKinematics(kin.model, kin.data, stand)
    left = robot.frame_id("l_sole")
    hard = [FramePosition(left, kin.translation(left) + np.array([0.003, 0.0, 0.0]), hard=True)]
    search = held_search.HeldSearch(kin)
    search.frozen[:6] = True
    assert search.start(hard, held_search.StepShare(eps=np.full(3, 1e-10)))
    dc = search.correction(stand, robot.lower, robot.upper)
    assert np.all(dc[:6] == 0.0) and np.abs(dc[6:]).max() > 1e-3
    assert _violations(search, pin.integrate(kin.model, stand, dc), 2)[0] < 2e-4


def _walk_off(robot: Robot, old: bool, monkeypatch: pytest.MonkeyPatch) -> tuple[float, float, float, np.ndarray]:
    """30 single steps of HOAP-2 from the stand pose: the left sole hard on its pin, the right sole's corners floor
    points (not raised after the solve), the hands and pelvis pulled far, a velocity box of 2 rad/s · 10 ms around
    each step's start; ``old``: the correction replaced by the least-norm one. (lowest corner over the steps [m],
    largest left-sole offset [m], the far targets' summed miss at the end [m], the search's counts)."""
    if old:
        def least_norm(self: held_search.HeldSearch, q: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
            self.kin.update(q)
            for t, jac, err in self._rows:
                t.compute(self.kin, q, jac, err)
            jac = self._jac * ~self.frozen
            return jac.T @ np.linalg.solve(jac @ jac.T, self._err)

        monkeypatch.setattr(held_search.HeldSearch, "correction", least_norm)
    kin = Kinematics(robot)
    stand = robot.pose_q("stand")
    pin.framesForwardKinematics(kin.model, kin.data, stand)
    left, right = robot.frame_id("l_sole"), robot.frame_id("r_sole")
    reach = (("left_hand", [0.5, 0.4, 0.6]), ("right_hand", [-0.5, -0.4, -0.2]), ("pelvis", [0.2, 0.2, 0.05]))
    pin_ = FramePosition(left, kin.translation(left).copy(), hard=True)
    far = [FramePosition(robot.frame_id(robot.keypoint_frame(k)), t, weight=10.0) for k, t in reach]
    floor = FloorPoints(right, CORNERS, raise_base=False)
    box = VelocityBounds(robot, 2.0, dt=0.01)
    problem = IKProblem(kin, [pin_, *far, Damping(robot, 1e-6)], [JointBounds(robot), box, floor])
    config = IKConfig(iterations=1, release_bounds=True, held_line_search=5)
    q, lowest, off = stand.copy(), np.inf, 0.0
    for _ in range(30):
        box.reference = q.copy()
        q = problem.solve(q, config).q
        lowest = min(lowest, floor.lowest(kin, q))
        off = max(off, float(np.linalg.norm(kin.translation(left) - pin_.target)))
    miss = sum(float(np.linalg.norm(robot.frame_placement(robot.keypoint_frame(k), q)[0] - t)) for k, t in reach)
    return lowest, off, miss, problem.held_stats.copy()


def test_a_solve_whose_steps_it_corrects_keeps_the_free_sole_on_the_floor(robot: Robot,
                                                                         monkeypatch: pytest.MonkeyPatch) -> None:
    """The steps of :func:`_walk_off` with the line search: the right sole's corners never more than 0.1 mm below the
    floor, the left sole within 0.5 mm of its pin, the far targets 10 cm and more nearer than at the start, corrections
    tried; with the least-norm correction the corners go 20 mm and more below the floor."""
    stand = robot.pose_q("stand")
    reach = (("left_hand", [0.5, 0.4, 0.6]), ("right_hand", [-0.5, -0.4, -0.2]), ("pelvis", [0.2, 0.2, 0.05]))
    start = sum(float(np.linalg.norm(robot.frame_placement(robot.keypoint_frame(k), stand)[0] - t)) for k, t in reach)
    lowest, off, miss, stats = _walk_off(robot, False, monkeypatch)
    assert lowest > -1e-4 and off < 5e-4 and miss < start - 0.1
    assert stats[held_search.CORRECTED] > 0 and stats[held_search.SEARCHED] == 30
    assert _walk_off(robot, True, monkeypatch)[0] < -2e-2
