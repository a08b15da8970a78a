"""Gaussian grids and the NGnet: the separable, truncated evaluation against all 9216 bases evaluated directly."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import ConfigError, InputError
from pipeline.learning.basis import GaussianGrid, NGnet

PI = np.pi


@pytest.fixture(scope="module")
def cpg_net() -> NGnet:
    """The CPG biped's NGnet (ch. 3.5.1): 12 × 8 × 12 × 8 = 9216 bases over the hip states."""
    return NGnet([-PI / 3, -3 * PI, -PI / 3, -3 * PI], [PI / 3, 3 * PI, PI / 3, 3 * PI], [12, 8, 12, 8])


def _independent_ngnet(net: GaussianGrid, x: np.ndarray) -> np.ndarray:
    """Eq. 3.20 written out over an explicit list of centres, without the class's own helpers."""
    axes = [np.linspace(lo, hi, n) for lo, hi, n in zip(net.lows, net.highs, net.counts, strict=True)]
    centres = np.array(np.meshgrid(*axes, indexing="ij")).reshape(len(axes), -1).T
    widths = np.array([(hi - lo) / (n - 1) for lo, hi, n in zip(net.lows, net.highs, net.counts, strict=True)])
    q = (((x - centres) / widths) ** 2).sum(axis=1)
    phi = np.exp(-q)
    return phi / phi.sum()


def test_ngnet_sums_to_one_and_fast_paths_equal_brute_force_over_all_9216_bases(cpg_net):
    assert cpg_net.n_features == 9216
    rng = np.random.default_rng(0)
    weights = rng.normal(size=(9216, 4))
    for _ in range(50):
        x = rng.uniform(cpg_net.lows * 1.2, cpg_net.highs * 1.2)  # inside the grid and a little outside it
        ref = cpg_net.brute_force(x)
        assert ref.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(ref, _independent_ngnet(cpg_net, x), atol=1e-15)
        np.testing.assert_allclose(cpg_net(x), ref, atol=1e-15)
        assert cpg_net(x).sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(cpg_net.predict(weights, x), ref @ weights, atol=1e-9)
        assert cpg_net.predict(weights[:, 0], x) == pytest.approx(float(ref @ weights[:, 0]), abs=1e-9)
        idx, vals = cpg_net.active(x)
        dense = np.zeros(9216)
        dense[idx] = vals
        np.testing.assert_allclose(dense, ref, atol=1e-11)


def test_far_outside_the_grid_the_ngnet_stays_finite_and_normalised(cpg_net):
    x = np.array([10.0, -100.0, 0.0, 50.0])
    b = cpg_net(x)
    assert np.all(np.isfinite(b)) and b.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(b, cpg_net.brute_force(x), atol=1e-15)


def test_fast_readout_reads_only_the_truncation_window(cpg_net):
    """What the fast path does, without timing it (its speed is measured in benchmarks/learning_mdp.py,
    ngnet_readout): it reads only the weights of the bases inside the truncation window, never all 9216."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        x = rng.uniform(cpg_net.lows, cpg_net.highs)
        idx, vals = cpg_net.active(x)
        assert len(idx) < 9216 and len(np.unique(idx)) == len(idx)
        weights = np.full((9216, 4), np.nan)  # any read outside the window would poison the result
        weights[idx] = rng.normal(size=(len(idx), 4))
        out = cpg_net.predict(weights, x)
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out, vals @ weights[idx], atol=1e-12)


def test_unnormalised_grid_of_chapter_4():
    grid = GaussianGrid([-1.0, 0.5], [0.0, 4.0], [10, 10], normalized=False)  # CoM x, time t (ch. 4.5)
    assert grid.n_features == 100
    c = grid.centers
    assert c[0].tolist() == [-1.0, 0.5] and c[-1].tolist() == [0.0, 4.0] and c[1].tolist() == [-1.0, 0.5 + 3.5 / 9]
    x = np.array([-0.3, 2.2])
    np.testing.assert_allclose(grid(x), grid.brute_force(x), atol=1e-15)
    at_centre = grid(c[37])
    assert at_centre[37] == pytest.approx(1.0) and at_centre.argmax() == 37


def test_grid_errors_name_the_bad_value():
    with pytest.raises(ConfigError, match=r"highs must exceed lows in every dimension; dimensions \[1\]"):
        GaussianGrid([0.0, 1.0], [1.0, 1.0], [3, 3])
    with pytest.raises(ConfigError, match="counts must be 2 integers >= 1"):
        GaussianGrid([0.0, 0.0], [1.0, 1.0], [3, 0])
    with pytest.raises(ConfigError, match="width must be a finite number > 0"):
        GaussianGrid([0.0], [1.0], [3], width=0.0)
    grid = GaussianGrid([0.0], [1.0], [3])
    with pytest.raises(InputError, match=r"x: expected one state of shape \(1,\)"):
        grid([0.0, 1.0])
    with pytest.raises(InputError, match="is not finite"):
        grid([np.nan])
    with pytest.raises(InputError, match=r"weights: expected \(3,\) or \(3, m\)"):
        grid.predict(np.zeros(4), [0.5])
