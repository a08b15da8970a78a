"""The selection for a task that moves some variables and holds the others (the punch, issue #22 part 3).

**The space the controller uses.** A task may keep joints outside the feature space (the punch's arm:
:attr:`pipeline.control.tasks.TaskDefinition.outside`). Its controller then uses W with those rows removed, so
the selector does too: :func:`restrict_basis` zeroes them and orthonormalises the columns in their order (nested:
the first k columns span what the first k masked features span; a masked feature adding no new direction is
dropped), and :func:`space_recon` gives the reconstruction error on the space's joints only.

**What the space must exclude.** With its held variables held (the punch: the left sole, the right sole fixed), a
task leaves ``F = n_space − rank(H)`` free joint directions (H the held rows' Jacobian on the space's joints; 11 of
HOAP-2's 17 non-arm joints), of which as many as it moves (the CoM: 3) do the task and the rest is redundancy. A
space restricts the redundancy only if ``W_M ∩ null(H)`` has fewer than F dimensions; the demonstration's
coordination is what is left to resolve it. The moved variables' held reach (:func:`~plugins.select_manipulability.
_completion.held_reach`) only grows with M and reaches joint space's only when W_M spans every free direction,
so a rule that reads M from it ("where the reach stops growing", "a fraction of joint space's") ends at the full
space: on the karate clip every rule did (M = 17 of 17 body joints), and ``use_space`` restricted nothing.

**The ``held`` rule.** So the demonstration sets M and the task only needs to be feasible in the space:
M = max(M_recon, M_held), M_recon the smallest M with reconstruction error <= ``recon_tolerance`` on the space's
joints, M_held the smallest M at which every moved variable is reachable alone with the others held on every
sampled frame and its mean held reach is more than ``growth_tolerance`` of joint space's (the plateau rule's
"more than its even share" of a feature, here of the reach). No completion follows: completing would add the
free directions the space is meant to exclude.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from plugins.select_manipulability._completion import held_reach

Vec = NDArray[np.float64]
Mask = NDArray[np.bool_]

DEPENDENT = 1e-8
"""A masked feature whose part outside the earlier ones is shorter than this (relative) adds no direction."""


def restrict_basis(w: Vec, inside: Mask) -> tuple[Vec, list[int]]:
    """(n, K) orthonormal columns with zero rows outside ``inside``, nested in the basis's order, and the K indices
    of the features of ``w`` (n, M) that added a direction (module docstring)."""
    masked = np.where(inside[:, None], w, 0.0)
    cols: list[Vec] = []
    kept = []
    for k in range(masked.shape[1]):
        v = masked[:, k].copy()
        for _ in range(2):  # Gram-Schmidt, twice for rounding
            for c in cols:
                v -= (c @ v) * c
        if np.linalg.norm(v) > DEPENDENT * max(float(np.linalg.norm(masked[:, k])), 1e-300):
            cols.append(v / np.linalg.norm(v))
            kept.append(k)
    return (np.array(cols).T if cols else np.zeros((len(w), 0))), kept


def space_recon(frames: Vec, offset: Vec, w: Vec, inside: Mask) -> Vec:
    """(K,) RMS error over the frames (T, n) and the space's joints of the reconstruction from the first 1..K
    columns of ``w`` (orthonormal, zero outside ``inside``): the orthogonal projection of ``frames − offset``."""
    d = (frames - offset)[:, inside]
    wi = w[inside]
    return np.array([np.sqrt(np.mean((d - d @ wi[:, :m] @ wi[:, :m].T) ** 2)) for m in range(1, w.shape[1] + 1)])


def held_curves(jacobians: Sequence[Vec], w: Vec, inside: Mask, dims: Sequence[int], held: Mask,
                ) -> tuple[Vec, Vec, NDArray[np.int64], int]:
    """For M in ``dims``: the (C, d) mean over the frames' Jacobians (d, n) of each variable's held reach in W_M as a
    fraction of the space's joints' (the joint-space columns of ``inside``), its (C, d) minimum over the frames,
    (C,) the fewest free directions ``dim(W_M ∩ null(H))`` over the frames, and the space joints' free directions
    (fewest over the frames; H = the ``held`` rows)."""
    joints = np.eye(len(w))[:, inside]
    full = np.array([held_reach(j, joints) for j in jacobians])
    reach = np.array([[held_reach(j, w[:, :m]) for m in dims] for j in jacobians])  # (F, C, d)
    mean = reach.mean(axis=0) / np.maximum(full.mean(axis=0), 1e-300)
    per = reach / np.maximum(full, 1e-300)[:, None]
    rank = [[np.linalg.matrix_rank(j[held] @ w[:, :m]) if held.any() else 0 for m in dims] for j in jacobians]
    free = np.array(dims) - np.array(rank).max(axis=0)
    whole = int(inside.sum()) - max(int(np.linalg.matrix_rank(j[held] @ joints)) if held.any() else 0
                                    for j in jacobians)
    return mean, per.min(axis=0), free.astype(np.int64), whole


def held_rule(dims: NDArray[np.int64], mean: Vec, low: Vec, recon: Vec, free: NDArray[np.int64], whole: int,
              labels: tuple[str, ...], moved: NDArray[np.bool_], growth_tolerance: float, recon_tolerance: float,
              ) -> tuple[int, str]:
    """The ``held`` rule's M and its text (module docstring): the numbers behind M_recon and M_held, and how many of
    the task's free directions the chosen space keeps."""
    names = [lab for lab, c in zip(labels, moved, strict=True) if c]
    ok_held = np.all((mean[:, moved] > growth_tolerance) & (low[:, moved] > 0), axis=1)
    ok_recon = recon <= recon_tolerance
    m_held = int(dims[int(np.argmax(ok_held))]) if ok_held.any() else None
    m_recon = int(dims[int(np.argmax(ok_recon))]) if ok_recon.any() else None
    m = max(m_held or int(dims[-1]), m_recon or int(dims[-1]))
    k = m - int(dims[0])
    reach = ", ".join(f"{lab} {r:.3f}" for lab, r in zip(names, mean[k, moved], strict=True))
    text = (f"held rule (issue #22 part 3): M = max(M_recon, M_held) over {int(dims[0])}..{int(dims[-1])}; "
            f"M_recon = {m_recon if m_recon is not None else 'none (M_max)'} (smallest M with reconstruction error "
            f"<= {recon_tolerance:g} rad on the space's joints); M_held = "
            f"{m_held if m_held is not None else 'none (M_max)'} (smallest M moving each of {names} alone, the other "
            f"task variables held, on every sampled frame, at more than {growth_tolerance:g} of joint space's mean "
            f"held reach): chosen M = {m} (reconstruction error {recon[k]:.4g} rad; held reach over joint space's: "
            f"{reach}); the space keeps {int(free[k])} of the task's {whole} free directions (joint motions that hold "
            f"the held variables), the demonstration's coordination excludes {whole - int(free[k])}; no completion "
            "(it would add the excluded directions back)")
    return m, text
