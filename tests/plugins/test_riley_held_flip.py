"""Held soles whose pins no pose reaches (plugins/riley/pins.py ``SoleGuard``, issues #19, #25): a real window of
G1's breakdance (frames 4080-4200 at time scale 93.4, the scale its search finds), where both soles are held while
their pins move 0.85 -> 1.03 m apart with an ankle roll and a hip roll at their limits. Before the guard the held
rows' equalities, linearised at stretched legs, sent the step metres away: in 40 of those frames a "held" sole was
turned 30-176 degrees from flat and up to 2 m off its pin (the torque relief, off here, is not the cause). Now such
a frame is solved again with the soles kept flat on the floor, free to slide towards the body; the report lists the
frames (``held_release``)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.robot import feasibility, load_robot

from ._g1_breakdance_window import retarget_window


@pytest.fixture(scope="module")
def run() -> tuple[RobotTrajectory, np.ndarray]:
    """The window retargeted on G1 at riley's defaults but ``hold_floor_targets`` (time scale 93.4, no torque relief:
    the same flips; the floor targets held, as at daf9b03, so that both pins slide apart) and the soles it held
    (2, T) bool, as riley's own :class:`plugins.riley.pins.HeldSoles` recorded them."""
    traj, held = retarget_window(hold_floor_targets=True)
    return traj, held.T.copy()


def _soles(traj: RobotTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """(2, T) tilt [deg] of each sole's z axis from the vertical and (2, T - 1) [m] its largest corner's move per
    frame (rotation included)."""
    robot = load_robot("g1")
    qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
    hx, hy = (v / 2 for v in robot.description.feet.sole_size)
    corners = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    tilt, slip = [], []
    for side in ("left", "right"):
        frame = robot.keypoint_frame(f"{side}_foot")
        placed = [robot.frame_placement(frame, q) for q in qs]
        tilt.append(np.degrees([np.arccos(np.clip(r[2, 2], -1.0, 1.0)) for _, r in placed]))
        at = np.array([p + corners @ r.T for p, r in placed])  # (T, 4, 3)
        slip.append(np.linalg.norm(np.diff(at, axis=0), axis=-1).max(axis=1))
    return np.array(tilt), np.array(slip)


def test_held_soles_stay_flat_where_their_pins_cannot_be_reached(run: tuple[RobotTrajectory, np.ndarray]) -> None:
    traj, stance = run
    tilt, slip = _soles(traj)
    assert stance.sum() > 100  # both soles held in most of the window
    assert tilt[stance].max() < 20.0  # [deg] before: 176 (now 4.5)
    assert np.percentile(tilt[stance], 90) < 5.0  # before: 118 (now 0.8)
    both = stance[:, 1:] & stance[:, :-1]
    assert slip[both].max() < 0.3  # [m/frame] before: 1.7 (now 0.13)
    assert np.median(slip[both]) < 0.01  # before: 0.20 (now 0.003)
    assert traj.report["held_soles"]["max_off_mm"] < 300.0  # before: 1956 (now 126)


def test_the_report_lists_the_frames_whose_soles_were_let_slide(run: tuple[RobotTrajectory, np.ndarray]) -> None:
    release = run[0].report["held_release"]
    assert release["frames"] >= 10 and release["kept_frames"] >= 10
    first = release["ranges"][0][0]
    assert 60 <= first <= 75  # the pins pass ~0.85 m apart at frame 68-69
    assert release["still_off_frames"] < release["kept_frames"]
