"""The punch's feature-space selection (issue #22 part 3) on the karate clip's punches (the first 600 frames).

Before the fix every rule selected a space that, without the punching arm, spans all 17 other HOAP-2 joints, so
``use_space`` restricted nothing. The punch's task is now its controller's model (right sole fixed, left sole held,
the CoM moved, the arm outside the space) and its ``held`` rule takes M from the reconstruction with the CoM still
reachable: 11 to 13 directions as riley's output changed during #19, keeping M − 6 of the 11 free
double-support directions.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from pipeline.artifacts import FeatureBasis, FeatureSpace, RobotTrajectory
from pipeline.control.double_support import com_jacobian_double_support
from pipeline.control.tasks import punching_arm
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
from plugins.features.extractors import PcaConfig, PcaExtractor
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.select_manipulability import ManipulabilitySelector, ManipulabilitySelectorConfig, sample_configurations
from plugins.select_manipulability._completion import held_reach
from plugins.select_manipulability._held import restrict_basis, space_recon

from ..conftest import clip


@functools.lru_cache(maxsize=1)
def punches() -> RobotTrajectory:
    """The karate clip's first 600 frames (the punches the punch benchmark learns from), retargeted to HOAP-2."""
    motion = C3dIngester(C3dIngesterConfig()).ingest(clip("cmu_135_02_karate_empi.c3d"), StageContext())
    motion = dataclasses.replace(motion, markers=motion.markers[:600], valid=motion.valid[:600])
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="hoap2"))


@functools.lru_cache(maxsize=1)
def basis() -> FeatureBasis:
    return PcaExtractor(PcaConfig(plot=False)).extract([punches()], StageContext())


@functools.lru_cache(maxsize=8)
def select(**cfg: object) -> FeatureSpace:
    config = ManipulabilitySelectorConfig(**{"task": "punch", "plot": False, **cfg})  # type: ignore[arg-type]
    return ManipulabilitySelector(config).select(basis(), [punches()], StageContext())


def _body_rank(space: FeatureSpace) -> int:
    robot = load_robot("hoap2")
    arm = [robot.joint_names.index(j) for j in punching_arm(robot)]
    w = np.array(space.components, dtype=float)
    w[arm] = 0.0
    return int(np.linalg.matrix_rank(w, tol=1e-8))


@pytest.mark.parametrize("cfg", [{"rule": "plateau"}, {"rule": "threshold"}])
def test_the_manipulability_rules_span_every_joint_but_the_arm(cfg: dict[str, str]) -> None:
    # the finding: M from the CoM manipulability (and the completion) leaves nothing to restrict
    assert _body_rank(select(**cfg)) == 17


def test_the_default_punch_space_excludes_free_directions_and_still_moves_the_com() -> None:
    robot = load_robot("hoap2")
    space = select()
    print(f"\npunch selection: M = {space.dims}\n{space.rule}")
    m = space.dims  # 11-13 as riley changed (#19); the bounds below are what makes it mean something
    assert 9 <= m < 17 and "held rule" in space.rule and f"chosen M = {m} " in space.rule
    w = np.asarray(space.components, dtype=float)
    arm = [robot.joint_names.index(j) for j in punching_arm(robot)]
    assert np.abs(w[arm]).max() == 0.0 and np.allclose(w.T @ w, np.eye(m))  # the arm outside, orthonormal
    free_body, free_space, reach = [], [], []
    body = np.eye(robot.n)[:, [i for i in range(robot.n) if i not in arm]]
    for q in sample_configurations([punches()], robot, 50):
        ds = com_jacobian_double_support(robot, q)  # what the punch controller solves: right sole fixed
        free_body.append(17 - np.linalg.matrix_rank(ds.constraint @ body))
        free_space.append(m - np.linalg.matrix_rank(ds.constraint @ w))
        jac = np.vstack([ds.com, ds.constraint])
        reach.append(held_reach(jac, w)[:3] / held_reach(jac, body)[:3])
    assert set(free_body) == {11} and set(free_space) == {m - 6}  # it excludes 17 - m of the 11 free directions
    assert f"keeps {m - 6} of the task's 11 free directions" in space.rule
    assert np.all(np.array(reach) > 0) and np.all(np.mean(reach, axis=0) > 0.05)  # the CoM moves, soles held
    assert float(space.recon_error[m - 1]) <= 0.01  # and it reconstructs the punches within 0.01 rad
    m_recon = int(np.argmax(np.asarray(space.recon_error) <= 0.01)) + 1
    assert f"M_recon = {m_recon} " in space.rule and m >= m_recon


def test_restricted_bases_are_nested_and_drop_features_that_add_no_direction() -> None:
    rng = np.random.default_rng(4)
    w = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    inside = np.array([True, True, True, True, False, False])
    out, kept = restrict_basis(w, inside)
    assert out.shape == (6, 4) and kept == [0, 1, 2, 3] and np.allclose(out.T @ out, np.eye(4))
    assert np.abs(out[~inside]).max() == 0.0
    for k in range(1, 5):  # the first k columns span what the first k masked features span
        masked = np.where(inside[:, None], w[:, :k], 0.0)
        assert np.allclose(out[:, :k] @ out[:, :k].T @ masked, masked)
    frames = rng.normal(size=(40, 6))
    recon = space_recon(frames, frames.mean(axis=0), out, inside)
    assert np.all(np.diff(recon) <= 1e-12) and recon[-1] == pytest.approx(0.0, abs=1e-12)


def test_an_explicit_rule_still_applies_to_the_punch() -> None:
    assert select(rule="fixed", fixed_dims=15, complete=False).dims == 15
