"""More Gauss–Newton iterations in a frame whose warm start has a trunk joint at a position limit.

riley solves each frame with a few damped Gauss–Newton steps (``iterations``, ``damping``) from the previous frame's
solution. The split of the human's trunk lean between the robot's pelvis (its hips) and its trunk joints (HOAP-2's
waist pitch) is the problem's weakest direction: only the light pelvis orientation task and the trunk keypoints'
small residuals set it, so the damped steps move it a fraction of the way a frame and it trails its per-frame optimum.
On HOAP-2's squat played twice as fast (``benchmarks/retarget_unseen.py``'s ``speed-2x``) the waist sits at its
lower limit (-1°) in every squat's descent, the human's trunk 2-4° forward of where the robot's is (95 % of those
frames with the human inside the range): at time scale 1.2 in 11.0 % of the frames (artefact share 10.4 %, over the
benchmark's 10 % target), at 1.4 and 1.8 in 10.3 % (9.7 %), at 1.0 in 14.4 %. Without the velocity bound it is
10.3 % at 1.2 (the bound only adds the 0.7 points by which 1.2 misses and 1.8 met the target); solved to convergence
(20 iterations a frame) 4.8 %, with ``damping`` 1e-3 5.1 %; with the waist's limit widened its 2-iteration solution
dips to -5.3° where the converged one dips to -1.2°: the damped steps leave the trunk behind its moving optimum.

:class:`TrunkLimit` gives the frames whose warm start has a joint that moves the chest relative to the pelvis
(:func:`plugins.riley.reach.chains`' ``chest`` chain) within :data:`plugins.riley.reach.LIMIT_TOL` of a position limit
:data:`ITERATIONS` steps (riley's ``trunk_limit_iterations``): a joint the lag took to its limit leaves it as soon as
its optimum does. On the 2x squat at 1.2, with 6: 10.1 % of the frames at the limit (artefact share 9.4 %; the search
finds 1.2 again, bracket [1.1, 1.2]); 4, 10 or 20 iterations there give 10.1-10.3 %. The rest is the lag on the way
*to* the limit, which a frame at the limit cannot undo: the same 6 iterations wherever the trunk joint is within 0.02
or 0.05 rad of it take the share to 8.8 % or 6.5 %, but HOAP-2's breakdance to time scale 39.6 or 34.1 (33.0 without,
32.5 with 6 at the limit only), and 6 iterations in every frame (6.2 %) take three times the steps; ``damping`` 1e-3
takes the breakdance to 52.8. The extra steps cost CPU wherever the trunk rests at a limit: on the karate clip at time
scale 1 (the waist at a limit at the start of 32 % of its frames) 6 steps there take 29 % more CPU, 4 18 %, 3 12 %
(the 2x squat: 10.1, 10.3, 10.5 % of frames at the limit); extra steps only where the 2-step result leaves the limit
(cheap) change nothing. With 4, HOAP-2's breakdance retargeted at time scale 1 (the search's first try) has a 4.2 rad
jump of a shoulder in one frame from the torque relief's re-solve (:mod:`plugins.riley.torque`, not bounded in
velocity; its largest jump at 1 is 1.4 rad with 6, 1.1 without), needs 101.4, beyond
:data:`plugins.riley.retime.MAX_TIME_SCALE`, and the search ended there, refused, until it learnt to try that largest
scale (7eec8df: found at 33.7, passes); with 6 or without it needs 33.7.
riley's ``trunk_limit_iterations`` is "auto" (robot.toml ``[retarget] trunk_limit_iterations``, else off). Neither
bundled robot sets it: HOAP-2 set :data:`ITERATIONS` for a while (3455309-this change), but the 29 % it costs on the
karate clip took the retarget under issue #24's 3x (2.52x against 3.08x), and its jump twist is found at 9.3 / 1.348
cm against 9.1 / 1.316; G1's jump twist is found at 49.8 with 6 (reachable RMS 4.695 cm, over its 4.55 target)
instead of 34.9 (4.548) (docs/results/squat2x_waist_limit_3455309.md). It stays an option: with 6 the unseen
variants are 60/60, without 59/60 (the 2x squat's waist artefact share 10.4 %, over the benchmark's own 10 %).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from plugins.riley.reach import LIMIT_TOL

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

ITERATIONS = 6
"""The measured count (6, 10 and 20: 10.1 % on the 2x squat, 4: 10.3 %); a robot.toml or the option states it."""


class TrunkLimit:
    """Which frames get ``iterations`` Gauss–Newton steps: those whose warm start has a trunk joint (``joints``,
    indices into the joint vector) at a position limit of ``robot``; :attr:`frames` counts them."""

    def __init__(self, robot: Robot, joints: Sequence[int], iterations: int) -> None:
        idx = np.asarray(list(joints), dtype=np.intp)
        self._q = idx + 7
        self._low = np.asarray(robot.lower, dtype=float)[idx] + LIMIT_TOL
        self._high = np.asarray(robot.upper, dtype=float)[idx] - LIMIT_TOL
        self.iterations = int(iterations)
        """Gauss–Newton steps in such a frame."""
        self.frames = 0
        """How many frames got them."""

    def iterations_for(self, q: np.ndarray, iterations: int) -> int:
        """The steps for a frame that starts at ``q`` (nq) and would get ``iterations``: at least
        :attr:`iterations` where a trunk joint of ``q`` is at a limit (the frame counted), else ``iterations``."""
        if not len(self._q) or self.iterations <= iterations:
            return iterations
        joints = q[self._q]
        if not ((joints <= self._low).any() or (joints >= self._high).any()):
            return iterations
        self.frames += 1
        return self.iterations

    def report(self) -> dict[str, object]:
        """The report's ``trunk_limit`` entry: the iterations and the frames that got them."""
        return {"iterations": self.iterations, "frames": self.frames}
