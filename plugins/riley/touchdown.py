"""Touchdown: a sole that becomes pinned is led onto its locked pose over a few frames, not snapped there.

In stance riley holds each sole as an equality at its locked pose (:mod:`.feet`). The swing sole it takes over
is where the IK left it, which is not the locked pose: a swing foot the joint velocity bound keeps behind its
target lands millimetres and degrees away. An equality that closes that gap in one frame cannot be met within
the joint velocity bound: the step breaks it, a sole ends below the floor and the whole robot is raised by several
mm in one frame (:class:`pipeline.robot.ik.constraints.FloorPoints`' ``raise_base``), and the next frames swing
back; on the karate clip the largest torques (ankle roll, > 1000 N·m) were such frames. Here the pinned target
starts at the sole's pose at touchdown and moves to the locked pose along a smoothstep over ``frames`` frames
(position along the line, rotation along the geodesic); it is still an equality in every frame. A stance that
ends before its lead does (a short touch) hands the swing target the led pose's offset from the locked one, which
fades out along the same smoothstep over the same frames, so the target does not jump back to the locked pose
(on G1's basketball clip a 71 mm jump in one frame).

Lift-off is the mirror: the pin ends, and a sole target weighted ``swing_foot_weight`` (2) at once lets the rest of
the body take the sole along. In double support the legs are often stretched (the locked flat soles cannot follow the
human's heel rise), the pelvis a cm or more below its target; released at once, the robot rose by that in one frame
(G1's walks: base accelerations of 290-360 m/s², the human's pelvis scaled to G1 at most 20-86).
:func:`release_weights` lets the sole's weight fall from :data:`RELEASE_START` (as good as held) to the swing weight
along a smoothstep in log weight over ``frames`` frames instead.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

Poses = tuple[np.ndarray, np.ndarray]
"""(S, 3) positions and (S, 3, 3) rotations of the soles."""
RELEASE_START = 1e4
"""[1] A released sole's weight in its first frame after lift-off (a keypoint's is 0.3-2, a held sole's 20)."""


class TouchdownBlend:
    """Leads the pinned targets of ``grounded`` (T, S) soles after each frame at which a sole's pin begins
    (frame 0 excluded: there is no pose to lead from) over ``frames`` frames; 0 frames: no lead. ``fade``: a
    stance that ends during its lead fades the led offset out over the swing frames after it (the module
    docstring); without, the swing target takes over at once."""

    def __init__(self, grounded: np.ndarray, frames: int, fade: bool = False) -> None:
        self.grounded = np.asarray(grounded, dtype=bool)
        self.fade = fade
        self.frames = max(int(frames), 0)
        onset = self.grounded.copy()
        onset[1:] &= ~self.grounded[:-1]
        onset[0] = False
        self.onset = onset if self.frames else np.zeros_like(onset)
        self._any_onset: list[bool] = np.any(self.onset, axis=1).tolist()  # per frame, read once
        self._any_from = False  # any sole leading (a pose in ``_from``)
        self._from: list[tuple[int, np.ndarray, np.ndarray] | None] = [None] * self.grounded.shape[1]
        self._led: list[tuple[np.ndarray, np.ndarray] | None] = [None] * self.grounded.shape[1]  # offset last led
        self._fade: list[tuple[int, np.ndarray, np.ndarray] | None] = [None] * self.grounded.shape[1]

    def lead(self, t: int, locked: Poses, now: Callable[[], Poses]) -> Poses:
        """Frame ``t``'s sole targets: ``locked`` (the stance poses), or, for a sole within ``frames`` frames of
        its touchdown, a pose between the one it had then and ``locked``. ``now()`` gives the soles' poses at the
        previous frame's solution; it is called only at a touchdown. Frames must be passed in order. A sole whose
        stance ended during its lead gets ``locked`` plus the led pose's last offset from it, fading out over
        ``frames`` frames (the module docstring)."""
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
                led = self._led[s]
                if self.fade and a < 1.0 and led is not None and not self.grounded[t, s]:  # a short stance
                    self._fade[s] = (t, led[0], led[1])
                self._led[s] = None
                continue
            a = a * a * (3 - 2 * a)
            p_led = (1 - a) * p0 + a * out_p[s]
            r_led = r0 @ pin.exp3(a * pin.log3(r0.T @ out_r[s]))
            self._led[s] = (p_led - out_p[s], pin.log3(r_led @ out_r[s].T))
            out_p[s], out_r[s] = p_led, r_led
        for s, fade in enumerate(self._fade):
            if fade is None:
                continue
            t0, dp, dr = fade
            a = (t - t0 + 1) / (self.frames + 1)
            if a >= 1.0 or self.grounded[t, s]:
                self._fade[s] = None
                continue
            a = 1.0 - a * a * (3 - 2 * a)
            out_p[s] = out_p[s] + a * dp
            out_r[s] = pin.exp3(a * dr) @ out_r[s]
        self._any_from = any(f is not None for f in self._from) or any(f is not None for f in self._fade)
        return out_p, out_r


def release_weights(grounded: np.ndarray, stance_weight: float, swing_weight: float, frames: int) -> np.ndarray:
    """(T, S) the sole tasks' weights: ``stance_weight`` while ``grounded`` (T, S), ``swing_weight`` in the air,
    and in the ``frames`` frames after each lift-off (while the sole stays up) ``exp`` of a smoothstep from
    ``log RELEASE_START`` to ``log swing_weight``; ``frames`` = 0: the swing weight at once."""
    g = np.asarray(grounded, dtype=bool)
    w = np.where(g, stance_weight, swing_weight).astype(float)
    if frames <= 0 or swing_weight <= 0:
        return w
    k = np.arange(1, frames + 1) / (frames + 1)
    ramp = np.exp(np.log(RELEASE_START) + (k * k * (3 - 2 * k)) * (np.log(swing_weight) - np.log(RELEASE_START)))
    n = len(g)
    for s in range(g.shape[1]):
        for t in np.flatnonzero(g[:-1, s] & ~g[1:, s]).tolist():
            air = g[t + 1:min(n, t + 1 + frames), s]
            stop = int(np.argmax(air)) if air.any() else len(air)
            w[t + 1:t + 1 + stop, s] = ramp[:stop]
    return w
