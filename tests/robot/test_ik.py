"""The IK solver (pipeline/robot/ik/) on HOAP-2: task Jacobians against finite differences, hard against soft
tasks, boxes, floor points, frozen variables, reaching, determinism; checked with independent Pinocchio calls
and, for the step itself, against SciPy's bounded least squares and eq. 4.24's task priority."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import lsq_linear

from pipeline.control.pseudo_inverse import task_priority
from pipeline.errors import InputError
from pipeline.robot import load_robot
from pipeline.robot.ik import (
    Com,
    Damping,
    FloorPoints,
    FrameOrientation,
    FramePose,
    FramePosition,
    IKConfig,
    IKProblem,
    JointBounds,
    Kinematics,
    Posture,
    Smoothness,
    VelocityBounds,
    box_solve,
    solve,
)


@pytest.fixture(scope="module")
def robot():
    return load_robot("hoap2")


@pytest.fixture(scope="module")
def kin(robot):
    return Kinematics(robot)


def _random_q(robot, seed: int, spread: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = robot.pose_q("stand").copy()
    q[:3] += rng.normal(scale=0.05, size=3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(scale=0.3, size=3))).coeffs()
    q[7:] = np.clip(q[7:] + rng.uniform(-spread, spread, robot.n), robot.lower, robot.upper)
    return q


def _residual(kin, task, q):
    jac, err = np.empty((task.dim, kin.nv)), np.empty(task.dim)
    kin.update(q)
    task.compute(kin, q, jac, err)
    return jac, err


def _fd_jacobian(kin, task, q, h=1e-6):
    """−∂r/∂v by central differences along each velocity direction (r(q ⊕ δ) ≈ r(q) − J δ)."""
    num = np.empty((task.dim, kin.nv))
    for i in range(kin.nv):
        d = np.zeros(kin.nv)
        d[i] = h
        plus = _residual(kin, task, pin.integrate(kin.model, q, d))[1]
        minus = _residual(kin, task, pin.integrate(kin.model, q, -d))[1]
        num[:, i] = -(plus - minus) / (2 * h)
    return num


def _frame(robot, name):
    return robot.frame_id(name)


@pytest.mark.parametrize("seed", [0, 1])
def test_task_jacobians_match_finite_differences(robot, kin, seed):
    q = _random_q(robot, seed)
    hand, sole = _frame(robot, robot.keypoint_frame("right_hand")), _frame(robot, "l_sole")
    pin.framesForwardKinematics(robot.model, kin.data, q)
    here = kin.data.oMf[sole].copy()
    rng = np.random.default_rng(seed + 10)
    tasks = [FramePosition(hand, rng.normal(size=3)), Com(rng.normal(size=3)), Com(rng.normal(size=2), axes=(0, 1)),
             # orientation residuals are Gauss–Newton linearisations, exact at zero error: targets at the frame
             FrameOrientation(sole, here.rotation), FramePose(sole, here)]
    for task in tasks:
        jac, _ = _residual(kin, task, q)
        np.testing.assert_allclose(jac, _fd_jacobian(kin, task, q), atol=1e-6, err_msg=type(task).__name__)
    for task in (Posture(robot, q), Smoothness(robot, _random_q(robot, seed + 20))):  # Jacobian: the identity
        num = _fd_jacobian(kin, task, q)
        if np.allclose(task.reference, q):
            np.testing.assert_allclose(num, np.eye(kin.nv), atol=1e-6)
        np.testing.assert_allclose(num[6:, 6:], np.eye(robot.n), atol=1e-6)  # joints: exactly, at any error


def test_position_and_com_residuals_are_target_minus_current(robot, kin):
    q = _random_q(robot, 3)
    hand = _frame(robot, robot.keypoint_frame("left_hand"))
    target = np.array([0.1, 0.2, 0.3])
    _, err = _residual(kin, FramePosition(hand, target), q)
    np.testing.assert_allclose(err, target - robot.frame_placement(robot.keypoint_frame("left_hand"), q)[0],
                               atol=1e-12)
    _, err = _residual(kin, Com([0.0, 0.1], axes=(0, 1)), q)
    np.testing.assert_allclose(err, [0.0, 0.1] - robot.com(q)[:2], atol=1e-12)


def test_a_reachable_target_is_reached(robot, kin):
    stand = robot.pose_q("stand")
    goal_q = _random_q(robot, 4, spread=0.15)
    names = ["l_sole", "r_sole", robot.keypoint_frame("left_hand"), robot.keypoint_frame("right_hand"),
             robot.keypoint_frame("head")]
    pin.framesForwardKinematics(robot.model, kin.data, goal_q)
    tasks = [FramePose(_frame(robot, n), kin.data.oMf[_frame(robot, n)].copy()) for n in names]
    result = solve(kin, stand, [*tasks, Damping(robot, 1e-10)], [JointBounds(robot)],
                   IKConfig(iterations=100, tolerance=1e-11, max_step=0.2))
    assert result.error < 1e-11 and result.steps < 100
    for name, task in zip(names, tasks, strict=True):
        pos, rot = robot.frame_placement(name, result.q)
        np.testing.assert_allclose(pos, task.target.translation, atol=1e-10)
        assert np.linalg.norm(pin.log3(rot.T @ task.target.rotation)) < 1e-10


def test_a_hard_task_holds_while_soft_ones_trade(robot, kin):
    """Two soft targets for one frame meet at their weighted mean; made hard, one of them wins outright."""
    stand = robot.pose_q("stand")
    frame = robot.keypoint_frame("right_hand")
    here = robot.frame_placement(frame, stand)[0]
    a, b = here + np.array([0.02, 0.0, 0.01]), here + np.array([-0.01, 0.02, 0.0])
    first, second = FramePosition(_frame(robot, frame), a, weight=3.0), FramePosition(_frame(robot, frame), b)
    keep = [FramePose(_frame(robot, s), pin.SE3(*robot.frame_placement(s, stand)[::-1]), hard=True)
            for s in ("l_sole", "r_sole")]
    config = IKConfig(iterations=60, tolerance=1e-12)
    both = solve(kin, stand, [*keep, first, second, Damping(robot, 1e-12)], config=config)
    np.testing.assert_allclose(robot.frame_placement(frame, both.q)[0], (3 * a + b) / 4, atol=1e-7)
    first.hard = True
    won = solve(kin, stand, [*keep, first, second, Damping(robot, 1e-12)], config=IKConfig(iterations=60))
    np.testing.assert_allclose(robot.frame_placement(frame, won.q)[0], a, atol=1e-9)
    for side in ("l_sole", "r_sole"):  # the hard soles never moved in either solve
        for q in (both.q, won.q):
            np.testing.assert_allclose(robot.frame_placement(side, q)[0], robot.frame_placement(side, stand)[0],
                                       atol=1e-9)


def test_bounds_and_the_velocity_box_are_never_violated(robot, kin):
    stand = robot.pose_q("stand")
    far = [FramePosition(_frame(robot, robot.keypoint_frame(k)), t) for k, t in
           (("left_hand", [0.5, 0.4, 0.6]), ("right_hand", [-0.5, -0.4, -0.2]), ("left_ankle", [0.3, 0.3, 0.3]))]
    lower, upper = robot.lower, robot.upper
    result = solve(kin, stand, [*far, Damping(robot, 1e-6)], [JointBounds(robot)], IKConfig(iterations=30))
    j = result.q[7:]
    assert np.all(j >= lower) and np.all(j <= upper)
    assert np.sum((j == lower) | (j == upper)) >= 2  # the targets really press joints onto their limits
    velocity = VelocityBounds(robot, limit=2.0, dt=0.01)
    velocity.reference = stand
    result = solve(kin, stand, [*far, Damping(robot, 1e-6)], [JointBounds(robot), velocity], IKConfig(iterations=5))
    step = np.abs(result.q[7:] - stand[7:])
    assert np.all(step <= 2.0 * 0.01 + 1e-12) and np.isclose(step.max(), 0.02)


def test_floor_points_stay_above_the_floor(robot, kin):
    """A sole target 3 cm under the floor, tilted: the sole's corners end on the floor, none below."""
    stand = robot.pose_q("stand")
    sole = _frame(robot, "l_sole")
    hx, hy = np.asarray(robot.description.feet.sole_size[:2]) / 2
    corners = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    target = robot.frame_placement("l_sole", stand)[0] + [0.02, 0.0, -0.03]
    tasks = [FramePosition(sole, target), FrameOrientation(sole, pin.rpy.rpyToMatrix(0.2, 0.1, 0.0)),
             Damping(robot, 1e-6)]
    free = solve(kin, stand, tasks, [JointBounds(robot)], IKConfig(iterations=10))
    floor = FloorPoints(sole, corners, raise_base=False)
    held = solve(kin, stand, tasks, [JointBounds(robot), floor], IKConfig(iterations=10))
    for q, below in ((free.q, True), (held.q, False)):
        pin.framesForwardKinematics(robot.model, kin.data, q)
        z = np.array([kin.data.oMf[sole].act(c)[2] for c in corners])
        assert (z.min() < -0.01) == below
    assert z.min() > -1e-9 and z.min() < 1e-6  # on the floor, not above it
    assert floor.lowest(kin, held.q) == pytest.approx(z.min(), abs=1e-15)


def test_frozen_variables_do_not_move(robot, kin):
    stand = robot.pose_q("stand")
    frozen = np.zeros(robot.nv, dtype=bool)
    arms = [6 + i for i, j in enumerate(robot.joint_names) if "shoulder" in j or "elbow" in j]
    frozen[arms] = True
    frozen[:3] = True  # the base position too
    task = FramePosition(_frame(robot, robot.keypoint_frame("right_hand")), [0.1, -0.2, 0.3])
    result = solve(kin, stand, [task, Damping(robot, 1e-6)], [JointBounds(robot)], IKConfig(iterations=10),
                   frozen=frozen)
    np.testing.assert_array_equal(result.q[[a + 1 for a in arms]], stand[[a + 1 for a in arms]])
    np.testing.assert_array_equal(result.q[:3], stand[:3])
    assert np.abs(result.q - stand).max() > 0.01  # the rest moved towards the hand target


def test_hard_posture_pins_the_joints_it_weights(robot, kin):
    stand = robot.pose_q("stand")
    nominal = stand.copy()
    nominal[7 + 3] += 0.2  # left knee
    weight = np.zeros(robot.nv)
    weight[6 + 3] = 1.0
    posture = Posture(robot, nominal, weight=weight, hard=True)
    task = FramePosition(_frame(robot, robot.keypoint_frame("left_ankle")), [0.0, 0.1, 0.1])
    result = solve(kin, stand, [task, posture, Damping(robot, 1e-6)], config=IKConfig(iterations=20))
    assert result.q[7 + 3] == pytest.approx(nominal[7 + 3], abs=1e-7)


def test_box_solve_is_bounded_least_squares_when_the_overshoot_marks_the_active_bounds(robot):
    """Nearly decoupled variables (the bounds the unconstrained step crosses are the optimum's active ones):
    the step is SciPy's bounded least-squares solution. In general the active set only adds bounds (none
    is released), so the step is feasible and optimal over the variables left free, not always the exact
    bounded optimum (a coupled random problem shows it)."""
    rng = np.random.default_rng(5)
    lo, hi = np.r_[np.full(6, -np.inf), -0.05 * np.ones(6)], np.r_[np.full(6, np.inf), 0.05 * np.ones(6)]
    a, b = np.eye(12) + 0.02 * rng.normal(size=(12, 12)), rng.normal(scale=0.1, size=12)
    dq = box_solve(a.T @ a, a.T @ b, np.zeros((0, 12)), np.zeros(0), lo, hi, np.zeros(0))
    np.testing.assert_allclose(dq, lsq_linear(a, b, bounds=(lo, hi), tol=1e-12).x, atol=1e-9)
    assert np.sum(np.abs(dq[6:]) == 0.05) >= 2
    a, b = rng.normal(size=(30, 12)), rng.normal(size=30)
    h, g = a.T @ a, a.T @ b
    dq = box_solve(h, g, np.zeros((0, 12)), np.zeros(0), lo, hi, np.zeros(0))
    assert np.all(dq >= lo) and np.all(dq <= hi)
    free = (dq > lo) & (dq < hi)
    np.testing.assert_allclose((h @ dq - g)[free], 0.0, atol=1e-10)  # stationary in the free variables
    exact = lsq_linear(a, b, bounds=(lo, hi), tol=1e-12).x
    assert np.sum((a @ exact - b) ** 2) <= np.sum((a @ dq - b) ** 2)


def test_one_step_of_hard_and_soft_tasks_is_the_task_priority_step(robot, kin):
    """Soles and horizontal CoM hard, base orientation soft, damping → 0: eq. 4.24 with exact inverses."""
    q = robot.pose_q("stand")
    legs = [6 + i for i, j in enumerate(robot.joint_names) if any(w in j for w in ("hip", "knee", "ankle"))]
    free = np.r_[np.arange(6), legs]
    frozen = np.ones(robot.nv, dtype=bool)
    frozen[free] = False
    soles = [FramePose(_frame(robot, s), pin.SE3(*robot.frame_placement(s, q)[::-1]), hard=True)
             for s in ("l_sole", "r_sole")]
    com = Com(robot.com(q)[:2] + np.array([0.01, -0.005]), axes=(0, 1), hard=True)
    base = robot.description.base_body
    turn = FrameOrientation(_frame(robot, base), pin.exp3(np.array([0.0, 0.02, 0.01]))
                            @ robot.frame_placement(base, q)[1])
    result = solve(kin, q, [*soles, com, turn, Damping(robot, 1e-12)], config=IKConfig(iterations=1), frozen=frozen)
    dq = pin.difference(robot.model, q, result.q)
    rows = [_residual(kin, t, q) for t in (*soles, com)]
    j1, r1 = np.vstack([j for j, _ in rows])[:, free], np.concatenate([e for _, e in rows])
    j2, r2 = _residual(kin, turn, q)
    expected = task_priority(j1, r1, j2[:, free], r2)
    np.testing.assert_allclose(dq[free], expected, atol=1e-7)
    assert np.all(dq[frozen] == 0.0)


def test_the_solve_is_deterministic(robot):
    def once():
        kin = Kinematics(robot)
        q = _random_q(robot, 6)
        tasks = [FramePosition(_frame(robot, robot.keypoint_frame("left_hand")), [0.1, 0.1, 0.4]),
                 Com([0.0, 0.0, 0.2]), Smoothness(robot, q, weight=1e-3), Damping(robot, 1e-4)]
        return solve(kin, q, tasks, [JointBounds(robot)], IKConfig(iterations=15)).q

    np.testing.assert_array_equal(once(), once())


def test_a_problem_solved_again_with_new_targets_matches_a_fresh_solve(robot):
    """The preallocated rows of an IKProblem carry nothing from one solve to the next."""
    q = _random_q(robot, 7)
    hand = _frame(robot, robot.keypoint_frame("left_hand"))
    kin = Kinematics(robot)
    task, com = FramePosition(hand, [0.1, 0.1, 0.4]), Com([0.0, 0.0, 0.2], hard=True)
    tasks = [task, com, Damping(robot, 1e-4)]
    problem = IKProblem(kin, tasks, [JointBounds(robot)])
    problem.solve(q, IKConfig(iterations=5))
    task.target, task.weight, com.hard = np.array([0.0, 0.2, 0.3]), 2.0, False
    again = problem.solve(q, IKConfig(iterations=5, tolerance=0.0))
    fresh = solve(Kinematics(robot), q, tasks, [JointBounds(robot)], IKConfig(iterations=5, tolerance=0.0))
    np.testing.assert_array_equal(again.q, fresh.q)
    for a, b in zip(again.residuals, fresh.residuals, strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(again.residuals[0], task.target - robot.frame_placement(
        robot.keypoint_frame("left_hand"), again.q)[0], atol=1e-12)  # measured at the returned q


def test_bad_options_and_weights_are_refused(robot):
    with pytest.raises(InputError, match=r"IKConfig: iterations = -1 must be >= 0"):
        IKConfig(iterations=-1)
    with pytest.raises(InputError, match=r"max_step = 0 rad > 0"):
        IKConfig(max_step=0)
    with pytest.raises(InputError, match=r"FramePosition: weight = -1.0 must be finite and >= 0"):
        FramePosition(0, weight=-1.0)
    with pytest.raises(InputError, match=r"Com: target must be finite with shape \(2,\), got shape \(3,\)"):
        Com([0.0, 0.0, 0.0], axes=(0, 1))
    with pytest.raises(InputError, match=r"VelocityBounds: limit = 0.0 rad/s must be > 0"):
        VelocityBounds(robot, 0.0)


@pytest.mark.parametrize("bad", [-1.0, np.nan, np.inf])
def test_frame_ik_refuses_a_bad_frame_weight_naming_the_task(robot, bad):
    from pipeline.robot.ik import FrameIK, FrameTargets

    frames = [robot.keypoint_frame("left_hand"), robot.keypoint_frame("right_hand")]
    q = robot.pose_q("stand")
    ik = FrameIK(robot, frames, [robot.keypoint_frame("pelvis")], q)
    points = np.array([robot.frame_placement(f, q)[0] for f in frames])
    rots = np.array([robot.frame_placement(robot.keypoint_frame("pelvis"), q)[1]])
    fine = ik.solve(q, FrameTargets(points, [1.0, 0.0], rots, [0.0]), q, dt=0.01)  # 0 weights: ignored, fine
    assert np.all(np.isfinite(fine))
    for weights, rot_weights, name in (([1.0, bad], [1.0], "FramePosition"), ([1.0, 1.0], [bad], "FrameOrientation")):
        with pytest.raises(InputError, match=rf"{name}: weight = {bad} must be finite and >= 0"):
            ik.solve(q, FrameTargets(points, weights, rots, rot_weights), q, dt=0.01)
