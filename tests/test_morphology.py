"""pipeline.morphology's 1-D binary closing and opening equal scipy.ndimage's (the stance detection's use: a structure
of ones, border 0, default origin), element for element, on seeded random masks of every width the stance options
allow in practice and on the edge cases (empty, all true, one element)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from pipeline import morphology


@pytest.mark.parametrize("width", range(1, 10))
def test_each_operation_equals_scipy_ndimage(width: int) -> None:
    rng = np.random.default_rng(width)
    structure = np.ones(width, dtype=bool)
    for _ in range(200):
        x = rng.random(int(rng.integers(1, 80))) < rng.random()
        assert np.array_equal(morphology.binary_erosion(x, width),
                              ndimage.binary_erosion(x, structure=structure, border_value=0))
        assert np.array_equal(morphology.binary_dilation(x, width),
                              ndimage.binary_dilation(x, structure=structure, border_value=0))
        assert np.array_equal(morphology.binary_closing(x, width),
                              ndimage.binary_closing(x, structure=structure, border_value=0))
        assert np.array_equal(morphology.binary_opening(x, width), ndimage.binary_opening(x, structure=structure))


@pytest.mark.parametrize("x", [np.zeros(0, bool), np.ones(7, bool), np.ones(1, bool), np.zeros(5, bool)])
def test_edge_cases_equal_scipy_ndimage(x: np.ndarray) -> None:
    structure = np.ones(4, dtype=bool)
    closed = morphology.binary_closing(x, 4)
    assert closed.dtype == bool and closed.shape == x.shape
    assert np.array_equal(closed, ndimage.binary_closing(x, structure=structure, border_value=0))
    assert np.array_equal(morphology.binary_opening(x, 4), ndimage.binary_opening(x, structure=structure))


def test_short_gaps_close_and_short_runs_go() -> None:
    x = np.array([0, 1, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 0, 1, 1, 0], dtype=bool)
    assert morphology.binary_opening(x, 3).astype(int).tolist() == [0, 1, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 0, 0, 0, 0]
    assert morphology.binary_closing(x, 3).astype(int).tolist() == [0, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0]


def test_bad_shapes_and_widths_are_refused() -> None:
    with pytest.raises(ValueError, match="1-D"):
        morphology.binary_opening(np.zeros((2, 2), bool), 3)
    with pytest.raises(ValueError, match="width 0"):
        morphology.binary_closing(np.zeros(4, bool), 0)
