"""riley's ``hold_floor_targets`` (issues #19, #25): a sole target clamped to the floor outside the human's stance
(breakdance footwork) is a weighted task by default, held as an equality only with the option. Held, its pin slides
with the human's foot scaled to the robot's legs, and on G1's breakdance (frames 4080-4200 at its time scale 93.4)
two such pins move further apart than the legs reach. Real window, riley's own HeldSoles record."""

from __future__ import annotations

from typing import Any

import numpy as np

from ._g1_breakdance_window import retarget_window


def _run(**cfg: Any) -> tuple[dict[str, Any], np.ndarray]:
    """The window's report and the soles held per frame (T, 2)."""
    traj, held = retarget_window(**cfg)
    return traj.report, held


def test_floor_targets_outside_stance_are_tasks_by_default_and_held_with_the_option():
    free, held_free = _run()
    held, held_held = _run(hold_floor_targets=True)
    assert held_free.sum() < held_held.sum()  # the option holds more sole-frames ...
    assert np.all(held_held[held_free])  # ... and every one the default holds (the human's stance)
    for rep in (free, held):
        assert rep["penetration_max_mm"] <= 2.0 and rep["joint_limit_violations"] == 0
    # held, the pins that slide apart pull the body off its targets
    assert free["keypoint_rms_m"] < held["keypoint_rms_m"]
