"""Frame-by-frame inverse kinematics: weighted keypoint and orientation tasks, hard joint bounds.

Each frame solves, by a few Gauss–Newton steps warm-started at the previous frame,

    min_q  Σ_k w_k ‖p_k(q) − t_k‖² + Σ_o w_o ‖log(R_o(q)ᵀ R̄_o)‖² + λ_s ‖q ⊖ q_prev‖² + λ_p ‖q ⊖ q_nom‖²
    s.t.   lower ≤ q_joints ≤ upper,   |q_joints − q_prev,joints| ≤ v_max · dt,   z(c) ≥ 0 for every floor corner c

Floor corners (e.g. the sole corners) are hard too (z ≥ 0): a corner the step would take below the floor is
held on it by an equality row and the step solved again (an active set on the predicted heights); where the
joint bounds leave one below it anyway, the floating base is raised by the difference (a base translation,
free of joint bounds), so no corner ends a frame below z = 0.

Bounds are hard: each Gauss–Newton step is solved on the free variables, variables whose step would
leave the box are clamped to it and fixed, and the step is solved again (a small active-set loop).
Kinematics (frame placements and Jacobians) come from Pinocchio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray
from scipy.linalg.lapack import dgesv as _gesv

from pipeline.robot.model import Robot

Vec = NDArray[np.float64]
LWA = pin.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class IKSettings:
    iterations: int = 2
    """Gauss–Newton steps per frame (after the first frame, which gets ``first_iterations``)."""
    first_iterations: int = 40
    smoothness: float = 1e-3
    """λ_s: weight of the change from the previous frame's solution."""
    posture: float = 1e-5
    """λ_p: weight of the distance to the nominal posture (keeps the null space tame)."""
    damping: float = 1e-6
    """Levenberg–Marquardt damping added to the normal equations."""
    velocity_limit: float = 5.0
    """[rad/s] joint velocity bound."""


class FrameIK:
    """IK over a fixed set of point frames and orientation frames of one robot."""

    def __init__(self, robot: Robot, point_frames: Sequence[str], orientation_frames: Sequence[str],
                 settings: IKSettings | None = None) -> None:
        self.robot = robot
        self.settings = settings or IKSettings()
        self.point_ids = [robot.frame_id(f) for f in point_frames]
        self.orient_ids = [robot.frame_id(f) for f in orientation_frames]
        self.model = robot.model
        self.data = robot.model.createData()
        self.nv = robot.nv
        self._rows = 3 * (len(self.point_ids) + len(self.orient_ids))
        self._posture = np.full(self.nv, self.settings.posture)
        # softening of hard rows when they conflict: heights (z of points) give way last
        self._eps = np.full(self._rows, 1e-8)
        self._eps[2:3 * len(self.point_ids):3] = 1e-12
        self._corners: list[tuple[int, Vec]] = []

    def set_floor_corners(self, corners: Sequence[tuple[int, Vec]]) -> None:
        """Hard floor points: ``(k, offsets)`` pairs, ``offsets`` (C, 3) [m] in the frame of point frame ``k``
        (e.g. the four sole corners). Every solve keeps each of them at z ≥ 0 (see the module docstring)."""
        self._corners = [(int(k), np.asarray(o, float).reshape(-1, 3)) for k, o in corners]

    def set_posture_weights(self, weights: dict[str, float]) -> None:
        """Per-joint weights of the nominal-posture term (joint name -> λ_p)."""
        for name, w in weights.items():
            self._posture[6 + self.robot.joint_names.index(name)] = w

    def placements(self, q: Vec) -> tuple[Vec, Vec]:
        """World positions (P, 3) of the point frames and rotations (O, 3, 3) of the orientation frames."""
        pin.framesForwardKinematics(self.model, self.data, q)
        pos = np.array([self.data.oMf[i].translation for i in self.point_ids]).reshape(-1, 3)
        rot = np.array([self.data.oMf[i].rotation for i in self.orient_ids]).reshape(-1, 3, 3)
        return pos, rot

    def solve(self, q: Vec, targets: Vec, weights: Vec, rot_targets: Vec, rot_weights: Vec,
              q_prev: Vec, q_nominal: Vec, dt: float, iterations: int | None = None,
              hard_points: Vec | None = None, hard_rots: Vec | None = None, floor_points: Vec | None = None
              ) -> Vec:
        """One frame: start at ``q``; ``targets`` (P, 3), ``weights`` (P,), ``rot_targets`` (O, 3, 3).

        ``hard_points`` (P,) / ``hard_rots`` (O,) bool mark tasks held as equality constraints
        (e.g. a sole in stance) instead of weighted terms. ``floor_points`` (P,) bool mark points that
        must not go below z = 0: once one is below, its height becomes an equality constraint at z = 0.
        """
        s = self.settings
        n_iter = s.iterations if iterations is None else iterations
        lower, upper = self.robot.lower, self.robot.upper
        step_bound = s.velocity_limit * dt
        lo_box = np.maximum(lower, q_prev[7:] - step_bound)
        hi_box = np.minimum(upper, q_prev[7:] + step_bound)
        hard = np.zeros(self._rows, dtype=bool)
        n_p = 3 * len(self.point_ids)
        if hard_points is not None:
            hard[:n_p] = np.repeat(np.asarray(hard_points, bool), 3)
        if hard_rots is not None:
            hard[n_p:] = np.repeat(np.asarray(hard_rots, bool), 3)
        sw = np.sqrt(np.concatenate((np.repeat(np.asarray(weights, float), 3),
                                     np.repeat(np.asarray(rot_weights, float), 3))))
        sw[hard] = 1.0
        base_hard = hard.copy()
        floor_rows = (np.flatnonzero(np.asarray(floor_points, bool)) * 3 + 2 if floor_points is not None
                      else np.zeros(0, dtype=int))
        a = np.empty((self._rows, self.nv))
        b = np.empty(self._rows)
        for _ in range(n_iter):
            pin.computeJointJacobians(self.model, self.data, q)
            pin.updateFramePlacements(self.model, self.data)
            for k, fid in enumerate(self.point_ids):
                a[3 * k:3 * k + 3] = pin.getFrameJacobian(self.model, self.data, fid, LWA)[:3]
                b[3 * k:3 * k + 3] = targets[k] - self.data.oMf[fid].translation
            for k, fid in enumerate(self.orient_ids):
                rot = self.data.oMf[fid].rotation
                r0 = n_p + 3 * k
                a[r0:r0 + 3] = pin.getFrameJacobian(self.model, self.data, fid, LWA)[3:]
                b[r0:r0 + 3] = rot @ pin.log3(rot.T @ rot_targets[k])
            hard = base_hard
            eps = self._eps
            if floor_rows.size:
                z_now = targets[floor_rows // 3, 2] - b[floor_rows]
                below_mask = (z_now < 0.0) | (targets[floor_rows // 3, 2] < 0.0)
                if below_mask.any():
                    below = floor_rows[below_mask]
                    hard = base_hard.copy()
                    hard[below] = True
                    b[below] = -z_now[below_mask]
                    eps = self._eps.copy()
                    eps[below] = 1e-14  # the ground gives way to nothing
            c_rows, c_z = self._corner_rows(a, base_hard) if self._corners else (np.zeros((0, self.nv)), np.zeros(0))
            weights_now = np.where(hard, 1.0, sw)
            aw = a * weights_now[:, None]
            bw = b * weights_now
            soft_w = (~hard).astype(float)
            aws = aw * soft_w[:, None]
            h = aws.T @ aws
            g = aws.T @ (bw * soft_w)
            h.flat[:: self.nv + 1] += s.smoothness + self._posture + s.damping
            g -= s.smoothness * pin.difference(self.model, q_prev, q)
            g -= self._posture * pin.difference(self.model, q_nominal, q)
            con, rhs, e = aw[hard], bw[hard], eps[hard]
            lo_dq, hi_dq = lo_box - q[7:], hi_box - q[7:]
            dq = _box_solve(h, g, con, rhs, lo_dq, hi_dq, eps=e)
            active = np.zeros(len(c_z), dtype=bool)
            for _ in range(3):  # floor corners: inequalities z + J dq >= 0, an active set on the predicted heights
                low = (c_z + c_rows @ dq < -1e-9) & ~active
                if not low.any():
                    break
                active |= low
                dq = _box_solve(h, g, np.vstack((con, c_rows[active])), np.concatenate((rhs, -c_z[active])),
                                lo_dq, hi_dq, eps=np.concatenate((e, np.full(int(active.sum()), 1e-10))))
            q = pin.integrate(self.model, q, dq)
            q[7:] = np.clip(q[7:], lo_box, hi_box)
        if self._corners:  # where the joint bounds kept a corner below the floor, the whole robot rises
            lowest = self.lowest_corner(q)
            if lowest < 0.0:
                q = np.array(q)
                q[2] -= lowest
        return np.asarray(q)

    def lowest_corner(self, q: Vec) -> float:
        """[m] height of the lowest floor corner at ``q`` (inf without corners)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        heights = [self.data.oMf[self.point_ids[k]].translation[2] + (o @ self.data.oMf[self.point_ids[k]].rotation.T)
                   [:, 2].min() for k, o in self._corners]
        return float(min(heights, default=float("inf")))

    def _corner_rows(self, a: Vec, hard: Vec) -> tuple[Vec, Vec]:
        """Height rows of every floor corner: (C, nv) Jacobian z-rows and (C,) heights [m]. Corners of points
        whose height is a hard row (a sole locked flat on the ground) are left out. Placements must be current."""
        rows, heights = [], []
        for k, offsets in self._corners:
            if hard[3 * k + 2]:
                continue
            m = self.data.oMf[self.point_ids[k]]
            r = offsets @ m.rotation.T  # (C, 3) corner offsets in world axes
            jw = pin.getFrameJacobian(self.model, self.data, self.point_ids[k], LWA)[3:]
            rows.append(a[3 * k + 2][None] + r[:, 1:2] * jw[0][None] - r[:, 0:1] * jw[1][None])
            heights.append(m.translation[2] + r[:, 2])
        if not rows:
            return np.zeros((0, self.nv)), np.zeros(0)
        return np.concatenate(rows), np.concatenate(heights)


def _solve(a: Vec, b: Vec) -> Vec:
    """LAPACK gesv without numpy's per-call overhead (small dense systems, called per frame)."""
    _, _, x, info = _gesv(a, b)
    if info != 0:
        return np.asarray(np.linalg.lstsq(a, b, rcond=None)[0])
    return np.asarray(x)


def _box_solve(h: Vec, g: Vec, c: Vec, d: Vec, lo: Vec, hi: Vec, eps: Vec, passes: int = 12) -> Vec:
    """min ½dqᵀh dq − gᵀdq  s.t.  c dq = d (softened by ``eps``),  lo ≤ dq[6:] ≤ hi  (active set).

    Variables that leave the box are fixed at the bound by replacing their KKT row and column with the
    identity (the system keeps its size, so no re-indexing per pass).
    """
    n, m = len(g), len(d)
    kkt = np.empty((n + m, n + m))
    kkt[:n, :n] = h
    kkt[:n, n:] = c.T
    kkt[n:, :n] = c
    kkt[n:, n:] = -np.diag(eps)
    rhs = np.concatenate((g, d))
    fixed = np.zeros(n + m, dtype=bool)
    value = np.zeros(n + m)
    dq = np.zeros(n)
    for _ in range(passes):
        if fixed.any():
            k = kkt.copy()
            r = rhs - kkt[:, fixed] @ value[fixed]
            k[fixed, :] = 0.0
            k[:, fixed] = 0.0
            k[fixed, fixed] = 1.0
            r[fixed] = value[fixed]
            sol = _solve(k, r)
        else:
            sol = _solve(kkt, rhs)
        dq = sol[:n]
        joints = dq[6:]
        below, above = joints < lo - 1e-12, joints > hi + 1e-12
        if not (below.any() or above.any()):
            return dq
        idx = np.flatnonzero(below | above) + 6
        value[idx] = np.where(below, lo, hi)[idx - 6]
        fixed[idx] = True
    dq = np.array(dq)
    dq[6:] = np.clip(dq[6:], lo, hi)
    return dq
