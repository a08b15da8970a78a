"""G1's breakdance frames 4080-4200 at time scale 93.4 (the scale its search finds), retarget with riley's own
HeldSoles record kept: the window where both soles' pins move 0.85 -> 1.03 m apart (test_riley_held_flip.py,
test_riley_floor_targets.py)."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import plugins.riley
from pipeline.artifacts import RobotTrajectory
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.pins import HeldSoles

from ..conftest import clip
from .test_riley_retarget import ingest


def retarget_window(**cfg: Any) -> tuple[RobotTrajectory, np.ndarray]:
    """The window retargeted on G1 with riley's ``cfg`` (no torque relief unless asked) and the soles it held per
    frame, (T, 2) bool, as :class:`plugins.riley.pins.HeldSoles` recorded them."""
    motion = ingest(clip("cmu_85_12_breakdance_sequence.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[4080:4200], valid=motion.valid[4080:4200])
    made: list[HeldSoles] = []

    class Kept(HeldSoles):  # riley's class itself; the instance kept to read its record
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            made.append(self)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(plugins.riley, "HeldSoles", Kept)
        traj = RileyRetargeter(RileyConfig(plot=False, **{"time_scale": 93.4, "torque_relief": "off", **cfg})).retarget(
            motion, StageContext(robot_name="g1", show_progress=False))
    return traj, made[-1].held.copy()
