"""benchmarks/batch.py's cost model (issue #24) on hand-made parts, and its judgement of a quiet machine."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import _load
from benchmarks._batch_model import BatchParts, bound, for_goal, overlap, predict, schedule, tail, tail_idle
from benchmarks._load import is_quiet, open_window


def parts(**changes: object) -> BatchParts:
    base: dict[str, object] = {"preamble": 0.5, "main_startup": 0.2, "zygote": 1.5, "fork": 0.05,
                               "frames": (10, 1, 1), "sizes": (100, 20, 10), "clips": (10.0, 1.0, 1.0),
                               "warmup": 2.0, "dataset_warm": 0.4, "dataset_cold": 3.0, "summary": 0.1}
    return BatchParts(**{**base, **changes})  # type: ignore[arg-type]


def test_schedule_hands_out_the_largest_clips_first() -> None:
    # worker 0 takes the 10 s clip, worker 1 both 1 s clips (the first back after 1 s)
    assert schedule((10, 1, 1), (10.0, 1.0, 1.0), 2) == pytest.approx((10.0, 1.0))
    # by size, not by seconds: the 5-byte clip first even though it is quick
    assert schedule((5, 1, 1), (1.0, 3.0, 3.0), 2) == pytest.approx((4.0, 1.0))
    assert schedule((1, 1, 1), (3.0, 3.0, 3.0), 2) == pytest.approx((6.0, 3.0))
    assert schedule((2, 1), (4.0, 1.0), 1) == pytest.approx((5.0, 4.0))
    assert schedule((), (), 2) == (0.0, 0.0)


def test_the_tail_idle_time_is_each_workers_wait_for_the_last_clip() -> None:
    # worker 0: the 10 s clip; worker 1: both 1 s clips, then idle 8 s
    assert tail_idle((10, 1, 1), (10.0, 1.0, 1.0), 2) == pytest.approx(8.0)
    assert tail_idle((1, 1, 1, 1), (3.0, 3.0, 3.0, 3.0), 2) == pytest.approx(0.0)
    assert tail_idle((3, 2, 1), (3.0, 2.0, 1.5), 3) == pytest.approx(1.0 + 1.5)
    assert tail_idle((), (), 2) == 0.0


def test_pausing_the_warmup_for_the_tail_against_running_it_beside_the_clips() -> None:
    # the default parts: 0.65 s of the warm-up left as the clips start, a tail of 8 idle seconds: paused it fits in
    # the tail and the clips run unslowed (10 s), beside it costs them half of it
    t = tail(parts(), 2, 2)
    assert t["left_s"] == pytest.approx(0.65) and t["tail_idle_s"] == pytest.approx(8.0)
    assert t["beside_s"] == pytest.approx(10.325) and t["paused_s"] == pytest.approx(10.0)
    # a balanced schedule (no tail): paused, all of it follows the clips alone
    even = tail(parts(sizes=(3, 2, 1, 1), frames=(1, 1, 1, 1), clips=(3.0, 3.0, 2.0, 2.0)), 2, 2)
    assert even["tail_idle_s"] == pytest.approx(0.0)
    assert even["paused_s"] == pytest.approx(5.65) and even["beside_s"] == pytest.approx(5.325)
    # one worker: the free core takes the warm-up either way
    assert tail(parts(), 1, 2)["paused_s"] == pytest.approx(12.0) == tail(parts(), 1, 2)["beside_s"]


def test_the_warmup_left_runs_beside_the_clips() -> None:
    # a free core (1 worker on 2 cores): the clips are not slowed
    assert overlap(10.0, 2.0, 1, 2) == pytest.approx((10.0, 0.0))
    # 3 threads on 2 cores: it takes 3 s at 2/3 of a core and the clips lose 1 s
    assert overlap(10.0, 2.0, 2, 2) == pytest.approx((11.0, 0.0))
    # longer than the clips: they end at 10 / (2/3) s, and 2 s of it remain after them
    assert overlap(10.0, 12.0, 2, 2) == pytest.approx((15.0, 2.0))


def test_predict_adds_the_parts_as_the_batch_runs_them() -> None:
    one, two = predict(parts(), 1, 2), predict(parts(), 2, 2)
    # the forkserver warms up once (1.5 s) beside the main start-up, then a worker forks; the warm-up had the
    # other core for 1.35 s of it
    assert one["startup"] == pytest.approx(1.55) == two["startup"]
    assert one["clips"] == pytest.approx(12.0) and one["dataset"] == pytest.approx(0.4)
    assert one["total"] == pytest.approx(0.5 + 1.55 + 12.0 + 0.4 + 0.1)
    # 2 workers on 2 cores: the warm-up's 0.65 s left costs the clips half of it
    assert two["clips"] == pytest.approx(10.0 + 0.65 / 2) and two["dataset"] == pytest.approx(0.4)
    assert two["total"] == pytest.approx(0.5 + 1.55 + 10.325 + 0.4 + 0.1)
    # a warm-up that the start-up holds whole costs the clips nothing
    assert predict(parts(warmup=1.0), 2, 2)["clips"] == pytest.approx(10.0)
    # without the warm-up the cold step follows the clips
    cold = predict(parts(), 2, 2, warmup=False)
    assert cold["clips"] == pytest.approx(10.0) and cold["dataset"] == pytest.approx(3.0)
    with pytest.raises(ValueError, match=r"1\.\.cores"):
        predict(parts(), 3, 2)


def test_imports_after_the_forkservers_start_run_beside_its_warm_up() -> None:
    # 0.3 s of the 0.5 s preamble moved after the forkserver's start: the main's 0.5 s (imports and start-up) fit
    # in the forkserver's 1.5 s, so the batch is 0.3 s shorter with 1 or 2 workers
    moved = parts(preamble=0.2, main_imports=0.3)
    for workers in (1, 2):
        before, after = predict(parts(), workers, 2), predict(moved, workers, 2)
        assert after["startup"] == pytest.approx(1.55) and after["preamble"] == pytest.approx(0.2)
        # the warm-up (from the main start-up's end) then has 0.3 s less of the forkserver's time on the free core
        if workers == 1:
            assert after["total"] == pytest.approx(before["total"] - 0.3)
        else:
            assert after["clips"] == pytest.approx(before["clips"] + 0.3 / 2)
            assert after["total"] == pytest.approx(before["total"] - 0.3 + 0.15)
    # imports longer than the forkserver's warm-up: the workers wait for the main process
    slow = parts(preamble=0.2, main_imports=1.6)
    assert predict(slow, 1, 2)["startup"] == pytest.approx(1.6 + 0.2 + 0.05)
    # the bound: the imports count among the CPU beside the clips, and in the chain only past the forkserver
    even = parts(clips=(4.0, 4.0, 4.0), preamble=0.2, main_imports=0.3)
    assert bound(even, 2, 2) == pytest.approx(0.7 + (0.3 + 0.2 + 1.5 + 0.1 + 2.0 + 12.0) / 2)
    assert for_goal(even, 17.0, 2)["fixed_s"] == pytest.approx(0.7 + 1.55)


def test_the_teardown_follows_the_summary_whatever_the_workers() -> None:
    one, two = predict(parts(teardown=0.3), 1, 2), predict(parts(teardown=0.3), 2, 2)
    assert one["teardown"] == two["teardown"] == pytest.approx(0.3)
    assert one["total"] == pytest.approx(predict(parts(), 1, 2)["total"] + 0.3)
    assert two["total"] == pytest.approx(predict(parts(), 2, 2)["total"] + 0.3)


def test_the_bound_is_the_serial_parts_plus_the_chain_or_the_cpu_over_the_cores() -> None:
    # the 10 s clip is the chain: start-up 1.55 s, then that clip; serial 0.5 + 0.4 + 0.1
    assert bound(parts(), 2, 2) == pytest.approx(1.0 + 1.55 + 10.0)
    # even clips: the CPU time beside them (0.2 + 1.5 + 2 x 0.05 + 2.0 + 12) over 2 cores beats the chain (1.55 + 6)
    even = parts(clips=(4.0, 4.0, 4.0))
    assert bound(even, 2, 2) == pytest.approx(1.0 + (0.2 + 1.5 + 0.1 + 2.0 + 12.0) / 2)
    # one worker: its clips in a row
    assert bound(even, 1, 2) == pytest.approx(1.0 + 1.55 + 12.0)
    # the model's schedules of these parts are no faster
    for p in (parts(), even, parts(warmup=0.0), parts(teardown=0.7)):
        for workers in (1, 2):
            assert bound(p, workers, 2) <= predict(p, workers, 2)["total"] + 1e-9
    with pytest.raises(ValueError, match=r"1\.\.cores"):
        bound(parts(), 3, 2)


def test_what_the_goal_needs_of_the_parts() -> None:
    even = parts(clips=(4.0, 4.0, 4.0))  # C = 12 s, balanced: M = 6 s; fixed 1.0 serial + 1.55 start-up
    need = for_goal(even, 17.0, 2)
    assert need["needed_2_workers_s"] == pytest.approx(10.0) and need["bound_2_workers_s"] == bound(even, 2, 2)
    assert need["chain_2_workers_s"] == pytest.approx(1.0 + 1.55 + 6.0)
    # 1.0 s serial leaves 9 s on 2 cores for the 15.8 s of CPU beside it (0.2 + 1.5 + 0.1 + 2.0 + 12): it fits
    assert need["cpu_to_cut_s"] == 0.0
    # against a 12 s batch: 2 x (12 / 1.7 - 1.0) = 12.12 s fit, 3.68 s too many
    assert for_goal(even, 12.0, 2)["cpu_to_cut_s"] == pytest.approx(15.8 - 2 * (12.0 / 1.7 - 1.0), abs=1e-3)
    # (12 - 1.7 * 6) / 0.7: at most 2.571 s of serial parts and start-up for 1.7x with these clips
    assert need["fixed_s"] == pytest.approx(2.55) and need["fixed_s_max"] == pytest.approx(1.8 / 0.7, abs=1e-3)
    # one clip of 10 s in 12: M = 10, more than 1.7 x of C / 2 already: no start-up can reach the goal
    assert for_goal(parts(), 17.0, 2)["fixed_s_max"] < 0


def test_quiet_means_a_low_load_before_and_few_other_processes_during() -> None:
    assert is_quiet(0.4, 0.1, 2)
    assert not is_quiet(1.5, 0.0, 2)  # the load average before was above 0.5 per core
    assert not is_quiet(0.2, 0.5, 2)  # other processes used a quarter of the cores meanwhile
    assert is_quiet(0.9, None, 2)  # no /proc/stat: the load average alone
    row = open_window().close()
    assert set(row) == {"load_before", "load_after", "others_cores", "quiet"}


_GRANDCHILD = """
import subprocess, sys, time
if sys.argv[1:] == ["leaf"]:
    while time.process_time() < 0.3:  # 0.3 s of CPU, however loaded the machine is
        pass
    print("done", flush=True)
    time.sleep(30)
else:  # the middle process neither exits nor reaps its child while the test reads (as a forkserver)
    leaf = subprocess.Popen([sys.executable, __file__, "leaf"], stdout=sys.stdout)
    leaf.wait()
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc is Linux's")
def test_a_live_grandchilds_cpu_counts_as_this_measurements_own(tmp_path: Path) -> None:
    # The batch's workers are forked by a forkserver, which reaps them: getrusage(RUSAGE_CHILDREN) never sees their
    # CPU, so without the /proc walk the workers' own work was counted as "other processes".
    script = tmp_path / "burn.py"
    script.write_text(_GRANDCHILD)
    before = _load._own_seconds()
    middle = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        assert middle.stdout is not None and middle.stdout.readline().strip() == "done"
        assert _load._own_seconds() - before >= 0.28
    finally:
        for child in _children(middle.pid):
            os.kill(child, signal.SIGKILL)
        middle.kill()
        middle.wait()


def _children(pid: int) -> list[int]:
    return [int(p.parent.name) for p in Path("/proc").glob("[0-9]*/stat")
            if _ppid(p) == pid]


def _ppid(stat: Path) -> int | None:
    try:
        text = stat.read_text()
    except OSError:
        return None
    return int(text[text.rindex(")") + 2:].split()[1])


def test_settle_waits_for_the_load_average_to_fall_under_the_quiet_threshold(monkeypatch) -> None:
    """benchmarks._load.settle: polls the 1-minute load until it is at most QUIET_PER_CORE per core, at most max_s."""
    threshold = _load.QUIET_PER_CORE * _load.cores()
    loads = iter([threshold + 2.0, threshold + 0.5, threshold - 0.1])
    monkeypatch.setattr(_load.os, "getloadavg", lambda: (next(loads), 0.0, 0.0))
    sleeps: list[float] = []
    monkeypatch.setattr(_load.time, "sleep", sleeps.append)
    _load.settle(max_s=60.0, poll_s=2.0)
    assert sleeps == [2.0, 2.0]  # two polls over the threshold, then it returns
    monkeypatch.setattr(_load.os, "getloadavg", lambda: (threshold + 5.0, 0.0, 0.0))
    sleeps.clear()
    assert _load.settle(max_s=0.0) < 1.0 and sleeps == []  # never past max_s
