"""Private helpers: turn array-likes into float arrays of a checked shape, with clear errors."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from pipeline.errors import InputError

Vec = NDArray[np.float64]


def as_array(name: str, value: ArrayLike, ndim: int | None = None, shape: tuple[int | None, ...] | None = None) -> Vec:
    """``value`` as a finite float array; ``shape`` entries of None match any length."""
    arr = np.asarray(value, dtype=float)
    if ndim is not None and arr.ndim != ndim:
        raise InputError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}", name=name, shape=arr.shape)
    if shape is not None and (arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape,
                                                                                                       strict=False))):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise InputError(f"{name}: expected shape {want}, got {arr.shape}", name=name, shape=arr.shape)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: contains NaN or infinite values", name=name)
    return arr


def weight_matrix(weights: ArrayLike | None, n: int, name: str = "weights") -> Vec | None:
    """A weighting matrix (n, n) from None (identity), a vector of n positive weights, or an SPD matrix.

    Returns None for the identity, so callers can take the cheaper unweighted path.
    """
    if weights is None:
        return None
    w = np.asarray(weights, dtype=float)
    if w.ndim == 1:
        return np.diag(diagonal_weights(w, n, name))
    if w.shape != (n, n):
        raise InputError(f"{name}: expected {n} weights or an ({n}, {n}) matrix, got shape {w.shape}",
                         name=name, shape=w.shape)
    if not np.all(np.isfinite(w)) or not np.allclose(w, w.T, atol=1e-12 * max(1.0, float(np.abs(w).max()))):
        raise InputError(f"{name}: the weighting matrix must be finite and symmetric", name=name)
    if np.linalg.eigvalsh(w).min() <= 0:
        raise InputError(f"{name}: the weighting matrix must be positive definite", name=name)
    return w


def diagonal_weights(weights: ArrayLike, n: int, name: str = "weights") -> Vec:
    """n positive, finite diagonal weights as a float vector (one per column of a Jacobian)."""
    w = np.asarray(weights, dtype=float)
    if w.shape != (n,):
        raise InputError(f"{name}: expected {n} weights (one per column of the Jacobian), got {w.shape[0]}",
                         name=name, shape=w.shape)
    if not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise InputError(f"{name}: weights must be finite and > 0, got min {np.min(w)}", name=name)
    return w
