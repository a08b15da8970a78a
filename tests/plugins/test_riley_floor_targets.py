"""riley's ``hold_floor_targets`` (issues #19, #25): a sole target clamped to the floor outside the human's stance
(breakdance footwork) is a weighted task by default, held as an equality only with the option. Held, its pin slides
with the human's foot scaled to the robot's legs, and on G1's breakdance (frames 4080-4200 at its time scale 93.4)
two such pins move further apart than the legs reach. Real window, riley's own HeldSoles record."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import plugins.riley
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.pins import HeldSoles

from ..conftest import clip
from .test_riley_retarget import ingest


def _run(monkeypatch: pytest.MonkeyPatch, **cfg: Any) -> tuple[dict[str, Any], np.ndarray]:
    """The window retargeted on G1 (no torque relief) and the soles held per frame (T, 2) as riley recorded them."""
    motion = ingest(clip("cmu_85_12_breakdance_sequence.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[4080:4200], valid=motion.valid[4080:4200])
    made: list[HeldSoles] = []

    class Kept(HeldSoles):  # riley's class itself; the instance kept to read its record
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            made.append(self)

    monkeypatch.setattr(plugins.riley, "HeldSoles", Kept)
    traj = RileyRetargeter(RileyConfig(plot=False, time_scale=93.4, **cfg)).retarget(
        motion, StageContext(robot_name="g1", show_progress=False))
    return traj.report, made[-1].held.copy()


def test_floor_targets_outside_stance_are_tasks_by_default_and_held_with_the_option(monkeypatch):
    free, held_free = _run(monkeypatch)
    held, held_held = _run(monkeypatch, hold_floor_targets=True)
    assert held_free.sum() < held_held.sum()  # the option holds more sole-frames ...
    assert np.all(held_held[held_free])  # ... and every one the default holds (the human's stance)
    for rep in (free, held):
        assert rep["penetration_max_mm"] <= 2.0 and rep["joint_limit_violations"] == 0
    # held, the pins that slide apart pull the body off its targets
    assert free["keypoint_rms_m"] < held["keypoint_rms_m"]
