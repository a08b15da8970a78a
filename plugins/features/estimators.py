"""Scikit-learn estimators for joint-angle features: :class:`SynergyPCA`, :class:`SynergyNMF`, :class:`SynergyICA`.

Each follows the scikit-learn contract: ``__init__`` only stores parameters, ``fit`` validates and
returns ``self``, fitted attributes end in ``_``. Data ``X`` is ``(T, n)``: one row per frame, one column
per joint [rad]. ``components_`` is ``(M, n)`` as in scikit-learn; the *basis* (one feature per column,
``q ≈ offset + W y``) is ``components_.T`` for PCA and NMF and ``mixing_`` for ICA (as ``FastICA``).
Every estimator orders its features so that "the first m features" means something:

- PCA: by eigenvalue of the covariance, largest first (eq. 5.2–5.3);
- NMF: by the size of each feature's share of the data, ``‖y_i‖·‖w_i‖`` (Frobenius norm of the rank-one term);
- ICA: by the variance of the data that each source carries alone, ``‖a_i‖²`` (sources have unit variance).

Signs are fixed (largest-magnitude entry of every basis vector positive) so that results are reproducible.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import nnls
from sklearn.base import BaseEstimator, ClassNamePrefixFeaturesOutMixin, TransformerMixin
from sklearn.decomposition import NMF, PCA, FastICA
from sklearn.exceptions import ConvergenceWarning
from sklearn.utils.validation import check_array, check_is_fitted, validate_data

from pipeline.errors import InputError

Array = NDArray[np.float64]


def _fix_signs(basis: Array) -> Array:
    """Signs (+1/-1) per column of ``basis`` (n, M) that make each column's largest-|.| entry positive."""
    rows = np.argmax(np.abs(basis), axis=0)
    signs = np.sign(basis[rows, np.arange(basis.shape[1])])
    signs[signs == 0] = 1.0
    return signs


class _Linear(ClassNamePrefixFeaturesOutMixin, TransformerMixin, BaseEstimator):
    """Shared transform side: ``y = (x - offset) @ components_.T`` and ``x = offset + y @ basis.T``."""

    components_: Array
    n_components_: int

    @property
    def _n_features_out(self) -> int:
        return int(self.n_components_)

    def _offset(self) -> Array:
        raise NotImplementedError

    def _basis(self) -> Array:
        return self.components_.T

    def transform(self, X: ArrayLike) -> Array:
        """Feature coefficients ``(T, M)`` of the frames ``X`` ``(T, n)``."""
        check_is_fitted(self)
        Xv = validate_data(self, X, dtype=np.float64, reset=False)
        return np.asarray((Xv - self._offset()) @ self.components_.T)

    def inverse_transform(self, X: ArrayLike) -> Array:
        """Frames ``(T, n)`` from feature coefficients ``X`` ``(T, M)``: ``offset + X @ basis.T``."""
        check_is_fitted(self)
        Y = check_array(X, dtype=np.float64)
        if Y.shape[1] != self.n_components_:
            raise ValueError(f"{type(self).__name__}.inverse_transform got {Y.shape[1]} feature columns; "
                             f"the estimator has {self.n_components_} features")
        return np.asarray(Y @ self._basis().T + self._offset())


class SynergyPCA(_Linear):
    """PCA of joint angles: the eigenvectors of the joint covariance in order of eigenvalue (eq. 5.2–5.3).

    ``center=True`` (default) wraps :class:`sklearn.decomposition.PCA` (``svd_solver="full"``): the data are
    centred and ``mean_`` is the mean posture (the offset). ``center=False`` is the dissertation's printed
    ``C_q = (1/T) Σ q qᵀ`` (eq. 5.2–5.3), the second moment about the zero posture: the basis is the right
    singular vectors of the uncentred X, ``mean_`` is zero, and the first feature mostly carries the mean
    posture. ``n_components`` is passed to PCA (``None``: ``min(T, n)``).

    Fitted: ``components_`` (M, n) orthonormal rows; ``mean_`` (n,); ``explained_variance_`` (M,) the
    eigenvalues [rad²] (of the covariance, or of C_q when uncentred); ``explained_variance_ratio_`` (M,);
    ``n_components_``; ``pca_`` the wrapped PCA (None when uncentred).
    """

    def __init__(self, n_components: int | float | None = None, *, center: bool = True) -> None:
        self.n_components = n_components
        self.center = center

    def fit(self, X: ArrayLike, y: Any = None) -> SynergyPCA:
        Xv = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        if not self.center:
            return self._fit_uncentred(Xv)
        pca = PCA(n_components=self.n_components, svd_solver="full").fit(Xv)
        signs = _fix_signs(pca.components_.T)
        self.pca_: PCA | None = pca
        self.components_ = pca.components_ * signs[:, None]
        self.mean_ = np.asarray(pca.mean_, dtype=np.float64)
        self.explained_variance_ = np.asarray(pca.explained_variance_, dtype=np.float64)
        self.explained_variance_ratio_ = np.asarray(pca.explained_variance_ratio_, dtype=np.float64)
        self.n_components_ = int(pca.n_components_)
        return self

    def _fit_uncentred(self, X: Array) -> SynergyPCA:
        """Eigenvectors of C_q = XᵀX / T by the SVD of X (no centring), largest eigenvalue first."""
        T, n = X.shape
        m = min(T, n) if self.n_components is None else self.n_components
        if not isinstance(m, int | np.integer) or not 1 <= m <= min(T, n):
            raise InputError(f"SynergyPCA: n_components = {self.n_components!r} but center = False takes a whole "
                             f"number of features in 1..{min(T, n)} (min of frames and joints)",
                             n_components=self.n_components)
        _, s, vt = np.linalg.svd(X, full_matrices=False)
        eig = s**2 / T
        signs = _fix_signs(vt[:m].T)
        self.pca_ = None
        self.components_ = np.asarray(vt[:m] * signs[:, None], dtype=np.float64)
        self.mean_ = np.zeros(n)
        self.explained_variance_ = np.asarray(eig[:m], dtype=np.float64)
        self.explained_variance_ratio_ = np.asarray(eig[:m] / max(float(eig.sum()), 1e-300), dtype=np.float64)
        self.n_components_ = int(m)
        return self

    def _offset(self) -> Array:
        return self.mean_


class SynergyICA(_Linear):
    """ICA of joint angles: FastICA after PCA whitening, sources ordered by the variance they carry.

    FastICA (``whiten="unit-variance"``) first whitens the centred data with PCA, keeping ``n_components``
    directions, then rotates them to maximally independent sources ``s_i`` of unit variance. The data are
    ``x ≈ mean_ + Σ_i a_i s_i`` with ``a_i`` the columns of ``mixing_``. Ordering rule: because the sources
    are uncorrelated with unit variance, source ``i`` alone explains variance ``‖a_i‖²`` of the data, and
    leaving out sources ``m+1..M`` costs exactly ``Σ_{i>m} ‖a_i‖²``; sources are sorted by ``‖a_i‖²``,
    largest first, so truncating to the first ``m`` loses as little as any choice of ``m`` of these sources.

    ``n_components=None`` keeps the numerical rank of the centred data; more than the rank is an error
    (whitening would divide by zero). ``random_state`` seeds FastICA's initial rotation.

    Fitted: ``components_`` (M, n) unmixing rows (``s = (x - mean_) @ components_.T``, as FastICA);
    ``mixing_`` (n, M) the basis; ``mean_`` (n,); ``explained_variance_`` (M,) ``‖a_i‖²`` [rad²];
    ``explained_variance_ratio_``; ``n_iter_``; ``converged_``; ``n_components_``.
    """

    def __init__(self, n_components: int | None = None, *, fun: str = "logcosh", max_iter: int = 1000,
                 tol: float = 1e-4, random_state: Any = None) -> None:
        self.n_components = n_components
        self.fun = fun
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: Any = None) -> SynergyICA:
        Xv = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        rank = int(np.linalg.matrix_rank(Xv - Xv.mean(axis=0)))
        if rank == 0:
            raise InputError("SynergyICA: the data do not vary (every column is constant); ICA needs motion",
                             rank=rank)
        m = rank if self.n_components is None else int(self.n_components)
        if not 1 <= m <= rank:
            raise InputError(f"SynergyICA: n_components = {self.n_components} but the centred data have rank "
                             f"{rank}; whitening keeps at most the rank — use n_components between 1 and {rank}",
                             n_components=self.n_components, rank=rank)
        ica = FastICA(n_components=m, whiten="unit-variance", whiten_solver="svd", fun=self.fun,
                      max_iter=self.max_iter, tol=self.tol, random_state=self.random_state).fit(Xv)
        mixing = np.asarray(ica.mixing_, dtype=np.float64)
        power = np.sum(mixing**2, axis=0)
        order = np.argsort(-power, kind="stable")
        signs = _fix_signs(mixing[:, order])
        self.mixing_ = mixing[:, order] * signs
        self.components_ = np.asarray(ica.components_, dtype=np.float64)[order] * signs[:, None]
        self.mean_ = np.asarray(ica.mean_, dtype=np.float64)
        self.explained_variance_ = power[order]
        self.explained_variance_ratio_ = power[order] / float(np.sum(Xv.var(axis=0)))
        self.n_iter_ = int(ica.n_iter_)
        self.converged_ = bool(ica.n_iter_ < self.max_iter)
        self.n_components_ = m
        return self

    def _offset(self) -> Array:
        return self.mean_

    def _basis(self) -> Array:
        return self.mixing_


class SynergyNMF(_Linear):
    """NMF of joint angles: ``x ≈ shift_ + Σ_i y_i w_i`` with ``w_i ≥ 0`` and ``y_i ≥ 0``.

    NMF needs non-negative data, so each joint is first shifted: ``shift="min"`` subtracts its minimum over
    the data (recorded as ``shift_``), an array ``(n,)`` subtracts that (e.g. the lower joint limits), and
    ``shift="none"`` subtracts nothing and rejects negative data. ``inverse_transform`` adds the shift back.

    NMF is not nested: the best m-feature NMF is not the first m features of a larger one. ``fit``
    therefore walks a path: it fits 1, 2, ..., M components in turn with :class:`sklearn.decomposition.NMF`
    (coordinate descent), each fit warm-started from the previous one plus one new feature (the dominant
    direction of the positive part of the residual). ``path_errors_[m-1]`` is the RMS error [rad] of the
    m-component fit; the path is non-increasing by construction. The last fit gives ``components_``,
    rows scaled to unit norm and ordered by ``‖y_i‖·‖w_i‖``, largest first. ``init`` (and, for "random",
    ``random_state``) initialise the first, one-component fit.

    ``transform`` solves a non-negative least-squares problem per frame (exact, frame by frame), so it
    accepts frames below the shift: their coefficients stay non-negative.

    Each fit stops after ``max_iter`` coordinate-descent sweeps (scikit-learn's default, 200): on real data
    most fits on the path stop there, so ``path_errors_`` are upper bounds (one warning says how many).

    Fitted: ``components_`` (M, n) ≥ 0, unit rows; ``shift_`` (n,); ``path_errors_`` (M,) [rad];
    ``n_iter_`` (sweeps over the whole path); ``n_unconverged_`` (fits that stopped at ``max_iter``);
    ``n_components_``; ``nmf_`` the last NMF.
    """

    def __init__(self, n_components: int | None = None, *, shift: Any = "min", init: str = "nndsvda",
                 max_iter: int = 200, tol: float = 1e-4, random_state: Any = None) -> None:
        self.n_components = n_components
        self.shift = shift
        self.init = init
        self.max_iter = max_iter
        self.tol = tol
        self.random_state = random_state

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()
        tags.input_tags.positive_only = isinstance(self.shift, str) and self.shift == "none"
        return tags

    def _resolve_shift(self, X: Array) -> Array:
        if isinstance(self.shift, str):
            if self.shift == "min":
                return np.asarray(X.min(axis=0), dtype=np.float64)
            if self.shift == "none":
                return np.zeros(X.shape[1])
            raise ValueError(f"SynergyNMF: shift = {self.shift!r}; allowed: 'min', 'none' or an array of "
                             f"{X.shape[1]} per-joint offsets")
        shift = np.asarray(self.shift, dtype=np.float64)
        if shift.shape != (X.shape[1],) or not np.all(np.isfinite(shift)):
            raise ValueError(f"SynergyNMF: shift has shape {shift.shape}; expected ({X.shape[1]},) finite "
                             "per-joint offsets, 'min' or 'none'")
        return shift

    def fit(self, X: ArrayLike, y: Any = None) -> SynergyNMF:
        Xv = validate_data(self, X, dtype=np.float64, ensure_min_samples=2)
        shift = self._resolve_shift(Xv)
        Xs = Xv - shift
        if np.any(Xs < 0):
            col = int(np.argmin(Xs.min(axis=0)))
            raise InputError(
                f"Negative values in data passed to SynergyNMF (shift={self.shift!r}): column {col} goes "
                f"{-Xs[:, col].min():.4g} below its shift; NMF needs non-negative data — use shift='min' "
                "(each joint shifted by its minimum) or a shift at or below the data", column=col)
        m = Xv.shape[1] if self.n_components is None else int(self.n_components)
        if m < 1:
            raise ValueError(f"SynergyNMF: n_components = {self.n_components}; expected a positive integer")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            coef, basis, self.path_errors_, path_iter, self.nmf_ = _nmf_path(
                Xs, m, init=self.init, max_iter=self.max_iter, tol=self.tol, random_state=self.random_state)
        self.n_iter_ = int(path_iter.sum())
        self.n_unconverged_ = int(np.sum(path_iter >= self.max_iter))
        if self.n_unconverged_:
            warnings.warn(f"SynergyNMF: {self.n_unconverged_} of the {m} fits on the path stopped at max_iter = "
                          f"{self.max_iter}; path_errors_ are upper bounds — raise max_iter to tighten them",
                          ConvergenceWarning, stacklevel=2)
        norms = np.linalg.norm(basis, axis=1)
        order = np.argsort(-(norms * np.linalg.norm(coef, axis=0)), kind="stable")
        safe = np.where(norms > 0, norms, 1.0)
        self.components_ = (basis / safe[:, None])[order]
        self.shift_ = shift
        self.n_components_ = m
        return self

    def _offset(self) -> Array:
        return self.shift_

    def transform(self, X: ArrayLike) -> Array:
        """Non-negative coefficients ``(T, M)``: per frame, ``argmin_{y ≥ 0} ‖x - shift_ - y @ components_‖``."""
        check_is_fitted(self)
        Xv = validate_data(self, X, dtype=np.float64, reset=False)
        return nnls_coefficients(Xv - self.shift_, self.components_.T)


def nnls_coefficients(X: Array, basis: Array) -> Array:
    """Per row of ``X`` (T, n): the non-negative coefficients (T, m) of the columns of ``basis`` (n, m)."""
    out = np.zeros((X.shape[0], basis.shape[1]))
    for t, row in enumerate(X):
        out[t] = nnls(basis, row)[0]
    return out


def _nmf_path(X: Array, m: int, *, init: str, max_iter: int, tol: float, random_state: Any
              ) -> tuple[Array, Array, Array, NDArray[np.int64], NMF]:
    """Fit 1..m-component NMFs, each warm-started from the previous; return the last factors and the path."""
    model = NMF(n_components=1, init=init, solver="cd", max_iter=max_iter, tol=tol, random_state=random_state)
    coef = np.asarray(model.fit_transform(X), dtype=np.float64)
    basis = np.asarray(model.components_, dtype=np.float64)
    n_iter = [int(model.n_iter_)]
    errors = [float(np.sqrt(np.mean((X - coef @ basis) ** 2)))]
    for k in range(2, m + 1):
        residual = X - coef @ basis
        positive = np.maximum(residual, 0.0)
        evals, evecs = np.linalg.eigh(positive.T @ positive)  # top singular pair of the positive residual
        sigma, v = float(np.sqrt(max(evals[-1], 0.0))), np.abs(evecs[:, -1])
        w, h = positive @ v / max(sigma, 1e-300), v * sigma
        # the best non-negative weight of the new rank-one term: the warm start is no worse than fit k-1
        alpha = max(0.0, float(w @ residual @ h) / max(float(h @ h), 1e-300))
        model = NMF(n_components=k, init="custom", solver="cd", max_iter=max_iter, tol=tol,
                    random_state=random_state)
        coef = np.asarray(model.fit_transform(X, W=np.column_stack([coef, alpha * w]),
                                              H=np.vstack([basis, h])), dtype=np.float64)
        basis = np.asarray(model.components_, dtype=np.float64)
        n_iter.append(int(model.n_iter_))
        errors.append(float(np.sqrt(np.mean((X - coef @ basis) ** 2))))
    return coef, basis, np.array(errors), np.array(n_iter, dtype=np.int64), model
