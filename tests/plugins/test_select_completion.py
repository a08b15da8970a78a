"""The selector's completion (issues #22 part 4, #25): a feature space must reach each task variable alone.

On the shared squat retargeted to HOAP-2 the default (plateau) rule takes all 21 features, which span joint space,
so nothing is added. The dissertation's M = 18 and the threshold rule's M = 17 reach the soles' angles and their
relative placement with the CoM held at under a tenth of joint space's speed (their J W is ill-conditioned there),
and the completion adds the leg directions they lack -- up to all 21 joints on HOAP-2. The held reach itself is
checked against a direct least-squares solution on made-up Jacobians.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.tasks import TASKS
from pipeline.robot import load_robot
from plugins.select_manipulability import sample_configurations
from plugins.select_manipulability._completion import complete, held_reach, needed_directions

from .test_select_manipulability import DISSERTATION_M, retargeted_squat, select
from .test_selection_rule import pca


def test_held_reach_is_the_speed_in_one_variable_with_the_others_held():
    rng = np.random.default_rng(5)
    jac, basis = rng.normal(size=(3, 6)), np.linalg.qr(rng.normal(size=(6, 4)))[0]
    reach = held_reach(jac, basis)
    for i in range(3):  # the smallest feature rate moving variable i alone at unit speed, by least squares
        y = np.linalg.lstsq(jac @ basis, np.eye(3)[i], rcond=None)[0]
        assert np.allclose(jac @ basis @ y, np.eye(3)[i]) and reach[i] == pytest.approx(1 / np.linalg.norm(y))
    # a variable the basis moves only together with another one cannot be moved alone: reach 0
    coupled = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    assert held_reach(coupled, np.eye(3)).tolist() == [0.0, 0.0, 2.0]
    # Fig. 5.5's reach (the row norm, other variables free) is never below the held reach
    assert np.all(np.linalg.norm(jac @ basis, axis=1) >= reach - 1e-12)


def test_needed_directions_are_orthonormal_outside_the_basis_and_complete_joint_space():
    rng = np.random.default_rng(6)
    jacs = [rng.normal(size=(3, 7)) for _ in range(4)]
    basis = np.linalg.qr(rng.normal(size=(7, 3)))[0]
    dirs, weights = needed_directions(jacs, basis)
    assert dirs.shape == (7, 4) and weights.shape == (4,) and np.all(np.diff(weights) <= 1e-12)
    assert np.allclose(dirs.T @ dirs, np.eye(4)) and np.allclose(basis.T @ dirs, 0.0, atol=1e-12)
    done = complete(jacs, basis, 0.05)
    assert np.allclose(done.held_reach[-1], 1.0)  # the basis plus every candidate spans joint space
    assert done.count >= 1 and np.allclose(done.directions, dirs[:, :done.count])
    assert np.all(np.diff(done.held_reach, axis=0)[done.count:] <= 0.05)  # later candidates add at most 5 %
    assert complete(jacs, np.eye(7), 0.05).count == 0  # a basis of joint space needs nothing


def test_the_default_selection_on_hoap2_spans_joint_space_and_adds_nothing():
    space = select(pca(True))
    print(f"\ndefault selection on HOAP-2: M = {space.dims}\n{space.rule}")
    assert space.dims == 21 and "W_M spans joint space, nothing to add: M = 21" in space.rule


@pytest.mark.parametrize(("rule", "m"), [("fixed", DISSERTATION_M), ("threshold", 17)])
def test_the_dissertations_and_the_threshold_spaces_lack_held_leg_directions(rule, m):
    robot = load_robot("hoap2")
    bare, done = select(pca(True), rule=rule, complete=False), select(pca(True), rule=rule)
    assert bare.dims == m
    print(f"\n{rule}: M = {bare.dims} -> {done.dims}\n{done.rule.split('; completion ')[1]}")
    qs = sample_configurations([retargeted_squat()], robot, 50)
    executed = [TASKS["squat"].executed_state(robot, q).joint_jacobian for q in qs]
    full = np.mean([held_reach(j, np.eye(21)) for j in executed], axis=0)
    before = np.mean([held_reach(j, bare.components) for j in executed], axis=0) / full
    after = np.mean([held_reach(j, done.components) for j in executed], axis=0) / full
    assert before.min() < 0.1 and np.all(after >= 0.95)  # W_M is far from joint space's held reach; completed, not
    assert done.dims > m and np.allclose(done.components[:, :m], bare.components)  # W_M kept, directions appended
    added = done.components[:, m:]
    assert np.allclose(added.T @ added, np.eye(done.dims - m)) and np.allclose(bare.components.T @ added, 0,
                                                                                    atol=1e-10)
    legs = list(robot.joint_group_indices("legs"))
    assert np.all(np.linalg.norm(added[legs], axis=0) > 0.9)  # what they add is leg motion
    assert f"M = {m} + {done.dims - m} = {done.dims}" in done.rule
