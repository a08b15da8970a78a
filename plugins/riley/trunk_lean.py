"""Where a supporting leg is at a position limit, the human's trunk lean goes partly to the robot's trunk joints.

riley's trunk orientation task pulls the robot's pelvis towards the human's trunk frame (left from the hips, up
from the pelvis to the chest; weight ``pelvis_orientation_weight``): the pelvis carries the whole lean. Where the
lean is deep and a leg stands with a joint at its position limit, that pull fights the keypoints: on HOAP-2's jump
twist landing (frames 620-670 at time scale 12.9) the human squats leaning forward, the robot's stance hip pitch sits
at its flexion limit and its waist pitch at 0.4-1.2 rad, and the pelvis stays 3-5 cm above and ahead of its target.
Re-solving those frames to convergence (a free base, joints within their limits, the held soles kept) leaves the
pelvis 0.9-3.9 cm off with the weighted keypoints alone and 3.4-5.5 cm off with riley's orientation and posture
terms added: the retarget sits at its own cost's optimum there, and that optimum is the orientation task's
(docs/results/reach_jumptwist_cause_da8429a.md). The pelvis's up axis is not the human's pelvis-to-chest line where
the robot's waist bends: the robot's *chest* frame is.

:class:`TrunkLean` moves ``share`` of the task's weight from the pelvis frame to the chest frame (its target the
human's trunk frame at the chest's stand-pose offset from the pelvis, :func:`chest_targets`) in a frame that starts
(the previous frame's solution, the warm start) with a joint of a grounded leg at a position limit; elsewhere the
pelvis keeps the whole weight, as before.

riley's ``trunk_lean_share`` ("auto": robot.toml ``[retarget] trunk_lean_share``, else 0). First measured opt-in: on
HOAP-2, 0.5 takes the jump twist's reachable RMS at the time scale found from 1.56 to 1.32 cm (breakdance 2.27 ->
2.20, squat 0.80 -> 0.74, karate 1.415 -> 1.426, the rest the same), but the scale found from 12.9 to 17.1
(breakdance 30.2 -> 33.8): the search's first try, at time scale 1, needs more torque. At the old scales it passes
(jump twist 1.33 cm at 12.9). With the search's bisection (52d5704, ``bisect_time_scale = 2``) against the default
under it: jump twist 1.57 cm at 8.2 -> 1.32 cm at 9.1, karate 8.0 -> 7.4, unseen variants 52/60 -> 59/60 targets met
(the 2x squat's limits missed at 1.2 as with share 0), but the breakdance 30.2 -> 33.0 and G1's jump twist 34.9 ->
47.6 (its output needs 47.52 at every scale from 30.8 up) (docs/results/time_scale_search_52d5704.md; 0.25:
breakdance 48.2, G1 56.6). So HOAP-2's robot.toml sets 0.5 (more targets met, only the breakdance and the jump twist
found 9-11 % slower) and G1's leaves it at 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from plugins.riley.lazy_kernel import LazyKernel
from plugins.riley.reach import LIMIT_TOL

if TYPE_CHECKING:
    from pipeline.robot.model import Robot


def chest_targets(robot: Robot, pelvis_frame: str, chest_frame: str, q_stand: np.ndarray,
                  pelvis_rot: np.ndarray) -> np.ndarray:
    """(T, 3, 3) the chest frame's target rotations: ``pelvis_rot`` (T, 3, 3, the human's trunk frame, the pelvis
    frame's targets) times the chest frame's rotation in the pelvis frame at ``q_stand``, so that at the stand pose
    the two targets agree."""
    offset = robot.frame_placement(pelvis_frame, q_stand)[1].T @ robot.frame_placement(chest_frame, q_stand)[1]
    return np.asarray(pelvis_rot @ offset)


class TrunkLean:
    """Per-frame weights of the pelvis and chest orientation tasks (rows ``pelvis`` and ``pelvis + 1`` of a frame's
    rotation weights)."""

    def __init__(self, robot: Robot, legs: Sequence[Sequence[int]], grounded: np.ndarray, share: float,
                 pelvis: int) -> None:
        """``legs``: the joint indices (into the joint vector) of the left and the right leg; ``grounded`` (T, 2):
        the soles on the ground (in stance or at the floor); ``share`` in (0, 1]: the share of the pelvis's weight
        the chest takes where a grounded leg is at a limit; ``pelvis``: the pelvis task's row."""
        self.legs = [np.asarray(list(leg), dtype=np.intp) for leg in legs]
        self.grounded = np.asarray(grounded, bool)
        self.share = float(share)
        self.pelvis = pelvis
        self.frames = 0
        """How many frames the weight moved in."""
        lower, upper = np.asarray(robot.lower, dtype=float), np.asarray(robot.upper, dtype=float)
        # per pattern of grounded legs (bit 0 left, bit 1 right): the q indices of their joints and the bounds at
        # which a joint counts as at its limit, so a frame costs one compiled pass over them (_at_limit)
        self._pattern = self.grounded[:, 0].astype(np.intp) + 2 * self.grounded[:, 1].astype(np.intp)
        self._sets: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for key in (1, 2, 3):
            idx = np.concatenate([leg for side, leg in enumerate(self.legs) if key >> side & 1])
            self._sets[key] = (idx + 7, lower[idx] + LIMIT_TOL, upper[idx] - LIMIT_TOL)

    def weights(self, t: int, q: np.ndarray, rotation_weights: np.ndarray) -> np.ndarray:
        """Frame ``t``'s rotation weights: ``rotation_weights`` (the pelvis row holding the whole weight, the chest
        row 0) as given, or, where ``q`` (the warm start, nq) has a joint of a leg grounded in frame ``t`` at a
        position limit, a copy with ``share`` of the pelvis's weight moved to the chest."""
        key = int(self._pattern[t])
        if key == 0:
            return rotation_weights
        idx, low, high = self._sets[key]
        if not _KERNEL(q, idx, low, high):
            return rotation_weights
        out = np.array(rotation_weights, dtype=float)
        total = out[self.pelvis] + out[self.pelvis + 1]
        out[self.pelvis], out[self.pelvis + 1] = total * (1 - self.share), total * self.share
        self.frames += 1
        return out

    def report(self) -> dict[str, object]:
        """The report's ``trunk_lean`` entry: the share and the frames it moved the weight in."""
        return {"share": self.share, "frames": self.frames}


def _at_limit(q: np.ndarray, idx: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:  # pragma: no cover
    """Whether ``q[idx[k]] <= low[k]`` or ``>= high[k]`` for some k (``(q[idx] <= low).any() or (q[idx] >= high).any()``
    in one pass, without its temporaries; nan is at no limit, as there; issue #24: the numpy form was about 3 % of
    HOAP-2's karate retarget)."""
    for k in range(idx.shape[0]):
        v = q[idx[k]]
        if v <= low[k] or v >= high[k]:
            return True
    return False


_KERNEL = LazyKernel(_at_limit)
""":func:`_at_limit` compiled on its first call (:mod:`plugins.riley.lazy_kernel`)."""
