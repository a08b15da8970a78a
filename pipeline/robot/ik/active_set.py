"""The exact box / equality step (issues #19, #25): a warm-started primal active set that keeps the hard rows.

Each Gauss–Newton step of :class:`pipeline.robot.ik.solver.IKProblem` is the bounded least squares

    min ½ dqᵀ H dq − gᵀ dq   s.t.  C dq = d (the hard rows, softened by ε in the KKT system),  lo ≤ dq ≤ hi

The ``"passes"`` active set (:func:`pipeline.robot.ik.box.box_solve`) fixes and releases bounds around the KKT
solution and, where its passes cycle, falls back to a clipped step that breaks the hard rows (held soles slid by up
to 33 cm on G1's fast clips). ``IKConfig(active_set="exact")`` runs this module's method instead (compiled:
:mod:`.compiled_active_set`, the same arithmetic to rounding):

* **Primal active set** (Nocedal & Wright, Algorithm 16.3) over the box, the hard rows kept in every KKT solve
  (:func:`pipeline.robot.ik.box._fixed_solve`, the solver's own system). Every iterate lies in the box: a step
  towards the working set's minimiser stops at the first bound it meets, which joins the working set (every bound
  met at that step length together); at a minimiser inside the box the bound whose multiplier points most into the
  box leaves it; the step is optimal (KKT) once no multiplier does.
* **Warm start**: ``side`` (n,) int8 (−1 at lo, +1 at hi, 0 free) is the working set the step starts from and the
  one it ends on (the solver keeps it from step to step and frame to frame); the start point is ``clip(0, lo,
  hi)`` with the working set's variables on their bounds, and every variable the start puts on a bound joins it.
* **Termination**: with every variable on a bound in the working set, a step after a release moves the released
  variable strictly inward, so the (strictly convex) cost falls strictly between two working-set minimisers and no
  working set comes back: the method ends after finitely many changes. Rounding could still make it revisit, so
  it also stops after :data:`MAX_CHANGES` changes per variable and returns the iterate it reached (in the box, its
  cost no higher than the start's), counted in ``stats[CAPPED]``.
* **Relaxation order** where the box and the hard rows cannot all hold (a hard row's residual ``|C dq − d|``
  above :data:`HELD` after the solve): first the velocity (and acceleration) bound gives way, on the joints that
  move a hard row only (a nonzero column of ``C``; an arm keeps its bound while the legs hold the soles): the box
  widened 2, 4, then 8 times about its centre, within the joint position limits (:data:`WIDEN`), the first stage
  whose step holds the rows kept (``stats[VELOCITY_RELAXED]``); if none does, the hard rows become their tasks'
  weighted terms for that step (softening ``1 / weight``, as the task would be were it not hard: the held sole as
  riley's stance-foot weight; the floor points stay hard) and the step is solved in the full box
  (``stats[PINS_RELAXED]``): the pins then give way as far as the other tasks ask, not by whatever a penalty of
  1e8 – 1e12 trades for a micrometre. Position limits are never relaxed, a hard row is never dropped.

Opt-in, not the default (``python -m benchmarks.retarget_acceleration robot=hoap2|g1 --search active_set=exact``
on the 7 shared clips, riley at b34b4a3): it holds the held soles where the passes let them go (frames a held sole
is > 1 mm off its pin: HOAP-2 karate 88 -> 4, jump twist 47 -> 11, breakdance 499 -> 123; G1 karate 503 -> 431,
breakdance 182 -> 124), the four slow clips are unchanged on both robots, HOAP-2's jump twist is better (RMS 4.72 ->
4.24 cm, base acceleration 894 -> 462 m/s², time scale found 12.9 -> 12.4) and the speed is the same (karate 0.99x
the passes on HOAP-2, 1.05x on G1); but at b34b4a3 HOAP-2's breakdance and G1's karate no longer passed the preflight
at any time scale the search reached. Two of riley's parts caused it, fixed at 9c94004
(``docs/results/retarget_acceleration_exact_vs_passes_{hoap2,g1}_9c94004.jsonl``): the torque relief's re-solve
dropped the velocity box (an arm at 411 rad/s) and kept the soles held where no pose holds them, leaving 4 poses
over held still (the search's need inf); it now widens the box 2, 4, 8 times, then weights the soles, before it
drops the box (:mod:`plugins.riley.torque`). And in G1's wide karate stance no pose within the joint limits holds
both soles: the widened box let a knee run at 8 times its bound every other frame while the two Gauss–Newton steps
flipped between two poses (need 173); such a frame is now solved again with the soles weighted
(:meth:`plugins.riley.pins.HeldSoles.settle`) and the frames off with no relaxation are counted (``unheld_frames``).
With both, every HOAP-2 shared clip passes the preflight at the time scale found (breakdance 44.4, RMS there 4.15 cm
against the passes' 30.2 and 4.22; karate 8.5 against 8.7) and G1's karate does (71.6, RMS 6.18 cm, against the
passes' 90.9 and 12.29); G1's breakdance is refused with either (exact: need 106 > 100 on the second try). The
karate retarget's CPU time is 0.97x the passes' (``benchmarks/retarget_speed.py --options '{"active_set":
"exact"}'``, best of 2, load 4). Still opt-in: HOAP-2's breakdance is found at 44.4, not 30.2, and the velocity
relaxation is what riley promises not to do (plan below the velocity limit at the given time scale,
tests/plugins/test_riley_quality.py: the jump-twist stretch at time scale 1 then moves a joint at 9.8 rad/s, twice
the 4.9 planned); a retarget at a given time scale would pass the velocity check only where no step relaxed.

The floor points are then held as in :func:`pipeline.robot.ik.box.floor_passes` (rows added for the points the step
takes below z = 0, :data:`FLOOR_PASSES` passes), each pass solved by the same method.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from pipeline.robot.ik.box import _fixed_solve
from pipeline.robot.ik.compiled_active_set import (  # defined there: numba's cache keys on the compiled file
    CAPPED,
    CHANGES,
    FULL,
    HELD,
    MAX_CHANGES,
    PINS_RELAXED,
    RELAXED_PINS,
    RELAXED_VELOCITY,
    STATS,
    STEPS,
    VELOCITY_RELAXED,
    WIDEN,
)
from pipeline.robot.ik.compiled_step import FLOOR_PASSES, FLOOR_SOFTENING, SOLVES

Vec = NDArray[np.float64]
Side = NDArray[np.int8]
__all__ = ["CAPPED", "CHANGES", "FLOOR_PASSES", "FLOOR_SOFTENING", "FULL", "HELD", "MAX_CHANGES", "PINS_RELAXED",
           "RELAXED_PINS", "RELAXED_VELOCITY", "SOLVES", "STATS", "STEPS", "VELOCITY_RELAXED", "WIDEN",
           "exact_box_solve", "exact_step", "held", "widened"]


def exact_box_solve(h: Vec, g: Vec, c: Vec, d: Vec, lo: Vec, hi: Vec, eps: Vec, frozen: NDArray[np.bool_],
                    side: Side, start: Vec, stats: NDArray[np.int64]) -> Vec:
    """min ½dqᵀh dq − gᵀdq  s.t.  c dq = d (softened by ``eps``),  lo ≤ dq ≤ hi,  dq[frozen] = 0, from ``start``
    (n, inside the box) and the working set ``side`` (updated in place to the one it ends on); module docstring."""
    n, m = len(g), len(d)
    kkt = np.empty((n + m, n + m))
    kkt[:n, :n], kkt[:n, n:], kkt[n:, :n], kkt[n:, n:] = h, c.T, c, -np.diag(eps)
    rhs = np.concatenate((g, d))
    dq = np.array(start, dtype=float)
    _start_side(dq, lo, hi, frozen, side)
    fixed = np.zeros(n + m, dtype=bool)
    value = np.zeros(n + m)
    for _ in range(MAX_CHANGES * n + 8):
        fixed[:n] = frozen | (side != 0)
        value[:n] = np.where(side < 0, lo, np.where(side > 0, hi, 0.0))
        value[:n][frozen] = 0.0
        stats[SOLVES] += 1
        x = _fixed_solve(kkt, rhs, fixed, value)
        p = x[:n] - dq
        alpha, block = _step_length(dq, p, lo, hi, fixed[:n])
        if alpha < 1.0:
            dq += alpha * p
            stats[CHANGES] += 1
            for j in np.flatnonzero(block):
                side[j] = -1 if p[j] < 0 else 1
                dq[j] = lo[j] if p[j] < 0 else hi[j]
            continue
        dq = x[:n].copy()
        worst = _most_wrong(kkt, rhs, x, side, frozen)
        if worst < 0:
            return dq
        side[worst] = 0
        stats[CHANGES] += 1
    stats[CAPPED] += 1
    return dq


def _start_side(dq: Vec, lo: Vec, hi: Vec, frozen: NDArray[np.bool_], side: Side) -> None:
    """The start's working set in place: ``side`` where its bound is finite, plus every variable ``dq`` has on a
    bound (or a box of zero width); the working set's variables moved onto their bounds, frozen ones freed."""
    side[(side < 0) & ~np.isfinite(lo)] = 0
    side[(side > 0) & ~np.isfinite(hi)] = 0
    side[(side == 0) & (dq <= lo)] = -1
    side[(side == 0) & (dq >= hi)] = 1
    side[frozen] = 0
    dq[side < 0] = lo[side < 0]
    dq[side > 0] = hi[side > 0]
    dq[frozen] = 0.0


def _step_length(dq: Vec, p: Vec, lo: Vec, hi: Vec, fixed: NDArray[np.bool_]) -> tuple[float, NDArray[np.bool_]]:
    """The largest α ≤ 1 with ``dq + α p`` in the box (free variables only) and the variables whose bound α meets
    (to 1e-12 of the step; none when α = 1)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(p < 0, (lo - dq) / p, np.where(p > 0, (hi - dq) / p, np.inf))
    ratio = np.where(fixed | ~(ratio >= 0), np.where(fixed, np.inf, 0.0), ratio)  # rounding: a bound passed is met
    alpha = float(ratio.min(initial=np.inf))
    if alpha >= 1.0:
        return 1.0, np.zeros(len(p), dtype=bool)
    return alpha, ratio <= alpha + 1e-12


def _most_wrong(kkt: Vec, rhs: Vec, x: Vec, side: Side, frozen: NDArray[np.bool_]) -> int:
    """The working-set variable whose multiplier points furthest into the box (beyond the solver's 1e-9 relative
    cut of :func:`pipeline.robot.ik.box._wrong_sign`), −1 if none: the KKT conditions hold."""
    n = len(side)
    pull = rhs[:n] - kkt[:n] @ x  # > 0: the cost falls as the variable grows
    inward = np.where(side > 0, -pull, pull)
    inward[(side == 0) | frozen] = -np.inf
    k = int(np.argmax(inward))
    return k if inward[k] > 1e-9 * (1.0 + np.abs(pull).max()) else -1


def held(c: Vec, d: Vec, dq: Vec) -> bool:
    """Whether every hard row's residual ``|c dq − d|`` is at most :data:`HELD`."""
    return not len(d) or float(np.abs(c @ dq - d).max()) <= HELD


def exact_step(h: Vec, g: Vec, c: Vec, d: Vec, eps: Vec, eps_relaxed: Vec, lo: Vec, hi: Vec, lo_pos: Vec,
               hi_pos: Vec, frozen: NDArray[np.bool_], side: Side, c_rows: Vec, c_z: Vec,
               stats: NDArray[np.int64]) -> tuple[Vec, int]:
    """One step's ``dq`` and the stage it ended at (:data:`FULL`, :data:`RELAXED_VELOCITY`, :data:`RELAXED_PINS`):
    the full box ``[lo, hi]``, then the position limits ``[lo_pos, hi_pos]`` alone where the hard rows cannot hold
    in it, then the floor points (rows ``c_rows``, heights ``c_z``) the step takes below z = 0 held there (module
    docstring). ``side`` is the full box's working set, in and out; ``eps_relaxed`` the hard rows' softening where
    they cannot hold (:data:`RELAXED_PINS`: ``1 / weight`` of their tasks, the floor points' kept)."""
    stats[STEPS] += 1
    dq, stage = _relaxing(h, g, c, d, eps, eps_relaxed, lo, hi, lo_pos, hi_pos, frozen, side, stats)
    active = np.zeros(len(c_z), dtype=bool)
    for _ in range(FLOOR_PASSES):
        low = (c_z + c_rows @ dq < -1e-9) & ~active
        if not low.any():
            break
        active |= low
        c2, d2 = np.vstack((c, c_rows[active])), np.concatenate((d, -c_z[active]))
        floor = np.full(int(active.sum()), FLOOR_SOFTENING)
        eps2, relaxed2 = np.concatenate((eps, floor)), np.concatenate((eps_relaxed, floor))
        dq, stage = _relaxing(h, g, c2, d2, eps2, relaxed2, lo, hi, lo_pos, hi_pos, frozen, side, stats)
    if stage == RELAXED_VELOCITY:
        stats[VELOCITY_RELAXED] += 1
    elif stage == RELAXED_PINS:
        stats[PINS_RELAXED] += 1
    return dq, stage


def widened(lo: Vec, hi: Vec, lo_pos: Vec, hi_pos: Vec, moves: NDArray[np.bool_], factor: float) -> tuple[Vec, Vec]:
    """The box ``[lo, hi]`` widened ``factor`` times about its centre on the variables ``moves`` (the rest as they
    are), within ``[lo_pos, hi_pos]``; ``factor = inf``: ``[lo_pos, hi_pos]`` on them."""
    bounded = moves & np.isfinite(lo) & np.isfinite(hi)
    if factor == np.inf:
        return np.where(moves, lo_pos, lo), np.where(moves, hi_pos, hi)
    with np.errstate(invalid="ignore"):  # the unbounded variables' (inf - inf) are not used
        mid, half = 0.5 * (lo + hi), 0.5 * factor * (hi - lo)
        return (np.where(bounded, np.maximum(mid - half, lo_pos), lo),
                np.where(bounded, np.minimum(mid + half, hi_pos), hi))


def _relaxing(h: Vec, g: Vec, c: Vec, d: Vec, eps: Vec, eps_relaxed: Vec, lo: Vec, hi: Vec, lo_pos: Vec,
              hi_pos: Vec, frozen: NDArray[np.bool_], side: Side, stats: NDArray[np.int64]) -> tuple[Vec, int]:
    """The full box's solve; where its hard rows do not hold, the box widened on the variables that move them
    (:data:`WIDEN`, each stage from the last one's solution, which lies in it), the first whose solve holds them
    kept; else the full box's solve with the rows softened to ``eps_relaxed`` (module docstring's relaxation
    order)."""
    dq = exact_box_solve(h, g, c, d, lo, hi, eps, frozen, side, np.clip(np.zeros(len(g)), lo, hi), stats)
    if held(c, d, dq):
        return dq, FULL
    moves = (c != 0.0).any(axis=0)
    wide = dq
    for factor in WIDEN:
        lo_w, hi_w = widened(lo, hi, lo_pos, hi_pos, moves, factor)
        wide = exact_box_solve(h, g, c, d, lo_w, hi_w, eps, frozen, np.zeros(len(g), dtype=np.int8), wide, stats)
        if held(c, d, wide):
            return wide, RELAXED_VELOCITY
    return exact_box_solve(h, g, c, d, lo, hi, eps_relaxed, frozen, side.copy(), dq, stats), RELAXED_PINS
