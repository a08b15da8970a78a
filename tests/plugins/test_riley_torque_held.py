"""Riley's ``relief_held_search`` (plugins/riley/torque.py, issues #25, #19): the torque relief's re-solves run with
the held-row line search, so a re-solve never takes a held sole further from its pin than the frame's own solve left
it, or than ``relief_held_tolerance``. A real window of the karate clip on G1 (frames 4600-4700 at time scale 90.9,
near the scale its search finds): the relief solves 21-27 of its frames again; without the line search 11 of those
re-solves take a held sole 1 mm and more off (up to 232 mm), with it (2e-4 m tolerance) none does, and with G1's
defaults (robot.toml: 5, 0.2 m) none ends one further than 0.2 m (125 mm at most). The window's floor targets
outside the human's stance are held (``hold_floor_targets``, riley's rule until 440eb00): those are the held soles
the re-solves let go."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

import plugins.riley
from pipeline.artifacts import Motion, RobotTrajectory
from pipeline.errors import ConfigError, DataError
from pipeline.robot import load_robot
from pipeline.robot.ik.tasks import FramePosition
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter, robot_option
from plugins.riley.torque import TorqueRelief

from ..conftest import clip
from ..robot._edited import edited_robot_folder
from .test_riley_retarget import ingest

Run = tuple[RobotTrajectory, np.ndarray]
TOLERANCE = 2e-4
"""[m] :data:`pipeline.robot.ik.held_search.TOLERANCE`: a held sole this close to its pin is held."""


class _Recorded(TorqueRelief):
    """The relief itself, each re-solved frame's held-sole violations (largest distance of a held sole from its pin)
    before and after its re-solve recorded in ``log`` (frame, before, after)."""

    log: list[tuple[int, float, float]]

    def relieve(self, t: int, q: np.ndarray) -> np.ndarray:
        before = self._off(q)
        out = super().relieve(t, q)
        if out is not q:
            self.log.append((t, before, self._off(out)))
        return out

    def _off(self, q: np.ndarray) -> float:
        ik = self._ik
        held = [task for task in ik.tasks if task.hard and type(task) is FramePosition]
        ik.kin.update(q)
        return max((float(np.linalg.norm(task.target - ik.kin.translation(task.frame))) for task in held), default=0.0)


def _window() -> Motion:
    motion = ingest(clip("cmu_135_02_karate_empi.c3d"))
    return dataclasses.replace(motion, markers=motion.markers[4600:4700], valid=motion.valid[4600:4700])


def _retarget(monkeypatch: pytest.MonkeyPatch, motion: Motion, robot: str = "g1", **cfg: Any) -> Run:
    log: list[tuple[int, float, float]] = []
    monkeypatch.setattr(_Recorded, "log", log, raising=False)
    monkeypatch.setattr(plugins.riley, "TorqueRelief", _Recorded)
    ctx = StageContext(robot_name=robot, show_progress=False)
    cfg = {"hold_floor_targets": True, **cfg}  # the window's floor targets held, as riley did until 440eb00
    traj = RileyRetargeter(RileyConfig(plot=False, time_scale=90.9, torque_relief="on", **cfg)).retarget(motion, ctx)
    return traj, np.array(log, dtype=float).reshape(-1, 3)


Runs = tuple[RobotTrajectory, Run, Run, Run]


@pytest.fixture(scope="module")
def runs() -> Runs:
    """The window without the relief; with it (``relief_held_search`` 0); with it and the line search (5, tolerance
    2e-4 m); at G1's defaults ("auto": robot.toml's 5 and 0.2 m)."""
    motion = _window()
    with pytest.MonkeyPatch.context() as mp:
        ctx = StageContext(robot_name="g1", show_progress=False)
        plain = RileyRetargeter(RileyConfig(plot=False, time_scale=90.9, torque_relief="off",
                                            hold_floor_targets=True)).retarget(motion, ctx)
        return (plain, _retarget(mp, motion, relief_held_search=0),
                _retarget(mp, motion, relief_held_search=5, relief_held_tolerance=TOLERANCE), _retarget(mp, motion))


def _worsened(log: np.ndarray, tolerance: float = TOLERANCE) -> np.ndarray:
    """Per re-solved frame: how much further than before (or than ``tolerance``) its held soles end from their pins."""
    return log[:, 2] - np.maximum(log[:, 1], tolerance)


def test_without_the_line_search_the_reliefs_re_solves_let_held_soles_go(runs: Runs) -> None:
    plain, (relieved, log), _, _ = runs
    assert plain.report["held_soles"]["max_off_mm"] < 1.0  # the frames' own solves hold them here
    assert len(log) == relieved.report["torque_relief"]["frames"] > 10
    assert (_worsened(log) > 1e-3).sum() >= 5 and _worsened(log).max() > 0.1  # measured 11 frames, 232 mm
    assert _worsened(log, 0.2).max() > 0.0  # further than G1's tolerance too
    assert relieved.report["held_soles"]["max_off_mm"] > 100.0  # measured 251 mm


def test_with_the_line_search_the_reliefs_re_solves_keep_held_soles_held(runs: Runs) -> None:
    _, _, (relieved, log), _ = runs
    report = relieved.report
    assert len(log) == report["torque_relief"]["frames"] > 10
    assert _worsened(log).max() <= 1e-6  # measured 0: no re-solve moves a held sole off
    assert report["held_soles"]["max_off_mm"] < 5.0  # measured 2.3 mm (a frame's own solve)
    assert report["torque_relief"]["still_over_frames"] == 0
    assert report["joint_limit_violations"] == 0 and report["penetration_max_mm"] <= 2.0


def test_relief_held_search_is_a_whole_number_or_auto() -> None:
    from pipeline.robot.ik.held_search import TOLERANCE as IK_TOLERANCE

    assert RileyConfig().relief_held_search == "auto"
    for bad in (-1, 2.5, True, "yes"):
        with pytest.raises(ConfigError, match="relief_held_search"):
            RileyConfig(relief_held_search=bad)  # type: ignore[arg-type]
    assert RileyConfig().relief_held_tolerance == "auto"
    assert robot_option(load_robot("hoap2"), "relief_held_tolerance", "auto", IK_TOLERANCE) == IK_TOLERANCE == TOLERANCE
    with pytest.raises(ConfigError, match="relief_held_tolerance"):
        RileyConfig(relief_held_tolerance=-0.1)


def test_g1s_defaults_bound_the_reliefs_re_solves_by_its_tolerance(runs: Runs) -> None:
    """G1's robot.toml [retarget] states relief_held_search = 5 and relief_held_tolerance = 0.2 ("auto" reads them;
    HOAP-2 states neither): a re-solve may leave a held sole up to 0.2 m off, never further (with 2e-4 m G1's jump
    twist is found at 53.7 instead of 34.9; docs/results/relief_held_search_347f94d.md)."""
    _, (plain, _), _, (relieved, log) = runs
    g1, hoap2 = load_robot("g1"), load_robot("hoap2")
    assert robot_option(g1, "relief_held_search", "auto") == 5
    assert robot_option(g1, "relief_held_tolerance", "auto") == 0.2
    assert robot_option(hoap2, "relief_held_search", "auto") == 0
    assert len(log) == relieved.report["torque_relief"]["frames"] > 10
    assert _worsened(log, 0.2).max() <= 1e-6 and _worsened(log).max() > 1e-3  # measured up to 125 mm
    assert relieved.report["held_soles"]["max_off_mm"] < 200.0  # measured 131 mm (251 without the line search)
    assert not np.array_equal(relieved.joint_pos, plain.joint_pos)


def test_a_robot_tomls_value_must_be_a_whole_number(tmp_path: Any, monkeypatch: pytest.MonkeyPatch) -> None:
    bad = edited_robot_folder(tmp_path, "g1", "relief_held_search = 5 ", "relief_held_search = 2.5 ")
    with pytest.raises(DataError, match=r"robot.toml: \[retarget\] relief_held_search = 2.5 must be a whole number"):
        _retarget(monkeypatch, _window(), robot=str(bad))
