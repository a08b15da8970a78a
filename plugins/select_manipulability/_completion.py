"""Completing a feature space with the joint motions its task needs and the basis lacks (issues #22 part 4, #25).

The rules choose M from the reach of each task variable with the others free (Fig. 5.5's quantity). A task is
executed with most of its variables held: the squat moves the CoM while it holds both soles still and level
(:attr:`pipeline.control.tasks.TaskDefinition.executed`). So the completion measures, per task variable i, its
**held reach**: the largest speed in variable i alone, every other task variable held, with ``‖ẏ‖ ≤ 1``:
``r_i(V) = 1 / ‖(J V)⁺ e_i‖`` when ``e_i`` lies in the range of J V, else 0 (the ellipsoid's radius along e_i,
eq. 5.11, where Fig. 5.5 reads its extent). Joint space (V = I) gives the robot's own reach r_i(I).

A space W_M that reaches a held variable (a sole's roll, the soles' relative placement) only through large
motion of unrelated joints has a held reach far below joint space's there, however full its Fig. 5.5 curves:
its J W is ill-conditioned and a task-space controller in it asks for huge joint rates.

The task's needed directions: on every sampled frame and for every variable i, ``r_i(I) J⁺ e_i`` is the
minimum-norm joint motion moving variable i alone at unit joint speed; its part outside span(W_M), over all
frames and variables, has principal directions ``c_1, c_2, ...`` (orthonormal, orthogonal to W_M, most needed
first). Adding them in that order, the held reach (mean over the frames, as a fraction of joint space's mean)
grows to 1 once W_M and the c's span joint space. The space is completed with the first k of them, k the last
that adds more than ``tolerance`` of its joint-space value to some variable's held reach (the plateau rule's
reading, applied to the completion; 0 when none does).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Vec = NDArray[np.float64]

REACHABLE_TOLERANCE = 1e-6
"""``e_i`` counts as in the range of J V when ``‖J V (J V)⁺ e_i − e_i‖`` is below this."""


@dataclass(frozen=True)
class Completion:
    """The directions added to W_M and the evidence for their number."""

    directions: Vec
    """(n, k) the added directions, orthonormal and orthogonal to W_M, most needed first."""
    candidates: Vec
    """(n, K) every needed direction in order (K = n − rank W_M); ``directions`` is its first k columns."""
    weights: Vec
    """(K,) singular values of the needed motion outside W_M along each candidate."""
    held_reach: Vec
    """(K + 1, m) mean held reach over the frames with W_M plus the first 0..K candidates, over joint space's."""

    @property
    def count(self) -> int:
        return int(self.directions.shape[1])


def held_reach(jacobian: Vec, basis: Vec) -> Vec:
    """(m,) r_i: the speed reachable in task variable i alone, the others held, with ‖ẏ‖ ≤ 1 in ``basis``."""
    jf = jacobian @ basis
    pinv = np.linalg.pinv(jf)
    reached = np.linalg.norm(jf @ pinv - np.eye(jf.shape[0]), axis=0) < REACHABLE_TOLERANCE
    norms = np.linalg.norm(pinv, axis=0)
    return np.where(reached & (norms > 0), 1.0 / np.maximum(norms, 1e-300), 0.0)


def needed_directions(jacobians: Sequence[Vec], basis: Vec) -> tuple[Vec, Vec]:
    """(n, K) orthonormal directions outside span(basis) in the order the task needs them, and (K,) their weights:
    the principal directions of the frames' unit minimum-norm single-variable motions outside the basis."""
    n = basis.shape[0]
    u, s, _ = np.linalg.svd(basis, full_matrices=True)
    rank = int((s > 1e-9 * max(float(s.max(initial=0.0)), 1.0)).sum())
    outside = u[:, rank:]  # orthonormal complement of span(basis)
    if outside.shape[1] == 0:
        return np.zeros((n, 0)), np.zeros(0)
    motions = []
    for jac in jacobians:
        pinv = np.linalg.pinv(jac)
        motions.append(pinv * held_reach(jac, np.eye(n)))  # column i: moves variable i alone, unit joint speed
    left, weights, _ = np.linalg.svd(outside.T @ np.hstack(motions), full_matrices=True)
    weights = np.concatenate([weights, np.zeros(outside.shape[1] - len(weights))])[:outside.shape[1]]
    return outside @ left, weights


def complete(jacobians: Sequence[Vec], basis: Vec, tolerance: float) -> Completion:
    """The completion of ``basis`` (n, M) for the task Jacobians (m, n) of the sampled frames (module docstring)."""
    n = basis.shape[0]
    candidates, weights = needed_directions(jacobians, basis)
    full = np.mean([held_reach(jac, np.eye(n)) for jac in jacobians], axis=0)
    curve = np.array([np.mean([held_reach(jac, np.hstack([basis, candidates[:, :k]])) for jac in jacobians], axis=0)
                      for k in range(candidates.shape[1] + 1)])
    curve = curve / np.maximum(full, 1e-300)
    growing = np.flatnonzero((np.diff(curve, axis=0) > tolerance).any(axis=1))
    k = int(growing[-1]) + 1 if growing.size else 0
    return Completion(directions=candidates[:, :k], candidates=candidates, weights=weights, held_reach=curve)


def completion_text(completion: Completion, labels: Sequence[str], joint_names: Sequence[str], m: int,
                    tolerance: float, top: int = 4) -> str:
    """The rule text's completion clause: how many directions were added, why, and what each one moves."""
    curve, k = completion.held_reach, completion.count
    worst = int(np.argmin(curve[0]))
    text = (f"; completion (the task executed with its other variables held: reach of each variable alone over "
            f"joint space's, mean over the sampled frames): W_M reaches at worst {curve[0, worst]:.3f} in "
            f"{labels[worst]}")
    if curve.shape[0] == 1:
        return text + f"; W_M spans joint space, nothing to add: M = {m}"
    if k == 0:
        return text + (f"; no needed direction adds more than {tolerance:g} to any variable: nothing added, M = {m}")
    after = int(np.argmin(curve[k]))
    moves = []
    for c in completion.directions.T:
        order = np.argsort(-np.abs(c))[:top]
        moves.append("(" + ", ".join(f"{c[i]:+.2f} {joint_names[i]}" for i in order) + ")")
    later = np.diff(curve, axis=0)[k:]
    text += (f"; added the first {k} of the directions the task needs outside W_M (each adds more than "
             f"{tolerance:g} to some variable; later ones add at most {later.max(initial=0.0):.3f}): "
             f"{'; '.join(moves)}; worst reach then {curve[k, after]:.3f} in {labels[after]}: M = {m} + {k} = {m + k}")
    return text
