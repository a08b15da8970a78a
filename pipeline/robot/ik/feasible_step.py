"""A Gauss–Newton solve whose every step keeps its hard rows: a primal active set over the step's QP.

:func:`pipeline.robot.ik.solver.solve` solves each step's box by releasing and fixing bounds around the KKT
solution; where its passes cycle it falls back to a step that can break the hard rows (on G1's fast clips a sole
held in stance then slides by cm in a frame, and the whole robot jumps: base accelerations of thousands of m/s²).
:func:`solve_holding` solves the same problem (the same task objects, weights, hard flags and constraints) with a
step that cannot cycle that way: each step is

    min_dq  ½ dqᵀ H dq − gᵀ dq     (the soft tasks' normal equations; the hard rows with weight ``HARD_WEIGHT``)
    s.t.    lo − q_j ≤ dq_j ≤ hi − q_j           (the intersection of the constraints' boxes, as the solver's)
            z_c + J_c dq ≥ min(z_c, 0)           (every active floor point: none goes lower than it is, if below)

by a primal active-set method (Nocedal & Wright, Algorithm 16.3) started at dq = 0, which is feasible whenever
``q`` is inside the box: every iterate stays feasible, so a bound that blocks the step is met, never overshot, and
the hard rows (weighted ``HARD_WEIGHT``, far above any soft task) are kept as far as the box allows. It is slower
than the solver's step (numpy, a KKT solve per active-set change): riley calls it only for the frames whose hard
rows the regular solve broke (:mod:`plugins.riley.pins`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from pipeline.robot.ik.constraints import FloorPoints
from pipeline.robot.ik.solver import Constraint
from pipeline.robot.ik.tasks import Kinematics, Task

Vec = NDArray[np.float64]
HARD_WEIGHT = 1e8
"""Weight of a hard row in the step's cost (a keypoint's weight is 0.3-20 per m²)."""


def solve_holding(kin: Kinematics, q: Vec, tasks: Sequence[Task], constraints: Sequence[Constraint],
                  iterations: int) -> Vec:
    """``iterations`` Gauss–Newton steps from ``q`` (nq) on ``tasks`` under ``constraints`` (as set now), each by
    :func:`qp_step` (module docstring); the joints clipped into the box after each step and the floating base
    raised by the depth of the lowest floor point still below z = 0, as the solver does."""
    q = np.array(q, dtype=float)
    nv = kin.nv
    boxes = [c for c in constraints if not isinstance(c, FloorPoints)]
    floors = [c for c in constraints if isinstance(c, FloorPoints)]
    lo_q, hi_q = _joint_box(boxes, nv - 6)
    for _ in range(iterations):
        kin.update(q)
        h, g = _normal_equations(kin, q, tasks)
        lo, hi = np.full(nv, -np.inf), np.full(nv, np.inf)
        lo[6:], hi[6:] = np.minimum(lo_q - q[7:], 0.0), np.maximum(hi_q - q[7:], 0.0)  # dq = 0 stays feasible
        rows, z = _floor_rows(kin, [c for c in floors if c.active], nv)
        dq = qp_step(h, g, lo, hi, rows, np.minimum(-z, 0.0))
        q = pin.integrate(kin.model, q, dq)
        q[7:] = np.clip(q[7:], lo_q, hi_q)
    raising = [c for c in floors if c.raise_base]
    if raising:
        pin.framesForwardKinematics(kin.model, kin.data, q)
        lowest = min(c.lowest(kin) for c in raising)
        if lowest < 0.0:
            q[2] -= lowest
    return q


def qp_step(h: Vec, g: Vec, lo: Vec, hi: Vec, rows: Vec, bound: Vec, max_changes: int = 200) -> Vec:
    """(n,) the minimiser of ``½ xᵀ h x − gᵀ x`` subject to ``lo ≤ x ≤ hi`` and ``rows x ≥ bound``, by a primal
    active set from x = 0 (which must be feasible: ``lo ≤ 0 ≤ hi``, ``bound ≤ 0``). ``h`` must be positive
    definite. At most ``max_changes`` working-set changes (the iterate is feasible at every one)."""
    n = len(g)
    finite_lo, finite_hi = np.flatnonzero(np.isfinite(lo)), np.flatnonzero(np.isfinite(hi))
    eye = np.eye(n)
    a = np.concatenate([eye[finite_lo], -eye[finite_hi], np.asarray(rows, dtype=float).reshape(-1, n)])
    b = np.concatenate([lo[finite_lo], -hi[finite_hi], np.asarray(bound, dtype=float).reshape(-1)])
    x = np.zeros(n)
    work = [int(i) for i in np.flatnonzero(np.abs(a @ x - b) <= 0.0)]  # bounds at 0 (tight boxes) start active
    for _ in range(max_changes):
        aw = a[work]
        k = len(work)
        kkt = np.zeros((n + k, n + k))
        kkt[:n, :n], kkt[:n, n:], kkt[n:, :n] = h, -aw.T, aw
        rhs = np.concatenate([g, b[work]])
        try:
            sol = np.linalg.solve(kkt, rhs)
        except np.linalg.LinAlgError:  # a dependent working set (a variable at both bounds)
            sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        target, lam = sol[:n], sol[n:]
        p = target - x
        if np.abs(p).max(initial=0.0) <= 1e-12 * (1.0 + np.abs(x).max(initial=0.0)):
            if not k or lam.min() >= -1e-12:
                return x
            work.pop(int(np.argmin(lam)))
            continue
        ap = a @ p
        slack = a @ x - b
        alpha, block = 1.0, -1
        outside = np.ones(len(b), dtype=bool)
        outside[work] = False
        cand = np.flatnonzero(outside & (ap < -1e-15))
        if cand.size:
            steps = np.maximum(slack[cand], 0.0) / -ap[cand]
            j = int(np.argmin(steps))
            if steps[j] < 1.0:
                alpha, block = float(steps[j]), int(cand[j])
        x = x + alpha * p
        if block >= 0:
            work.append(block)
    return x


def _normal_equations(kin: Kinematics, q: Vec, tasks: Sequence[Task]) -> tuple[Vec, Vec]:
    """(nv, nv) ``H`` and (nv,) ``g`` of the step's cost at ``q``: Σ Jᵀ W J and Σ Jᵀ W r over the stacked tasks
    (hard rows weighted :data:`HARD_WEIGHT`), plus the diagonal tasks' weights and pulls."""
    nv = kin.nv
    h, g = np.zeros((nv, nv)), np.zeros(nv)
    for task in tasks:
        err = np.empty(task.dim)
        if task.diagonal:
            task.compute(kin, q, np.empty((0, nv)), err)
            h[np.diag_indices(nv)] += task.weight
            g += task.weight * err
            continue
        jac = np.empty((task.dim, nv))
        task.compute(kin, q, jac, err)
        w = np.full(task.dim, HARD_WEIGHT) if task.hard else task.weight
        h += jac.T @ (w[:, None] * jac)
        g += jac.T @ (w * err)
    return h, g


def _joint_box(boxes: Sequence[Constraint], n: int) -> tuple[Vec, Vec]:
    """(n,) the intersection of every box, in order; a box that misses the ones before pins to their nearest
    edge (as :meth:`pipeline.robot.ik.solver.IKProblem` intersects them)."""
    lo_q, hi_q = np.full(n, -np.inf), np.full(n, np.inf)
    for c in boxes:
        lo_c, hi_c = c.box()  # type: ignore[union-attr]
        lo_n, hi_n = np.maximum(lo_q, lo_c), np.minimum(hi_q, hi_c)
        empty = lo_n > hi_n
        if empty.any():
            edge = np.where(lo_c > hi_q, hi_q, lo_q)
            lo_n[empty] = hi_n[empty] = edge[empty]
        lo_q, hi_q = lo_n, hi_n
    return lo_q, hi_q


def _floor_rows(kin: Kinematics, floors: Sequence[FloorPoints], nv: int) -> tuple[Vec, Vec]:
    if not floors:
        return np.zeros((0, nv)), np.zeros(0)
    parts = [c.rows(kin) for c in floors]
    return np.concatenate([r for r, _ in parts]), np.concatenate([z for _, z in parts])
