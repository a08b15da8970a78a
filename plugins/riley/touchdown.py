"""Touchdown: a sole that becomes pinned is led onto its locked pose over a few frames, not snapped there.

In stance riley holds each sole as an equality at its locked pose (:mod:`.feet`). The swing sole it takes over
is where the IK left it, which is not the locked pose: a swing foot the joint velocity bound keeps behind its
target lands millimetres and degrees away. An equality that closes that gap in one frame cannot be met within
the joint velocity bound: the step breaks it, a sole ends below the floor and the whole robot is raised by several
mm in one frame (:class:`pipeline.robot.ik.constraints.FloorPoints`' ``raise_base``), and the next frames swing
back; on the karate clip the largest torques (ankle roll, > 1000 N·m) were such frames. Here the pinned target
starts at the sole's pose at touchdown and moves to the locked pose along a smoothstep over ``frames`` frames
(position along the line, rotation along the geodesic); it is still an equality in every frame.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Poses = tuple[np.ndarray, np.ndarray]
"""(S, 3) positions and (S, 3, 3) rotations of the soles."""


class TouchdownBlend:
    """Leads the pinned targets of ``grounded`` (T, S) soles after each frame at which a sole's pin begins
    (frame 0 excluded: there is no pose to lead from) over ``frames`` frames; 0 frames: no lead."""

    def __init__(self, grounded: np.ndarray, frames: int) -> None:
        self.grounded = np.asarray(grounded, dtype=bool)
        self.frames = max(int(frames), 0)
        onset = self.grounded.copy()
        onset[1:] &= ~self.grounded[:-1]
        onset[0] = False
        self.onset = onset if self.frames else np.zeros_like(onset)
        self._any_onset: list[bool] = np.any(self.onset, axis=1).tolist()  # per frame, read once
        self._any_from = False  # any sole leading (a pose in ``_from``)
        self._from: list[tuple[int, np.ndarray, np.ndarray] | None] = [None] * self.grounded.shape[1]

    def lead(self, t: int, locked: Poses, now: Callable[[], Poses]) -> Poses:
        """Frame ``t``'s sole targets: ``locked`` (the stance poses), or, for a sole within ``frames`` frames of
        its touchdown, a pose between the one it had then and ``locked``. ``now()`` gives the soles' poses at the
        previous frame's solution; it is called only at a touchdown. Frames must be passed in order."""
        if self._any_onset[t]:
            pos, rot = now()
            for s in np.flatnonzero(self.onset[t]).tolist():
                self._from[s] = (t, np.array(pos[s], dtype=float), np.array(rot[s], dtype=float))
            self._any_from = True
        if not self._any_from:
            return locked
        import pinocchio as pin  # here: listing the plugins loads no Pinocchio (tests/test_cli_startup.py)

        out_p, out_r = np.array(locked[0], dtype=float), np.array(locked[1], dtype=float)
        for s, start in enumerate(self._from):
            if start is None:
                continue
            t0, p0, r0 = start
            a = (t - t0 + 1) / (self.frames + 1)
            if a >= 1.0 or not self.grounded[t, s]:
                self._from[s] = None
                continue
            a = a * a * (3 - 2 * a)
            out_p[s] = (1 - a) * p0 + a * out_p[s]
            out_r[s] = r0 @ pin.exp3(a * pin.log3(r0.T @ out_r[s]))
        self._any_from = any(f is not None for f in self._from)
        return out_p, out_r
