"""The automatic number of features: how many independent directions the data move the joints in.

``max_components = 0`` takes M from the data and the robot, not from any one robot: ``min(n, T, r)`` with n the
joints, T the frames and r the numerical rank of the data about the method's origin (:func:`data_rank`). A joint
whose range over all frames is at most :data:`UNMOVED_RAD` is one the data never move (a retarget that leaves a
robot's wrists at their stand angle, say). It is listed in the basis's ``preprocessing`` (``unmoved_joints``, with
``data_rank``) and counted as exactly constant, so it adds no feature of its own: centred it adds nothing, and a
centred PCA's features carry no weight on it (its centred column is zero to rounding); about another origin all of
them together add at most the one direction of their offset from it. HOAP-2's retargets move all 21 of its joints,
so there M = 21 as before. An explicit ``max_components`` above r is still allowed (up to n and T); its features
past the r-th carry none of the data's variance.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from plugins.features._frames import Array, Frames

UNMOVED_RAD = 1e-9
"""A joint whose range (max - min over all frames) is at most this [rad] is one the data do not move."""


def moved_joints(frames: Frames) -> NDArray[np.bool_]:
    """Per joint, whether the data move it: its range over all frames is above :data:`UNMOVED_RAD`."""
    return np.asarray(np.ptp(frames.X, axis=0) > UNMOVED_RAD)


def unmoved_joint_names(frames: Frames) -> list[str]:
    """The names of the joints the data do not move, in joint order."""
    return [name for name, moved in zip(frames.joint_names, moved_joints(frames), strict=True) if not moved]


def data_rank(frames: Frames, origin: Array | None = None) -> int:
    """Numerical rank of ``X - origin`` with each unmoved joint's column set to its constant (mean) value.

    ``origin`` is the posture the method decomposes about: None for the mean posture (a centred method: PCA, ICA),
    zero for the uncentred PCA, the shift for NMF. Centred, an unmoved joint's column is exactly zero, so it adds
    nothing; about another origin every unmoved joint together adds at most one direction (their constant offset
    from it, which the features must carry). The tolerance is NumPy's ``matrix_rank`` default,
    ``σ_max · max(T, n) · ε``: a direction counts unless it is rounding error. 0 when the data do not vary.
    """
    moved = moved_joints(frames)
    X = frames.X.copy()
    X[:, ~moved] = X[:, ~moved].mean(axis=0)
    if origin is None:
        X = X - X.mean(axis=0)
        X[:, ~moved] = 0.0
    else:
        X = X - np.asarray(origin, dtype=np.float64)
    if not np.any(X):
        return 0
    return int(np.linalg.matrix_rank(X))
