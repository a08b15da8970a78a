"""Limb targets that keep the human's reach from where the robot's limb root actually is.

Riley's keypoint targets are absolute: the scaled human's elbow and hand wherever the human put them. Where the
robot's trunk cannot follow the human's (HOAP-2's single waist joint cannot twist: on the karate clip its shoulders
are 2.5 cm off), a hand target is nearer to (or farther from) the robot's shoulder than the human's hand is from
the human's, and the IK folds (or stretches) the arm to reach it: the karate clip's left elbow sat at its 115°
limit in 24 % of its frames where the human's elbow angle was 108° (:mod:`.limits`: 72 % of those frames with
the human inside the range).

:class:`LimbReach` moves each limb keypoint's target (the elbow and the hand of an arm) along the line from the robot's
limb root (:func:`plugins.riley.reach.limb_root`, the shoulder, at the previous frame's solution) to the target, to the
human's (scaled) distance from the human's limb root (``share`` of the way, riley's ``limb_reach``): the direction from
the root is kept, the distance, and so the human's elbow angle, restored. The legs are left as they are (their roots,
the hips, hang from the pelvis, the tree's root, and their ends from the soles the stance holds): only the limbs whose
root hangs from a keypoint below the tree's root are corrected.

On the karate clip's first 1500 frames (HOAP-2, time scale 1) the left elbow's frames at its limit went from 24 %
(17.5 % of the frames with the human inside the range) to 9.8 % (2.2 %) with ``share`` 0.5, riley's default, the
keypoint RMS from 2.15 to 2.19 cm, the RMS over the reachable frames unchanged (1.84 cm); with 1: 8.1 % (0.3 %),
2.33 cm, and a pose the ankle's torque cannot hold (the arms' targets no longer pull the trunk towards the human's
shoulders). The absolute keypoint error is what the IK minimised: every artefact this removes costs some of it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from plugins.riley.lazy_kernel import LazyKernel
from plugins.riley.reach import Chain
from plugins.riley.scaling import TREE


class LimbReach:
    """The limb-reach correction of the keypoints ``keypoints`` (with ``chains``, :func:`plugins.riley.reach.chains`)
    over targets ``targets`` (T, P, 3) [m], ``share`` of the way."""

    def __init__(self, keypoints: Sequence[str], chains: dict[str, Chain], targets: np.ndarray,
                 share: float = 1.0) -> None:
        self.share = share
        """How far [1] each target moves towards the human's distance (1: all the way, 0: not at all)."""
        index = {k: i for i, k in enumerate(keypoints)}
        tree_root = TREE[0][0]
        pairs = [(index[k], index[c.root]) for k, c in chains.items()
                 if k in index and c.root in index and c.segments and c.upstream not in (None, tree_root)]
        self.ends = np.array([p[0] for p in pairs], dtype=np.intp)
        """Indices (into ``keypoints``) of the corrected keypoints."""
        self.roots = np.array([p[1] for p in pairs], dtype=np.intp)
        """Their limb roots."""
        self.reach = (np.linalg.norm(targets[:, self.ends] - targets[:, self.roots], axis=-1) if pairs
                      else np.zeros((len(targets), 0)))
        """(T, E) [m] the human's distance of each corrected keypoint from its limb root."""

    def adjust(self, t: int, points: np.ndarray, reached: np.ndarray | None) -> np.ndarray:
        """Frame ``t``'s point targets ``points`` (P', 3; the keypoints first) with each corrected keypoint at the
        human's distance from the robot's limb root in ``reached`` (P, 3), the robot's keypoints (the previous
        frame's); ``points`` itself where ``reached`` is None or nothing is corrected."""
        if reached is None or not len(self.ends):
            return points
        out = np.array(points)
        _KERNEL(out, reached, self.ends, self.roots, self.reach[t], self.share)
        return out


def _adjust(out: np.ndarray, reached: np.ndarray, ends: np.ndarray, roots: np.ndarray, reach: np.ndarray,
            share: float) -> None:
    """:meth:`LimbReach.adjust` in place on ``out`` (a copy of the targets), in NumPy's order of operations (the
    norm as ``sqrt((x*x + y*y) + z*z)``, as ``np.linalg.norm`` sums three squares): the same numbers, without a
    dozen small arrays per frame."""
    for e in range(len(ends)):
        k, r = ends[e], roots[e]
        ox, oy, oz = out[k, 0] - reached[r, 0], out[k, 1] - reached[r, 1], out[k, 2] - reached[r, 2]
        dist = np.sqrt(ox * ox + oy * oy + oz * oz)
        scale = 1.0 + share * (reach[e] / dist - 1.0) if dist > 1e-6 else 1.0
        out[k, 0] = reached[r, 0] + ox * scale
        out[k, 1] = reached[r, 1] + oy * scale
        out[k, 2] = reached[r, 2] + oz * scale


_KERNEL = LazyKernel(_adjust)
""":func:`_adjust` compiled on its first call (:mod:`plugins.riley.lazy_kernel`)."""
