"""The exact box / equality step (pipeline/robot/ik/active_set.py, compiled in compiled_active_set.py; issues #19,
#25): on random feasible and infeasible problems it meets the KKT conditions and is the optimum an enumeration of
every active set finds, the compiled method is the numpy reference decision for decision, a warm start ends on the
same step, the relaxation order (velocity bound, then the hard rows) is followed and counted; on real clips riley
with ``active_set = "exact"`` keeps its held soles where ``"passes"`` let them go."""

from __future__ import annotations

import dataclasses
import itertools
from typing import Any

import numpy as np
import pytest

from pipeline.errors import ConfigError, InputError
from pipeline.robot.ik import IKConfig, active_set, compiled_active_set, frame_ik
from pipeline.robot.ik.box import _fixed_solve
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester, C3dIngesterConfig
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip

Problem = tuple[np.ndarray, ...]


def _problem(seed: int, n: int = 6, m: int = 2, scale: float = 20.0, box: float = 0.1) -> Problem:
    """A coupled problem: ``n`` variables, ``m`` softened equality rows, a free step ``scale`` times the box or so."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(2 * n, n))
    h = a.T @ a + 1e-2 * np.eye(n)
    g = rng.normal(scale=scale, size=n)
    c, d = rng.normal(size=(m, n)), rng.normal(scale=0.02, size=m)
    lo, hi = -rng.uniform(0.0, box, size=n), rng.uniform(0.0, box, size=n)
    return h, g, c, d, lo, hi, np.full(m, 1e-10)


def _cost(h: np.ndarray, g: np.ndarray, c: np.ndarray, d: np.ndarray, eps: np.ndarray, x: np.ndarray) -> float:
    """The objective the softened KKT system minimises: ½xᵀhx − gᵀx + ½ Σ (c x − d)² / ε."""
    return float(0.5 * x @ h @ x - g @ x + 0.5 * np.sum((c @ x - d) ** 2 / eps))


def _enumerated(h: np.ndarray, g: np.ndarray, c: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                eps: np.ndarray) -> np.ndarray:
    """The optimum by enumeration: every variable free, at lo or at hi; each choice's KKT solution, kept where it
    lies in the box; the cheapest of those."""
    n, m = len(g), len(d)
    kkt = np.block([[h, c.T], [c, -np.diag(eps)]])
    best, best_cost = np.zeros(n), np.inf
    for choice in itertools.product((0, 1, 2), repeat=n):
        side = np.array(choice)
        fixed = np.r_[side != 0, np.zeros(m, dtype=bool)]
        value = np.r_[np.where(side == 1, lo, np.where(side == 2, hi, 0.0)), np.zeros(m)]
        x = _fixed_solve(kkt, np.r_[g, d], fixed, value)[:n]
        if np.any(x < lo - 1e-9) or np.any(x > hi + 1e-9):
            continue
        cost = _cost(h, g, c, d, eps, x)
        if cost < best_cost:
            best, best_cost = x, cost
    return best


def _kkt_violation(h: np.ndarray, g: np.ndarray, c: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   eps: np.ndarray, x: np.ndarray) -> float:
    """The largest violation of the KKT conditions at ``x``, relative to the gradient's scale: outside the box, the
    softened rows ``c x − d = ε ν`` unmet, a gradient ``h x − g + cᵀν`` left on a free variable or of the wrong sign
    on a bound; ν the least-squares solution of the free variables' stationarity and the rows' ``ε ν = c x − d``
    scaled by 1 / √ε (better conditioned than ``(c x − d) / ε`` alone, whose rounding ε = 1e-12 amplifies to 1e-6)."""
    at_lo, at_hi = x <= lo + 1e-12, x >= hi - 1e-12
    free = ~(at_lo | at_hi)
    root = np.sqrt(eps)  # both of ν's equations, the rows' scaled by 1 / √ε (rows beyond the free variables)
    system = np.vstack((c[:, free].T, np.diag(root)))
    nu = np.linalg.lstsq(system, np.r_[(g - h @ x)[free], (c @ x - d) / root], rcond=None)[0]
    grad = h @ x - g + c.T @ nu
    scale = 1.0 + np.abs(g).max() + np.abs(h @ x).max() + np.abs(c.T @ nu).max(initial=0.0)  # rows unmet: ν ~ 1e10
    worst = max(float(np.max(lo - x, initial=0.0)), float(np.max(x - hi, initial=0.0))) * scale
    worst = max(worst, float(np.abs(grad[free]).max(initial=0.0)))
    worst = max(worst, float(np.max(-grad[at_lo], initial=0.0)), float(np.max(grad[at_hi], initial=0.0)))
    rows = float(np.abs(c @ x - d - eps * nu).max(initial=0.0))
    return max(worst / scale, rows)


def _solve(problem: Problem, compiled: bool, side: np.ndarray | None = None,
           stats: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    h, g, c, d, lo, hi, eps = problem
    n = len(g)
    side = np.zeros(n, dtype=np.int8) if side is None else side
    stats = np.zeros(active_set.STATS, dtype=np.int64) if stats is None else stats
    frozen = np.zeros(n, dtype=bool)
    fn = compiled_active_set.exact_box_solve if compiled else active_set.exact_box_solve
    x = fn(h, g, c, d, lo, hi, eps, frozen, side, np.clip(np.zeros(n), lo, hi), stats)
    return x, side, stats


@pytest.mark.parametrize("compiled", [False, True])
def test_the_exact_step_is_the_enumerated_optimum_and_meets_the_kkt_conditions(compiled: bool) -> None:
    """60 random problems (0-3 equality rows, steps from inside the box to 30 times it, boxes of zero width on one
    side): the step is the enumeration's optimum to 1e-9 and meets the KKT conditions to 1e-8 of the gradient's
    scale; never capped."""
    stats = np.zeros(active_set.STATS, dtype=np.int64)
    bound = 0
    for seed in range(60):
        problem = _problem(seed, m=seed % 4, scale=[0.05, 5.0, 30.0][seed % 3])
        if seed % 7 == 0:  # a variable at its lower bound already (a joint at its limit)
            problem[4][seed % 6] = 0.0
        x, side, _ = _solve(problem, compiled, stats=stats)
        np.testing.assert_allclose(x, _enumerated(*problem), rtol=0, atol=1e-9, err_msg=f"seed {seed}")
        h, g, c, d, lo, hi, eps = problem
        assert _kkt_violation(h, g, c, d, lo, hi, eps, x) <= 1e-8, seed
        bound += int(np.count_nonzero(side))
    assert stats[active_set.CAPPED] == 0
    assert bound > 60  # most problems end with bounds in the working set
    assert stats[active_set.CHANGES] > stats[active_set.SOLVES] / 2


def test_the_compiled_exact_step_is_the_reference_decision_for_decision() -> None:
    """200 random problems (up to 12 variables and 6 rows, random warm starts, frozen variables): the compiled
    method ends on the reference's working set after as many KKT solves and changes, the step to 1e-7 (as
    tests/robot/test_ik_compiled.py: the softened rows amplify rounding where more rows than free variables meet)."""
    ref_stats = np.zeros(active_set.STATS, dtype=np.int64)
    out_stats = np.zeros(active_set.STATS, dtype=np.int64)
    for seed in range(200):
        rng = np.random.default_rng(1000 + seed)
        n = int(rng.integers(3, 13))
        h, g, c, d, lo, hi, eps = _problem(seed, n=n, m=int(rng.integers(0, 7)), scale=float(rng.uniform(0.1, 40)))
        frozen = rng.uniform(size=n) < 0.1
        side = rng.integers(-1, 2, size=n).astype(np.int8)
        start = np.clip(np.zeros(n), lo, hi)
        side_ref, side_out = side.copy(), side.copy()
        ref = active_set.exact_box_solve(h, g, c, d, lo, hi, eps, frozen, side_ref, start, ref_stats)
        out = compiled_active_set.exact_box_solve(h, g, c, d, lo, hi, eps, frozen, side_out, start, out_stats)
        np.testing.assert_array_equal(side_out, side_ref, err_msg=f"seed {seed}")
        np.testing.assert_allclose(out, ref, rtol=0, atol=1e-7, err_msg=f"seed {seed}")
        assert np.all(out[frozen] == 0.0)
    np.testing.assert_array_equal(out_stats, ref_stats)


@pytest.mark.parametrize("compiled", [False, True])
def test_a_warm_start_from_the_final_working_set_ends_at_once_on_the_same_step(compiled: bool) -> None:
    """Solved again from the working set it ended on, a problem takes one KKT solve and no change, to the same
    step; from a wrong working set (every bound flipped) it still ends on the optimum."""
    for seed in range(20):
        problem = _problem(seed, m=2, scale=10.0)
        x, side, _ = _solve(problem, compiled)
        again, side_again, stats = _solve(problem, compiled, side=side.copy())
        assert stats[active_set.SOLVES] == 1 and stats[active_set.CHANGES] == 0, seed
        np.testing.assert_allclose(again, x, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(side_again, side)
        wrong, _, _ = _solve(problem, compiled, side=(-side).astype(np.int8))
        np.testing.assert_allclose(wrong, x, rtol=0, atol=1e-9)


def _pinned(seed: int, reach: float) -> tuple[Problem, np.ndarray, np.ndarray]:
    """A step with a velocity-like box of ±0.01 inside a position-like box of ±0.05 and two hard rows met by a step
    whose largest entry is ``reach`` times 0.01 (so: holdable in the first box for ``reach`` ≤ 1)."""
    h, g, c, _, _, _, eps = _problem(seed, n=6, m=2)
    x_needed = np.random.default_rng(seed).normal(size=6)
    x_needed *= 0.01 * reach / np.abs(x_needed).max()
    d = c @ x_needed
    lo, hi = np.full(6, -0.01), np.full(6, 0.01)
    return (h, g, c, d, lo, hi, eps), np.full(6, -0.05), np.full(6, 0.05)


@pytest.mark.parametrize("compiled", [False, True])
def test_the_velocity_bound_gives_way_before_the_hard_rows_and_both_are_counted(compiled: bool) -> None:
    """Hard rows that hold in the box: kept, stage FULL. Rows the velocity-like box cannot hold but one 2-8 times as
    wide can (in the position box): the box relaxed (stage RELAXED_VELOCITY, the rows to 1e-6, the step inside the
    position box). Rows no
    step in the position box holds (needed 100 times the box): the full box's step with the rows as weighted terms
    (softening 0.05: weight 20; inside the box), stage RELAXED_PINS, its rows off, the cost's optimum with them soft.
    Each counted in ``stats``."""
    step = compiled_active_set.exact_step if compiled else active_set.exact_step
    stages = []
    for seed in range(10):
        for reach in (0.5, 3.0, 100.0):
            (h, g, c, d, lo, hi, eps), lo_pos, hi_pos = _pinned(seed, reach)
            stats = np.zeros(active_set.STATS, dtype=np.int64)
            no_floor = np.zeros((0, 6)), np.zeros(0)
            dq, stage = step(h, g, c, d, eps, np.full(2, 0.05), lo, hi, lo_pos, hi_pos, np.zeros(6, dtype=bool),
                             np.zeros(6, dtype=np.int8), *no_floor, stats)
            residual = float(np.abs(c @ dq - d).max())
            if reach < 1:  # the needed step lies in the box: some step there holds the rows
                assert stage == active_set.FULL and residual <= active_set.HELD
            if stage == active_set.FULL:
                assert np.all(dq >= lo) and np.all(dq <= hi) and residual <= active_set.HELD
            elif stage == active_set.RELAXED_VELOCITY:
                assert np.all(dq >= lo_pos) and np.all(dq <= hi_pos) and residual <= active_set.HELD
                assert stats[active_set.VELOCITY_RELAXED] == 1
            else:
                assert np.all(dq >= lo) and np.all(dq <= hi) and residual > active_set.HELD
                assert stats[active_set.PINS_RELAXED] == 1
                np.testing.assert_allclose(dq, _enumerated(h, g, c, d, lo, hi, np.full(2, 0.05)), rtol=0, atol=1e-9)
            stages.append((reach, int(stage)))
    assert [s for r, s in stages if r == 3.0].count(active_set.RELAXED_VELOCITY) >= 3  # the position box holds them
    assert active_set.RELAXED_PINS not in [s for r, s in stages if r == 3.0]
    assert {s for r, s in stages if r == 100.0} == {active_set.RELAXED_PINS}


@pytest.mark.parametrize("compiled", [False, True])
def test_the_velocity_bound_gives_way_only_on_the_variables_that_move_the_hard_rows(compiled: bool) -> None:
    """Hard rows on variables 0-3 that need 3 times their box: those give way (within the position box), variables
    4-5 (zero columns: an arm while the legs hold the soles) keep their box though the cost pulls them far out."""
    step = compiled_active_set.exact_step if compiled else active_set.exact_step
    relaxed = 0
    for seed in range(10):
        (h, g, c, d, lo, hi, eps), lo_pos, hi_pos = _pinned(seed, 3.0)
        c[:, 4:] = 0.0
        g[4:] = 50.0  # far out of the box
        x_needed = np.zeros(6)
        x_needed[:4] = np.linalg.lstsq(c[:, :4], d, rcond=None)[0]
        x_needed[:4] *= 0.03 / np.abs(x_needed[:4]).max()
        d = c @ x_needed
        stats = np.zeros(active_set.STATS, dtype=np.int64)
        dq, stage = step(h, g, c, d, eps, np.full(2, 0.05), lo, hi, lo_pos, hi_pos, np.zeros(6, dtype=bool),
                         np.zeros(6, dtype=np.int8), np.zeros((0, 6)), np.zeros(0), stats)
        assert np.all(dq[4:] >= lo[4:]) and np.all(dq[4:] <= hi[4:]), seed
        assert np.all(dq >= lo_pos) and np.all(dq <= hi_pos)
        assert np.abs(c @ dq - d).max() <= active_set.HELD
        relaxed += int(stage == active_set.RELAXED_VELOCITY)
    assert relaxed >= 3


@pytest.mark.parametrize("compiled", [False, True])
def test_the_floor_points_are_held_by_the_exact_step(compiled: bool) -> None:
    """Floor rows the free step takes below z = 0: held on it (to the rows' softening) by the floor passes."""
    step = compiled_active_set.exact_step if compiled else active_set.exact_step
    held = 0
    for seed in range(20):
        h, g, c, d, lo, hi, eps = _problem(seed, scale=0.5)
        rng = np.random.default_rng(100 + seed)
        c_rows, c_z = rng.normal(size=(4, 6)), rng.uniform(0.0, 0.05, size=4)
        stats = np.zeros(active_set.STATS, dtype=np.int64)
        free, _, _ = _solve((h, g, c, d, lo, hi, eps), compiled)
        dq, _ = step(h, g, c, d, eps, eps, lo, hi, lo * 5, hi * 5, np.zeros(6, dtype=bool),
                     np.zeros(6, dtype=np.int8), c_rows, c_z, stats)
        assert np.all(c_z + c_rows @ dq >= -1e-6), seed
        held += int(np.any(c_z + c_rows @ free < -1e-9))
    assert held >= 5  # the free steps had points to hold


def test_an_unknown_active_set_is_one_clear_error() -> None:
    with pytest.raises(InputError, match="active_set = 'fast' must be one of passes, exact"):
        IKConfig(active_set="fast")
    with pytest.raises(ConfigError, match="active_set"):
        RileyConfig(active_set="fast")


def _retarget(name: str, robot_name: str, frames: int, mode: str) -> dict[str, object]:
    """riley with ``active_set = mode``, the floor targets outside the stance held as well (``hold_floor_targets``,
    riley's rule until 440eb00: the held soles whose pins the passes let go)."""
    motion = C3dIngester(C3dIngesterConfig(plot=False)).read(clip(name), StageContext(show_progress=False))
    if frames:
        motion = dataclasses.replace(motion, markers=motion.markers[:frames], valid=motion.valid[:frames])
    traj = RileyRetargeter(RileyConfig(plot=False, active_set=mode, hold_floor_targets=True)).retarget(
        motion, StageContext(robot_name=robot_name, show_progress=False))
    return dict(traj.report)


@pytest.mark.parametrize(("name", "robot_name", "frames"), [("cmu_85_02_jumptwist.c3d", "g1", 0),
                                                             ("cmu_135_02_karate_empi.c3d", "hoap2", 800)])
def test_riley_with_the_exact_step_keeps_the_held_soles_the_passes_let_go(name: str, robot_name: str,
                                                                          frames: int) -> None:
    """Two real clips where the passes' step lets held soles go (G1's whole jump twist: 9-83 frames, by 3-23 cm as
    riley's other parts changed; HOAP-2's karate, its first 800 frames: 11, by up to 1 cm): with the exact step
    every held sole stays within 1 mm of its pin on HOAP-2's karate; on G1's jump twist the frames off (touch-downs
    led faster than the legs follow) are no more and less far off; the report counts the relaxed frames."""
    passes = _retarget(name, robot_name, frames, "passes")
    exact = _retarget(name, robot_name, frames, "exact")
    off_passes, off_exact = passes["held_soles"], exact["held_soles"]
    assert isinstance(off_passes, dict) and isinstance(off_exact, dict)
    assert off_passes["frames_off"] > 0 and off_passes["max_off_mm"] > 5.0  # the passes let a sole go
    assert off_exact["frames_off"] <= off_passes["frames_off"]
    assert off_exact["max_off_mm"] < min(15.0, off_passes["max_off_mm"])
    if robot_name == "hoap2":
        assert off_exact["frames_off"] == 0 and off_exact["max_off_mm"] < 1.0
    counts, counts_passes = exact["active_set"], passes["active_set"]
    assert isinstance(counts, dict) and isinstance(counts_passes, dict)
    assert counts["mode"] == "exact" and counts_passes["mode"] == "passes"
    relaxed = int(counts["velocity_relaxed_frames"]) + int(counts["pins_relaxed_frames"])
    assert relaxed < int(str(exact["frames"])) / 10
    # a held sole off its pin where no step relaxed the pins is counted (the pose the linearised steps reach misses)
    assert int(counts["unheld_frames"]) <= off_exact["frames_off"]
    if not counts["pins_relaxed_frames"]:
        assert counts["unheld_frames"] == off_exact["frames_off"]
    assert counts_passes["unheld_frames"] == 0  # the passes' cycling step is what held_soles measures
    assert float(str(exact["penetration_max_mm"])) <= 2.0 and exact["joint_limit_violations"] == 0


def test_a_frame_whose_widened_box_misses_the_pins_is_settled_with_the_soles_weighted() -> None:
    """G1's karate, frames 3150-3600 (a wide stance no pose within the joint limits holds on both soles), with the
    torque relief on: the exact step widens the velocity box on the legs every frame and the soles still miss their
    pins; each such frame is solved again with the soles weighted (``settled_frames``), so no joint runs at the
    widest box's 8 times its bound for a pin it does not reach and the soles stay within 0.2 m of their pins
    (without it: a knee at 8 times its bound and a sole 1.37 m off after the frames whose pins gave way)."""
    from pipeline.robot import feasibility, load_robot

    motion = C3dIngester(C3dIngesterConfig(plot=False)).read(clip("cmu_135_02_karate_empi.c3d"),
                                                             StageContext(show_progress=False))
    motion = dataclasses.replace(motion, markers=motion.markers[3150:3600], valid=motion.valid[3150:3600])
    traj = RileyRetargeter(RileyConfig(plot=False, active_set="exact", torque_relief="on")).retarget(
        motion, StageContext(robot_name="g1", show_progress=False))
    counts, held = traj.report["active_set"], traj.report["held_soles"]
    settled = {t for a, b in counts["settled_ranges"] for t in range(a, b + 1)}
    relaxed = {t for a, b in counts["velocity_relaxed_ranges"] for t in range(a, b + 1)}
    assert counts["settled_frames"] > 100 and settled <= relaxed
    robot = load_robot("g1")
    speed = np.abs(np.diff(traj.joint_pos, axis=0)) * traj.rate / feasibility.planning_velocity(
        robot.description.velocity_limit)
    assert speed.max() < compiled_active_set.WIDEN[-1] - 1e-6
    assert held["max_off_mm"] < 200.0
    assert traj.report["joint_limit_violations"] == 0 and traj.report["penetration_max_mm"] <= 2.0


def _recorded(name: str, robot_name: str, frames: int) -> list[tuple[Any, ...]]:
    """riley (at its defaults) on the first ``frames`` frames of a repository clip, recording each FrameIK.solve's
    inputs (the IK, q, targets, q_prev, dt, iterations, q_before)."""
    motion = C3dIngester(C3dIngesterConfig(plot=False)).read(clip(name), StageContext(show_progress=False))
    motion = dataclasses.replace(motion, markers=motion.markers[:frames], valid=motion.valid[:frames])
    calls: list[tuple[Any, ...]] = []
    original = frame_ik.FrameIK.solve

    def recording(self: frame_ik.FrameIK, q: np.ndarray, targets: frame_ik.FrameTargets, q_prev: np.ndarray,
                  dt: float, iterations: int | None = None, q_before: np.ndarray | None = None) -> np.ndarray:
        calls.append((self, q.copy(), targets, q_prev.copy(), dt, iterations,
                      None if q_before is None else q_before.copy()))
        return original(self, q, targets, q_prev, dt, iterations, q_before)

    frame_ik.FrameIK.solve = recording  # type: ignore[method-assign]
    try:
        RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name=robot_name,
                                                                                show_progress=False))
    finally:
        frame_ik.FrameIK.solve = original  # type: ignore[method-assign]
    return calls


def _exact_twin(ik: frame_ik.FrameIK, compiled: bool) -> frame_ik.FrameIK:
    """A FrameIK built as riley built ``ik``, with the exact step (compiled or the numpy reference)."""
    robot = ik.robot
    twin = frame_ik.FrameIK(robot, [robot.model.frames[t.frame].name for t in ik.points],
                            [robot.model.frames[t.frame].name for t in ik.orientations], ik.posture.reference,
                            dataclasses.replace(ik.config, compiled=compiled, active_set="exact"))
    twin.posture.weight = ik.posture.weight
    twin.set_floor_corners([(next(k for k, p in enumerate(ik.points) if p is f.unless), f.offsets) for f in ik.floors])
    return twin


def test_on_a_real_clip_the_compiled_exact_step_is_the_reference_and_each_step_meets_the_kkt_conditions() -> None:
    """HOAP-2 on the karate clip's first 700 frames (riley's targets, each frame solved from the same inputs): the
    compiled exact step and the numpy reference agree to 1e-9 rad on every frame and count the same relaxations;
    every box solve the reference made (recorded) meets the KKT conditions to 1e-9 of its gradient's scale."""
    calls = _recorded("cmu_135_02_karate_empi.c3d", "hoap2", 700)
    fast, slow = _exact_twin(calls[0][0], compiled=True), _exact_twin(calls[0][0], compiled=False)
    solves: list[tuple[np.ndarray, ...]] = []
    original = active_set.exact_box_solve

    def kept(h: np.ndarray, g: np.ndarray, c: np.ndarray, d: np.ndarray, lo: np.ndarray, hi: np.ndarray,
             eps: np.ndarray, *rest: Any) -> np.ndarray:
        x = original(h, g, c, d, lo, hi, eps, *rest)
        solves.append((h.copy(), g.copy(), c.copy(), d.copy(), lo.copy(), hi.copy(), eps.copy(), x.copy()))
        return x

    worst = 0.0
    active_set.exact_box_solve = kept  # type: ignore[assignment]
    try:
        for _, q, targets, q_prev, dt, iterations, q_before in calls:
            a = fast.solve(q, targets, q_prev, dt, iterations, q_before)
            b = slow.solve(q, targets, q_prev, dt, iterations, q_before)
            worst = max(worst, float(np.abs(a - b).max()))
    finally:
        active_set.exact_box_solve = original
    assert len(calls) == 700 and worst <= 1e-9
    np.testing.assert_array_equal(fast.problem.exact_stats[active_set.STEPS:],
                                  slow.problem.exact_stats[active_set.STEPS:])
    assert fast.relaxed()[0] > 0  # the clip's stretch has steps whose velocity bound was relaxed
    bounded = 0
    for h, g, c, d, lo, hi, eps, x in solves:
        assert _kkt_violation(h, g, c, d, lo, hi, eps, x) <= 1e-9
        bounded += int(np.any((x <= lo + 1e-12) | (x >= hi - 1e-12)))
    assert len(solves) >= 1400 and bounded > len(solves) / 10  # real steps with bounds in their working sets
