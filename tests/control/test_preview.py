"""ZMP preview control (pipeline.control.preview): the planned CoM's cart-table ZMP follows the reference.

Checked on the model's equations (the output is the cart-table ZMP of a jerk-driven CoM), on a step and a
footstep reference (tracking, anticipation, the non-minimum-phase dip), on invariances of the plan, and on
the structure of Kajita's gains (G_d(1) = −G_i, preview gains that die out within the horizon).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.control.point_mass_zmp import GRAVITY
from pipeline.control.preview import PreviewController
from pipeline.errors import InputError

DT = 0.005  # Kajita's sample time
Z_C = 0.25  # [m] about HOAP-2's CoM height


def step_reference(step: float = 0.1, at: float = 1.0, seconds: float = 4.0) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(0.0, seconds, DT)
    return t, np.where(t >= at, step, 0.0)


def footstep_reference() -> np.ndarray:
    """(N, 2) [m] a walk: 1 s at rest, five 0.6 s steps forward and alternately left/right, 1.5 s at rest."""
    rest, hold = np.zeros(200), 120
    fwd = np.concatenate([rest, *[np.full(hold, 0.06 * i) for i in range(1, 6)], np.full(300, 0.3)])
    lat = np.concatenate([rest, *[np.full(hold, 0.04 * (-1) ** i) for i in range(5)], np.zeros(300)])
    return np.column_stack([fwd, lat])


@pytest.fixture(scope="module")
def controller() -> PreviewController:
    return PreviewController(DT, Z_C)


def test_the_output_is_the_cart_table_zmp_of_a_jerk_driven_com(controller: PreviewController) -> None:
    plan = controller.track(footstep_reference())
    c, v, a = plan.com, plan.com_vel, plan.com_acc
    np.testing.assert_allclose(plan.zmp, c - Z_C * a / GRAVITY, atol=1e-12)
    jerk = np.diff(a, axis=0) / DT  # piecewise-constant input u_k of x_{k+1} = A x_k + B u_k
    np.testing.assert_allclose(v[1:], v[:-1] + DT * a[:-1] + DT**2 / 2 * jerk, atol=1e-12)
    np.testing.assert_allclose(c[1:], c[:-1] + DT * v[:-1] + DT**2 / 2 * a[:-1] + DT**3 / 6 * jerk, atol=1e-12)


def test_a_step_is_tracked_after_a_short_transient(controller: PreviewController) -> None:
    t, ref = step_reference()
    plan = controller.track(ref)
    error = plan.zmp[:, 0] - ref
    assert np.abs(error[t >= 1.5]).max() < 1e-3  # within 1 mm half a second after the step
    assert np.abs(error).max() < 0.5 * 0.1  # never off by half the step, even at the jump
    assert plan.com[-1, 0] == pytest.approx(0.1, abs=1e-4)
    assert abs(plan.com_vel[-1, 0]) < 1e-4 and abs(plan.com_acc[-1, 0]) < 1e-3  # at rest over the new point


def test_a_step_is_anticipated_and_the_zmp_first_moves_away(controller: PreviewController) -> None:
    """Preview: the CoM is half-way over when the reference steps; the cart-table is non-minimum phase, so to
    accelerate the CoM forwards the ZMP first moves backwards, behind the reference."""
    t, ref = step_reference()
    plan = controller.track(ref)
    before = t < 1.0
    assert 0.3 * 0.1 < plan.com[np.argmax(t >= 1.0), 0] < 0.7 * 0.1
    assert plan.com[before, 0].max() > 0.01  # it moved before the reference did
    assert plan.zmp[before, 0].min() < -1e-3


def test_a_footstep_reference_is_tracked_on_both_axes(controller: PreviewController) -> None:
    ref = footstep_reference()
    plan = controller.track(ref)
    error = plan.zmp - ref
    assert np.sqrt(np.mean(error**2, axis=0)).max() < 0.01  # RMS over the walk, jumps included
    mid_steps = [200 + 120 * i + 60 for i in range(5)]
    assert np.abs(error[mid_steps]).max() < 1e-4  # mid-way through each step the ZMP is on the foot
    np.testing.assert_allclose(plan.com[-1], ref[-1], atol=1e-4)


def test_a_constant_reference_keeps_the_com_at_rest_over_it(controller: PreviewController) -> None:
    ref = np.tile([0.02, -0.03], (300, 1))
    plan = controller.track(ref)
    np.testing.assert_allclose(plan.com, ref, atol=1e-12)
    np.testing.assert_allclose(plan.com_vel, 0.0, atol=1e-12)
    np.testing.assert_allclose(plan.com_acc, 0.0, atol=1e-12)


def test_the_plan_is_translation_invariant_linear_and_per_axis(controller: PreviewController) -> None:
    ref = footstep_reference()
    plan = controller.track(ref)
    offset = np.array([1.5, -0.7])
    shifted = controller.track(ref + offset)
    np.testing.assert_allclose(shifted.com, plan.com + offset, atol=1e-9)
    np.testing.assert_allclose(shifted.com_vel, plan.com_vel, atol=1e-9)
    doubled = controller.track(2.0 * ref)  # ref[0] = 0
    np.testing.assert_allclose(doubled.com, 2.0 * plan.com, atol=1e-9)
    lateral = controller.track(ref[:, 1])  # one axis at a time gives the same plan
    np.testing.assert_allclose(lateral.com[:, 0], plan.com[:, 1], atol=1e-12)


def test_a_longer_preview_tracks_a_step_better() -> None:
    t, ref = step_reference()
    late = [np.abs(PreviewController(DT, Z_C, preview=p).track(ref).zmp[t >= 1.5, 0] - ref[t >= 1.5]).max()
            for p in (0.1, 0.3, 1.6)]
    assert late[0] > late[1] > late[2]
    assert late[0] > 1e-3 > late[2]  # 0.1 s of preview cannot prepare the CoM for the step


def test_the_gain_structure(controller: PreviewController) -> None:
    """Kajita's eq. (7)-(9): G_d(1) = −G_i; G_i and G_x positive; the preview gains keep one sign and die out
    within the 1.6 s horizon; they do not depend on the horizon's length (a longer one only appends)."""
    g_d = controller.gain_d
    assert len(g_d) == round(1.6 / DT)
    assert g_d[0] == pytest.approx(-controller.gain_i)
    assert controller.gain_i > 0 and np.all(controller.gain_x > 0)
    assert np.all(g_d < 0)
    assert np.abs(g_d[-len(g_d) // 10:]).max() < 1e-3 * np.abs(g_d).max()
    longer = PreviewController(DT, Z_C, preview=2.0).gain_d
    np.testing.assert_allclose(longer[:len(g_d)], g_d, rtol=1e-6)


def test_a_higher_com_needs_the_step_earlier() -> None:
    """The pendulum's time constant √(z_c/g) grows with the height: the CoM of a taller robot leaves earlier."""
    t, ref = step_reference()
    starts = [t[np.argmax(PreviewController(DT, z).track(ref).com[:, 0] > 0.005)] for z in (0.15, 0.6)]
    assert starts[1] < starts[0] < 1.0


@pytest.mark.parametrize("kwargs", [{"dt": 0.0}, {"com_height": -0.2}, {"preview": 0.001}, {"r": 0.0}])
def test_bad_options_are_refused_in_one_line(kwargs: dict[str, float]) -> None:
    options = {"dt": DT, "com_height": Z_C, **kwargs}
    with pytest.raises(InputError, match="PreviewController: dt, com_height, q_e and r must be > 0") as info:
        PreviewController(**options)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("ref", "match"), [(np.zeros(1), "expected zmp_ref of shape"),
                                              (np.zeros((2, 2, 2)), "expected zmp_ref of shape"),
                                              ([0.0, np.nan], "zmp_ref: contains NaN")])
def test_a_bad_reference_is_refused(controller: PreviewController, ref: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        controller.track(ref)  # type: ignore[arg-type]
