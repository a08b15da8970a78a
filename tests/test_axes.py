"""Axis and unit conventions (pipeline.axes): rotations to z up and the up-axis guess, checked as geometry."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.axes import LENGTH_UNITS, detect_up_axis, to_z_up
from pipeline.errors import ArtifactError, ConfigError


def person(up: int, frames: int = 50, seed: int = 0) -> np.ndarray:
    """(T, 12, 3) points of a 1.7 m tall, 0.4 m wide, 0.25 m deep box-shaped "person" standing along axis ``up``."""
    rng = np.random.default_rng(seed)
    size = np.array([0.4, 0.25, 1.7])
    pts = rng.uniform(-0.5, 0.5, (frames, 12, 3)) * size
    pts[:, 0, 2], pts[:, 1, 2] = -0.85, 0.85  # head and foot set the height
    order = {2: [0, 1, 2], 1: [0, 2, 1], 0: [2, 0, 1]}[up]  # put the height on axis `up`
    return pts[..., order]


def test_length_units_are_metres_per_unit() -> None:
    assert LENGTH_UNITS == {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@pytest.mark.parametrize("up", ["x", "y", "z"])
def test_to_z_up_is_a_proper_rotation_that_brings_up_to_z(up: str) -> None:
    basis = np.eye(3)
    rotated = to_z_up(basis, up)  # rows: the images of e_x, e_y, e_z
    np.testing.assert_allclose(rotated @ rotated.T, np.eye(3), atol=0)  # orthonormal: lengths and angles kept
    assert np.linalg.det(rotated) == pytest.approx(1.0)  # handedness kept (no mirror)
    np.testing.assert_array_equal(rotated["xyz".index(up)], [0.0, 0.0, 1.0])


def test_to_z_up_keeps_distances_of_a_point_cloud() -> None:
    pts = np.random.default_rng(1).normal(size=(20, 7, 3))
    for up in "xyz":
        out = to_z_up(pts, up)
        assert out.shape == pts.shape
        np.testing.assert_allclose(np.linalg.norm(out[:, 1:] - out[:, :1], axis=-1),
                                   np.linalg.norm(pts[:, 1:] - pts[:, :1], axis=-1), atol=1e-12)


@pytest.mark.parametrize("up", ["w", "Y", "", "-z"])
def test_to_z_up_refuses_an_unknown_axis_with_one_line_naming_the_option(up: str) -> None:
    with pytest.raises(ConfigError, match=rf"up axis {up!r} is not 'x', 'y' or 'z'; set the ingest option "
                       r"up_axis to the axis that points up") as e:
        to_z_up(np.zeros((1, 3)), up)
    assert e.value.exit_code == 2 and "\n" not in str(e.value) and e.value.evidence["key"] == "up_axis"


@pytest.mark.parametrize("shape", [(4, 2), (), (5, 4)])
def test_to_z_up_refuses_points_that_are_not_xyz(shape: tuple[int, ...]) -> None:
    with pytest.raises(ArtifactError, match=r"points of shape \(.*\) cannot be rotated to z up; they must be "
                       r"\(\.\.\., 3\) positions") as e:
        to_z_up(np.zeros(shape), "y")
    assert e.value.exit_code == 2 and "\n" not in str(e.value)


@pytest.mark.parametrize("up", [0, 1, 2])
def test_detect_up_axis_finds_the_tallest_axis(up: int) -> None:
    pts = person(up)
    valid = np.ones(pts.shape[:2], bool)
    assert detect_up_axis(pts, valid) == "xyz"[up]
    assert detect_up_axis(to_z_up(pts, "xyz"[up]), valid) == "z"  # and the rotation puts it on z


def test_detect_up_axis_ignores_invalid_samples() -> None:
    pts = person(1)
    valid = np.ones(pts.shape[:2], bool)
    pts[:, 5] = [50.0, 0.0, 0.0]  # a marker stuck far out along x, marked invalid
    valid[:, 5] = False
    assert detect_up_axis(pts, valid) == "y"
    valid[:, 5] = True
    assert detect_up_axis(pts, valid) == "x"  # counted, it would win


def test_detect_up_axis_is_z_when_too_few_points_are_valid() -> None:
    pts = person(0)
    valid = np.zeros(pts.shape[:2], bool)
    valid[:, :2] = True  # two points per frame: no extent to judge
    assert detect_up_axis(pts, valid) == "z"
    assert detect_up_axis(np.zeros((0, 3, 3)), np.zeros((0, 3), bool)) == "z"
