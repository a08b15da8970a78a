"""The stopping rule of riley's ``time_scale = 0`` search (plugins/riley/retime.py) on its own: the search runs
whatever ``retarget_at`` gives, so here it gets real RobotTrajectory outputs whose reports carry a need chosen for
the case (the search on real retargets of the shared clips is in tests/plugins/test_riley_quality.py)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.errors import ConfigError
from plugins.riley import RileyConfig
from plugins.riley.retime import MAX_TIME_SCALE, retarget_feasible, round_up


def _output(scale: float, need: float) -> RobotTrajectory:
    """A 2-frame, 1-joint output retargeted at ``scale`` whose report says it needs ``need``."""
    return RobotTrajectory(robot="hoap2", joint_names=("j",), rate=100.0 / scale, base_pos=np.zeros((2, 3)),
                           base_quat=np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)), joint_pos=np.zeros((2, 1)),
                           report={"feasible": need <= scale, "time_scale_needed": need, "notes": []})


def test_a_need_beyond_the_largest_time_scale_ends_the_search_with_a_note_not_a_config_error() -> None:
    tried: list[float] = []

    def retarget_at(scale: float) -> RobotTrajectory:
        tried.append(scale)
        return _output(scale, 250.0 * scale)  # each slower run needs as much more: never feasible

    found = retarget_feasible(retarget_at)
    assert tried == [1.0]  # 250 is beyond what riley accepts: no run at it (it would be refused as a bad option)
    assert [t["time_scale"] for t in found.report["time_scale_search"]] == [1.0]
    assert found.report["feasible"] is False
    assert any("beyond the largest time scale, 100" in n for n in found.report["notes"]), found.report["notes"]
    # why the search must stop there: riley refuses the option beyond it
    with pytest.raises(ConfigError, match=r"time_scale = 250\.0: must be between 0\.1 and 100"):
        RileyConfig(time_scale=round_up(250.0))
    assert RileyConfig(time_scale=MAX_TIME_SCALE).time_scale == MAX_TIME_SCALE


def test_a_need_within_the_range_is_retargeted_at_rounded_up_until_it_passes() -> None:
    needs = {1.0: 12.91, 13.0: 30.3, 30.3: 18.4}  # the breakdance stretch's sequence (retime.py's docstring)
    found = retarget_feasible(lambda scale: _output(scale, needs[scale]))
    assert [t["time_scale"] for t in found.report["time_scale_search"]] == [1.0, 13.0, 30.3]
    assert found.report["feasible"] is True and found.rate == pytest.approx(100.0 / 30.3)
    assert not found.report["notes"]
