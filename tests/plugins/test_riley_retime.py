"""The stopping rule of riley's ``time_scale = 0`` search (plugins/riley/retime.py) on its own: the search runs
whatever ``retarget_at`` gives, so here it gets real RobotTrajectory outputs whose reports carry a need chosen for
the case (the search on real retargets of the shared clips is in tests/plugins/test_riley_quality.py)."""

from __future__ import annotations

from collections.abc import Callable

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


def _search(needs: Callable[[float], float], bisect: int, refine: int = 0) -> tuple[RobotTrajectory, list[float]]:
    """The search on outputs whose need at each scale is ``needs(scale)`` (passing where it is ≤ the scale), and the
    scales it retargeted at, in order."""
    tried: list[float] = []

    def retarget_at(scale: float) -> RobotTrajectory:
        tried.append(scale)
        return _output(scale, needs(scale))

    return retarget_feasible(retarget_at, refine=refine, bisect=bisect), tried


def _jump_like(scale: float) -> float:
    """The first try needs 12.9; slower retargets need 0.6 of their scale + 2.0, so 5.0 and up pass (grid)."""
    return 12.9 if scale == 1.0 else 0.6 * scale + 2.0


def test_bisection_finds_the_smallest_passing_scale_to_the_tolerance_on_a_monotonic_need() -> None:
    found, tried = _search(_jump_like, bisect=10)
    assert tried[:2] == [1.0, 12.9]
    assert found.report["time_scale_bracket"] == [pytest.approx(4.9), pytest.approx(5.0)]
    assert found.rate == pytest.approx(100.0 / 5.0) and found.report["feasible"] is True
    assert len(tried) <= 2 + 10 and len(set(tried)) == len(tried)  # bounded, no scale twice
    assert [t["time_scale"] for t in found.report["time_scale_search"]] == tried  # every try reported, in order
    # without bisection the first pass is kept: the old search's answer, 2.6x the smallest
    plain, tried0 = _search(_jump_like, bisect=0)
    assert tried0 == [1.0, 12.9] and plain.rate == pytest.approx(100.0 / 12.9)
    assert "time_scale_bracket" in plain.report and plain.report["time_scale_bracket"] == [1.0, 12.9]


@pytest.mark.parametrize("budget", [1, 2, 3])
def test_a_small_budget_keeps_the_lowest_passing_try_and_a_failing_bracket(budget: int) -> None:
    found, tried = _search(_jump_like, bisect=budget)
    assert len(tried) <= 2 + budget
    passing = [s for s in tried if _jump_like(s) <= s]
    lo, hi = found.report["time_scale_bracket"]
    assert hi == min(passing) and found.rate == pytest.approx(100.0 / hi)
    assert lo in tried and _jump_like(lo) > lo and lo < hi  # the lower end is a try that failed
    assert not any(lo < s < hi for s in tried)  # nothing tried inside the bracket


def test_a_non_monotonic_feasibility_returns_the_lowest_passing_try_and_lists_every_try() -> None:
    """Passing at 3.0-3.9 and from 8.0 up, failing between: the search keeps whatever passing try is lowest and its
    bracket's lower end is a try that failed; it does not claim the band below was searched."""
    def needs(scale: float) -> float:
        if scale == 1.0:
            return 9.0
        return scale - 0.1 if 3.0 <= scale < 4.0 or scale >= 8.0 else scale + 0.5

    found, tried = _search(needs, bisect=6)
    reports = found.report["time_scale_search"]
    assert [t["time_scale"] for t in reports] == tried
    assert [t["feasible"] for t in reports] == [needs(s) <= s for s in tried]
    passing = [s for s in tried if needs(s) <= s]
    lo, hi = found.report["time_scale_bracket"]
    assert hi == min(passing) and found.rate == pytest.approx(100.0 / hi)
    assert needs(lo) > lo and not any(lo < s < hi for s in tried)
    # where the tries land in the lower band, the band's scale is kept, though 4.0-7.9 fail above it
    if hi < 4.0:
        assert any(s > hi and needs(s) > s for s in tried)


def test_the_lower_end_is_the_largest_failing_try_below_the_first_pass() -> None:
    """The initial rounds 1 -> 30.3 (fails) -> 40.0 (passes): the bracket's lower end is the largest failing scale
    below the pass (30.3), and the bisection's tries stay inside it."""
    needs = {1.0: 30.3, 30.3: 40.0, 40.0: 39.0}
    found, tried = _search(lambda s: needs.get(s, s - 0.05 if s >= 35.0 else s + 1.0), bisect=4)
    assert tried[:3] == [1.0, 30.3, 40.0]
    assert all(30.3 < s < 40.0 for s in tried[3:])
    lo, hi = found.report["time_scale_bracket"]
    assert 30.3 <= lo < hi <= 40.0 and hi >= 35.0


def test_no_bisection_when_the_first_try_passes_or_none_passes() -> None:
    found, tried = _search(lambda s: 0.98, bisect=5)
    assert tried == [1.0] and found.report["time_scale_bracket"] == [None, 1.0]
    never, tried = _search(lambda s: 2.0 * s + 1.0, bisect=5)
    assert tried == [1.0, 3.0, 7.0, 15.0] and never.report["feasible"] is False
    assert "time_scale_bracket" not in never.report


def test_bisect_time_scale_is_validated() -> None:
    with pytest.raises(ConfigError, match=r"bisect_time_scale = -1: must be >= 0"):
        RileyConfig(bisect_time_scale=-1)


def test_on_a_real_hoap2_clip_the_search_keeps_the_lowest_passing_retarget_and_the_preflight_agrees() -> None:
    """240 frames of the basketball clip (needs about 2.8 at time scale 1, tests/plugins/test_riley_quality.py):
    with bisection the output kept is the lowest passing try, at or below the old search's, and the shared
    feasibility check (the hardware preflight's definition) passes it and refuses the bracket's failing end."""
    import dataclasses

    from pipeline.robot import feasibility, load_robot
    from pipeline.stages import StageContext
    from plugins.riley import RileyRetargeter

    from ..conftest import clip
    from .test_riley_retarget import ingest

    motion = ingest(clip("cmu_basketball_dribble_shoot.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[:240], valid=motion.valid[:240])
    ctx = StageContext(show_progress=False)
    old = RileyRetargeter(RileyConfig(plot=False, time_scale=0.0, bisect_time_scale=0)).retarget(motion, ctx)
    new = RileyRetargeter(RileyConfig(plot=False, time_scale=0.0, bisect_time_scale=3)).retarget(motion, ctx)
    tries = new.report["time_scale_search"]
    assert len(tries) <= len(old.report["time_scale_search"]) + 3
    assert [t["time_scale"] for t in tries][:len(old.report["time_scale_search"])] == \
        [t["time_scale"] for t in old.report["time_scale_search"]]
    passing = [t["time_scale"] for t in tries if t["feasible"] is not False]
    lo, hi = new.report["time_scale_bracket"]
    assert new.report["time_scale"] == hi == min(passing) <= old.report["time_scale"]
    assert new.rate == pytest.approx(motion.rate / hi)
    robot = load_robot("hoap2")
    v_lim, e_lim = robot.description.velocity_limit, robot.description.effort_limit

    def check(traj: RobotTrajectory) -> object:
        qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
        return feasibility.check(robot, qs, traj.rate, v_lim, e_lim)

    assert new.report["feasible"] is True and check(new) is None
    assert lo is not None and lo < hi
    at_lo = RileyRetargeter(RileyConfig(plot=False, time_scale=lo, torque_relief="on")).retarget(motion, ctx)
    assert at_lo.report["feasible"] is False and check(at_lo) is not None
