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
from plugins.riley.retime import DESCENT, MAX_TIME_SCALE, retarget_feasible, round_up


def _output(scale: float, need: float) -> RobotTrajectory:
    """A 2-frame, 1-joint output retargeted at ``scale`` whose report says it needs ``need``."""
    return RobotTrajectory(robot="hoap2", joint_names=("j",), rate=100.0 / scale, base_pos=np.zeros((2, 3)),
                           base_quat=np.tile([1.0, 0.0, 0.0, 0.0], (2, 1)), joint_pos=np.zeros((2, 1)),
                           report={"feasible": need <= scale, "time_scale_needed": need, "notes": []})


def test_a_need_beyond_the_largest_time_scale_is_tried_at_it_and_refused_where_that_fails_with_one_line() -> None:
    tried: list[float] = []

    def retarget_at(scale: float) -> RobotTrajectory:
        tried.append(scale)
        return _output(scale, 250.0 * scale)  # each slower run needs as much more: never feasible

    found = retarget_feasible(retarget_at)
    assert tried == [1.0, MAX_TIME_SCALE]  # no run beyond the largest scale (riley refuses the option there)
    assert [t["time_scale"] for t in found.report["time_scale_search"]] == tried
    assert found.report["feasible"] is False and found.rate == pytest.approx(100.0 / MAX_TIME_SCALE)
    assert "time_scale_bracket" not in found.report
    refused = [n for n in found.report["notes"] if n.startswith("time_scale = 0 found no feasible time scale")]
    assert refused == ["time_scale = 0 found no feasible time scale: the try at 1 needs 250.0, beyond the largest "
                       "time scale, 100, and the output retargeted at 100 fails too; the last try, at 100, needs "
                       "25000.0"]
    # why the search must not go beyond it: riley refuses the option there
    with pytest.raises(ConfigError, match=r"time_scale = 250\.0: must be between 0\.1 and 100"):
        RileyConfig(time_scale=round_up(250.0))
    assert RileyConfig(time_scale=MAX_TIME_SCALE).time_scale == MAX_TIME_SCALE


def test_a_need_that_reaches_the_largest_scale_exactly_and_fails_there_is_refused_naming_it() -> None:
    needs = {1.0: 60.0, 60.0: 100.0, 100.0: 130.0}
    found, tried = _search(lambda s: needs[s], bisect=2)
    assert tried == [1.0, 60.0, 100.0] and found.report["feasible"] is False
    assert found.report["notes"] == ["time_scale = 0 found no feasible time scale: the output retargeted at the "
                                     "largest time scale, 100, fails; the last try, at 100, needs 130.0"]


def _breakdance_like(scale: float) -> float:
    """The breakdance's shape: the try at 1 needs 101.4 (a one-frame jump); slower retargets need 34.0 for torque or
    0.98 of their scale (the velocity bound's margin), whichever is more, so 34.0 and up pass."""
    return 101.4 if scale == 1.0 else max(34.0, 0.98 * scale)


@pytest.mark.parametrize("bisect", [0, 2])
def test_a_first_need_beyond_the_largest_scale_that_passes_there_goes_down_to_the_lowest_pass(bisect: int) -> None:
    """The try at 100 passes needing 98.0 (its margin, no news): the descent halves [1, 100] to 50.5 (passes), 25.8
    (fails, needing 34.0), then tries that need, 34.0, which passes and ends it; the bisection then narrows
    [25.8, 34.0] from there."""
    found, tried = _search(_breakdance_like, bisect=bisect)
    assert tried[:5] == [1.0, MAX_TIME_SCALE, 50.5, 25.8, 34.0]
    assert len(tried) <= 2 + DESCENT + bisect and len(set(tried)) == len(tried)
    assert [t["time_scale"] for t in found.report["time_scale_search"]] == tried
    lo, hi = found.report["time_scale_bracket"]
    assert found.report["feasible"] is True and hi == 34.0 and found.rate == pytest.approx(100.0 / 34.0)
    assert lo in tried and _breakdance_like(lo) > lo and not any(lo < s < hi for s in tried)
    assert lo == (25.8 if bisect == 0 else 33.9)  # 34.0 needs exactly 34.0: false position lands next to it
    assert not any(n.startswith("time_scale = 0 found no") for n in found.report["notes"])


def test_a_failing_try_whose_need_is_beyond_the_largest_scale_is_bisected_at_the_midpoint() -> None:
    """The breakdance's search with trunk_limit_iterations = 4 (docs/results/time_scale_beyond_max_7eec8df.md): 25.8
    fails needing 28.0, 28.0 fails needing 108.9 (a jump, off the line), 29.0 and up pass. False position from 28.0's
    need would land next to the pass at 50.5; the bisection halves instead (39.3, then 33.7)."""
    def needs(scale: float) -> float:
        if scale == 1.0:
            return 101.4
        if scale == 28.0:
            return 108.9
        return 0.98 * scale if scale >= 29.0 else (28.0 if scale < 28.0 else scale + 0.5)

    found, tried = _search(needs, bisect=2)
    assert tried == [1.0, 100.0, 50.5, 25.8, 28.0, 39.3, 33.7]
    assert found.report["time_scale_bracket"] == [28.0, 33.7] and found.rate == pytest.approx(100.0 / 33.7)


def _beyond_then_linear(scale: float) -> float:
    """The try at 1 needs 101.4, slower retargets need 0.3 of their scale + 24.0, so 34.3 and up pass (grid; 34.2
    needs 34.26)."""
    return 101.4 if scale == 1.0 else 0.3 * scale + 24.0


@pytest.mark.parametrize("bisect", [0, 2, 10])
def test_after_the_descent_the_lowest_passing_try_is_kept_and_the_bracket_s_lower_end_failed(bisect: int) -> None:
    found, tried = _search(_beyond_then_linear, bisect=bisect)
    assert tried[:2] == [1.0, MAX_TIME_SCALE] and all(1.0 < s < MAX_TIME_SCALE for s in tried[2:])
    assert len(tried) <= 2 + DESCENT + bisect and len(set(tried)) == len(tried)
    passing = [s for s in tried if _beyond_then_linear(s) <= s]
    lo, hi = found.report["time_scale_bracket"]
    assert found.report["feasible"] is True and hi == min(passing) and found.rate == pytest.approx(100.0 / hi)
    assert lo in tried and _beyond_then_linear(lo) > lo and not any(lo < s < hi for s in tried)
    if bisect == 10:
        assert [lo, hi] == [pytest.approx(34.2), pytest.approx(34.3)]


def test_a_non_monotonic_need_after_a_pass_at_the_largest_scale_keeps_the_lowest_pass() -> None:
    """Passing at 20.0-24.9 and from 60.0 up, failing between (each failing try needs 150, beyond the bracket, or
    inf): the descent halves where a failing try's need is outside the bracket; the lowest pass is kept, and the
    band below the bracket (never tried) is not claimed."""
    def needs(scale: float) -> float:
        if scale == 1.0:
            return 101.4
        if 20.0 <= scale < 25.0 or scale >= 60.0:
            return scale - 0.1
        return float("inf") if scale < 20.0 else 150.0

    found, tried = _search(needs, bisect=3)
    assert tried[:5] == [1.0, 100.0, 50.5, 75.3, 62.9]  # 50.5 fails needing 150: the descent halves above it
    passing = [s for s in tried if needs(s) <= s]
    lo, hi = found.report["time_scale_bracket"]
    assert hi == min(passing) and needs(lo) > lo and not any(lo < s < hi for s in tried)
    assert [t["feasible"] for t in found.report["time_scale_search"]] == [needs(s) <= s for s in tried]


@pytest.mark.parametrize("needs, tried_expected", [
    ({1.0: float("inf")}, [1.0]),  # unchanged: inf at the first try ends the search
    ({1.0: 101.4, 100.0: float("inf")}, [1.0, 100.0]),  # inf at the largest scale ends it too
])
def test_a_need_of_inf_ends_the_search_with_no_time_scale_helps(needs: dict[float, float],
                                                                 tried_expected: list[float]) -> None:
    found, tried = _search(lambda s: needs[s], bisect=2)
    assert tried == tried_expected and found.report["feasible"] is False
    assert "time_scale_bracket" not in found.report
    assert [n for n in found.report["notes"] if n.startswith("time_scale = 0")] == [
        "time_scale = 0 found no feasible time scale: no time scale helps (a pose needs more than the torque limit "
        f"even held still); the last try, at {tried[-1]:g}, needs inf"]


def test_the_try_at_the_largest_scale_counts_in_the_rounds() -> None:
    """``rounds`` bounds the first tries, the one at the largest scale with them: with 1 the search stops after the
    try at 1 and says where the next would have been."""
    found = retarget_feasible(lambda s: _output(s, _beyond_then_linear(s)), rounds=1, bisect=2)
    assert [t["time_scale"] for t in found.report["time_scale_search"]] == [1.0]
    assert found.report["notes"] == ["time_scale = 0 found no feasible time scale: 1 tries (the next would be at the "
                                     "largest time scale, 100); the last try, at 1, needs 101.4"]
    twice = retarget_feasible(lambda s: _output(s, _beyond_then_linear(s)), rounds=2)
    assert [t["time_scale"] for t in twice.report["time_scale_search"]][:3] == [1.0, 100.0, 50.5]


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


def _rows(name: str) -> list[dict[str, object]]:
    """The retarget_quality rows of ``docs/results/name`` (in the repository)."""
    import json
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "docs" / "results" / name
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


@pytest.mark.parametrize("row", _rows("retarget_quality_hoap2_c577e3c.jsonl"), ids=lambda r: str(r["clip"]))
def test_the_searches_recorded_on_the_shared_clips_replay_to_the_same_tries_and_output(row: dict[str, object]) -> None:
    """The 7 shared HOAP-2 clips' searches at c577e3c (riley's defaults then, bisect_time_scale = 2), replayed on
    their recorded needs: no need there is beyond the largest scale, so the search makes the same tries and keeps
    the same output and bracket (the change for needs beyond it leaves these outputs as they were)."""
    scales, needs = row["scales_in_search"], row["needed_in_search"]
    assert isinstance(scales, list) and isinstance(needs, list) and len(scales) == len(needs)
    assert all(round_up(n) <= MAX_TIME_SCALE for n in needs)
    recorded = dict(zip(scales, needs, strict=True))
    found, tried = _search(lambda s: recorded[s], bisect=2)
    assert tried == scales
    assert found.report["time_scale_bracket"] == row["time_scale_bracket"]
    assert found.rate == pytest.approx(100.0 / float(str(row["time_scale_found"])))


def test_the_breakdance_search_refused_at_ec97156_now_goes_on_at_the_largest_scale() -> None:
    """HOAP-2's breakdance with trunk_limit_iterations = 4 (ec97156): the try at 1 needed 101.4 and the search was
    refused there; replayed, the next try is at the largest scale (whose need was never recorded: inf here, so the
    search ends at it with the note for that)."""
    row = next(r for r in _rows("retarget_quality_hoap2_trunk_limit4_ec97156.jsonl")
               if r["clip"] == "cmu_85_12_breakdance_sequence.c3d")
    assert row["scales_in_search"] == [1.0] and row["time_scale_bracket"] is None
    scales, needs = row["scales_in_search"], row["needed_in_search"]
    assert isinstance(scales, list) and isinstance(needs, list)
    recorded = dict(zip(scales, needs, strict=True))
    found, tried = _search(lambda s: recorded.get(s, float("inf")), bisect=2)
    assert tried == [1.0, MAX_TIME_SCALE] and round_up(recorded[1.0]) > MAX_TIME_SCALE
    assert found.report["feasible"] is False and "no time scale helps" in found.report["notes"][-1]
