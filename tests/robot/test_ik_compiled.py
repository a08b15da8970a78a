"""The compiled step (pipeline/robot/ik/compiled_step.py, issue #24) against the numpy reference it replaces
(pipeline/robot/ik/box.py, the solver of before #24): the box / equality active set on random problems, the
compiled rotation log against ``pinocchio.log3``, and whole retargets of the repository's short clips (riley's own
per-frame targets, replayed) with ``IKConfig(compiled=True)`` against ``compiled=False``."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from pipeline.robot.ik import box, compiled_step, frame_ik
from pipeline.robot.ik.frame_rows import _log3
from pipeline.stages import StageContext
from plugins.bvh_ingest import BvhIngester, BvhIngesterConfig
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import REPO


def _stats() -> np.ndarray:
    return np.zeros(compiled_step.STATS, dtype=np.int64)


def _problem(seed: int, n: int = 8, m: int = 3, scale: float = 20.0) -> tuple[np.ndarray, ...]:
    """A coupled problem: ``n`` variables, ``m`` equality rows, a step ``scale`` times the box or so."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(2 * n, n))
    h = a.T @ a + 1e-2 * np.eye(n)
    g = rng.normal(scale=scale, size=n)
    c, d = rng.normal(size=(m, n)), rng.normal(scale=0.02, size=m)
    return h, g, c, d, np.full(n, -0.1), np.full(n, 0.1), np.full(m, 1e-10)


def _at_bounds(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    return np.where(np.abs(x - lo) <= 1e-12, -1, np.where(np.abs(x - hi) <= 1e-12, 1, 0))


@pytest.mark.parametrize("release", [False, True])
def test_the_compiled_box_solve_is_the_reference_one(release: bool) -> None:
    """60 random problems (with and without equality rows, frozen variables, steps far outside the box and
    inside it): the compiled active set ends on the reference's bounds, the free variables to rounding (as the
    softened equality rows amplify it: 1e-8 where three rows meet one free variable, 1e-12 on most)."""
    stats = _stats()
    tight = 0
    for seed in range(60):
        m = seed % 4
        h, g, c, d, lo, hi, eps = _problem(seed, m=m, scale=[0.05, 5.0, 30.0][seed % 3])
        frozen = np.zeros(len(g), dtype=bool)
        if seed % 5 == 0:
            frozen[seed % len(g)] = True
        ref = box.box_solve(h, g, c, d, lo, hi, eps, frozen, release=release)
        out = compiled_step.box_solve(h, g, c, d, lo, hi, eps, frozen, 12, release, stats)
        np.testing.assert_array_equal(_at_bounds(out, lo, hi), _at_bounds(ref, lo, hi), err_msg=f"seed {seed}")
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-7, err_msg=f"seed {seed}")
        tight += bool(np.abs(out - ref).max() <= 1e-12)
    assert tight >= 50
    assert stats[compiled_step.BOXES] == 60
    assert stats[compiled_step.SOLVES] >= 60
    if release:  # both outcomes of the release passes were met
        assert stats[compiled_step.SETTLED] > 0 and stats[compiled_step.UNSETTLED] > 0


def test_the_compiled_floor_passes_are_the_reference_ones() -> None:
    """Floor rows that the free step takes below z = 0: held there by both, to rounding."""
    stats = _stats()
    held = 0
    for seed in range(20):
        h, g, c, d, lo, hi, eps = _problem(seed, scale=0.5)
        rng = np.random.default_rng(100 + seed)
        c_rows, c_z = rng.normal(size=(4, len(g))), rng.uniform(0.0, 0.05, size=4)
        frozen = np.zeros(len(g), dtype=bool)
        dq = box.box_solve(h, g, c, d, lo, hi, eps, frozen, release=True)
        ref = box.floor_passes(c_rows, c_z, dq, h, g, c, d, lo, hi, eps, frozen, True)
        out = compiled_step.floor_passes(c_rows, c_z, dq.copy(), h, g, c, d, lo, hi, eps, frozen, True, stats)
        np.testing.assert_array_equal(_at_bounds(out, lo, hi), _at_bounds(ref, lo, hi), err_msg=f"seed {seed}")
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-7, err_msg=f"seed {seed}")
        held += int(np.any(c_z + c_rows @ dq < -1e-9))
    assert held >= 5  # the passes had points to hold


def test_the_compiled_rotation_log_is_pinocchios() -> None:
    """Random rotations from 1e-9 rad to just short of π, orthonormal and 1e-12 off it: ``pinocchio.log3`` to
    1e-12 (the same formula, its sums in another order; θ / sin θ ≈ 75 at 3.1 rad amplifies them); near π the
    compiled log declines (the residual is left to pinocchio)."""
    rng = np.random.default_rng(5)
    out = np.empty(3)
    for angle in [1e-9, 1e-6, 1e-3, 0.1, 1.0, 2.5, 3.1]:
        for _ in range(5):
            axis = rng.normal(size=3)
            r = pin.exp3(angle * axis / np.linalg.norm(axis))
            r_noisy = r + rng.normal(scale=1e-12, size=(3, 3))  # not quite orthonormal, as a product of rotations
            for m in (r, r_noisy):
                assert _log3(m, out)
                np.testing.assert_allclose(out, pin.log3(m), rtol=0, atol=1e-14 if angle < 1.0 else 1e-12)
    assert not _log3(pin.exp3(np.array([0.0, 0.0, np.pi - 1e-7])), out)


def _replay(robot_name: str, path: str, frames: int) -> tuple[list[Any], list[np.ndarray]]:
    """Riley on the first ``frames`` frames of a repository clip, recording what each FrameIK.solve was given."""
    motion = BvhIngester(BvhIngesterConfig(plot=False)).read(REPO / path, StageContext(show_progress=False))
    motion = dataclasses.replace(motion, markers=motion.markers[:frames], valid=motion.valid[:frames])
    calls: list[Any] = []
    outs: list[np.ndarray] = []
    original = frame_ik.FrameIK.solve

    def recording(self: frame_ik.FrameIK, q: np.ndarray, targets: frame_ik.FrameTargets, q_prev: np.ndarray,
                  dt: float, iterations: int | None = None, q_before: np.ndarray | None = None) -> np.ndarray:
        calls.append((self, q.copy(), targets, q_prev.copy(), dt, iterations,
                      None if q_before is None else q_before.copy()))
        out = original(self, q, targets, q_prev, dt, iterations, q_before)
        outs.append(out.copy())
        return out

    frame_ik.FrameIK.solve = recording  # type: ignore[method-assign]
    try:
        RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name=robot_name,
                                                                                show_progress=False))
    finally:
        frame_ik.FrameIK.solve = original  # type: ignore[method-assign]
    return calls, outs


def _twin(ik: frame_ik.FrameIK, compiled: bool) -> frame_ik.FrameIK:
    """A FrameIK built as riley built ``ik`` (frames, nominal pose, options, posture weights, floor corners)."""
    robot = ik.robot
    twin = frame_ik.FrameIK(robot, [robot.model.frames[t.frame].name for t in ik.points],
                            [robot.model.frames[t.frame].name for t in ik.orientations], ik.posture.reference,
                            dataclasses.replace(ik.config, compiled=compiled))
    twin.posture.weight = ik.posture.weight
    twin.set_floor_corners([(ik.points.index(f.unless), f.offsets) for f in ik.floors])
    return twin


@pytest.mark.parametrize("robot_name", ["hoap2", "g1"])
def test_a_retarget_with_the_compiled_step_is_the_reference_one(robot_name: str) -> None:
    """The BVH walk's first 240 frames: every frame riley solved (compiled), solved again from the same inputs with
    the numpy reference, agrees to 1e-9 rad; and riley's targets solved frame after frame from the first, each
    path on its own solutions, stay within 1e-6 rad of each other (issue #24's bound) on every frame."""
    calls, outs = _replay(robot_name, "tests/data/cmu_12_01_walk.bvh", 240)
    fast, slow = _twin(calls[0][0], compiled=True), _twin(calls[0][0], compiled=False)
    worst_frame = worst_chain = 0.0
    chains: dict[bool, list[np.ndarray]] = {True: [], False: []}
    for t, (_, q, targets, q_prev, dt, iterations, q_before) in enumerate(calls):
        single = slow.solve(q, targets, q_prev, dt, iterations, q_before)
        worst_frame = max(worst_frame, float(np.abs(single - outs[t]).max()))
        for ik, chain in ((fast, chains[True]), (slow, chains[False])):
            start = chain[-1] if t else q
            chain.append(ik.solve(start, targets, start, dt, iterations, chain[-2] if t >= 2 else None))
        worst_chain = max(worst_chain, float(np.abs(chains[True][-1] - chains[False][-1]).max()))
    assert len(calls) >= 230  # the BVH's T-pose frame is dropped
    assert worst_frame <= 1e-9
    assert worst_chain <= 1e-6
    assert np.abs(chains[True][-1] - chains[True][0]).max() > 0.05  # the robot walked
    assert fast.problem.stats[compiled_step.SOLVES] > 0 and slow.problem.stats[compiled_step.SOLVES] == 0
