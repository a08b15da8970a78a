"""Riley retargeting against pipeline.robot.feasibility (the definition the hardware preflight checks), the
floor from the data, hard sole corners and the report's figures (issue #19). Real clips from the repository."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from pipeline.artifacts import RobotTrajectory
from pipeline.control.support import sole_corners
from pipeline.errors import ConfigError, InputError
from pipeline.robot import feasibility, load_robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip
from .test_riley_retarget import ingest

ROBOT = load_robot("hoap2")


def _short(name: str, frames: int, start: int = 0):
    motion = ingest(clip(name))
    return dataclasses.replace(motion, markers=motion.markers[start:start + frames],
                               valid=motion.valid[start:start + frames])


def _retarget(motion, **cfg) -> RobotTrajectory:
    return RileyRetargeter(RileyConfig(plot=False, **cfg)).retarget(motion, StageContext(show_progress=False))


def _qs(traj: RobotTrajectory) -> np.ndarray:
    return feasibility.configurations(ROBOT, traj.base_pos, traj.base_quat, traj.joint_pos)


def _lowest_corner(traj: RobotTrajectory) -> float:
    import pinocchio as pin

    data = ROBOT.model.createData()
    fids = [ROBOT.frame_id(ROBOT.keypoint_frame(f"{s}_foot")) for s in ("left", "right")]
    low = np.inf
    for q in _qs(traj):
        pin.framesForwardKinematics(ROBOT.model, data, q)
        for f in fids:
            corners = sole_corners(data.oMf[f].translation, data.oMf[f].rotation, ROBOT.description.feet.sole_size)
            low = min(low, float(corners[:, 2].min()))
    return low


@pytest.fixture(scope="module")
def jump():
    """A fast CMU jump (take-off and landing): the joint bounds bind, the soles must still not sink."""
    return _retarget(_short("cmu_85_02_jumptwist.c3d", 360, 360))


def test_no_sole_corner_below_the_floor_in_a_fast_clip(jump):
    assert _lowest_corner(jump) >= -1e-9
    assert jump.report["penetration_max_mm"] <= 1e-6
    assert jump.report["joint_limit_violations"] == 0


def test_output_plans_below_the_velocity_limit_so_the_shared_check_passes(jump):
    limit = ROBOT.description.velocity_limit
    vel = np.abs(feasibility.joint_velocities(jump.joint_pos, jump.rate))
    assert vel.max() <= feasibility.planning_velocity(limit) + 1e-9
    assert feasibility.check_velocity(jump.joint_pos, jump.rate, limit, ROBOT.joint_names) is None
    # the same trajectory against a limit just under its peak is refused, naming the frame and the joint
    bad = feasibility.check_velocity(jump.joint_pos, jump.rate, 0.9 * vel.max(), ROBOT.joint_names)
    assert bad is not None and bad.check == "velocity" and "rad/s" in bad.message()


def test_reported_time_scale_is_the_one_that_passes_the_feasibility_checks():
    motion = _short("cmu_basketball_dribble_shoot.c3d", 240)
    first = _retarget(motion)
    need = first.report["time_scale_needed"]
    assert need == pytest.approx(max(first.report["time_scale_needed_by"].values()))
    v_lim, e_lim = ROBOT.description.velocity_limit, ROBOT.description.effort_limit
    # the output itself, retimed by the reported factor, passes; 10 % less does not
    retimed = need * 1.001
    assert feasibility.check(ROBOT, _qs(first), first.rate / retimed, v_lim, e_lim) is None
    if need > 1.0:
        assert first.report["feasible"] is False
        assert feasibility.check(ROBOT, _qs(first), first.rate / (0.9 * need), v_lim, e_lim) is not None
        # retargeted at the reported time scale (rounded up), a new output (plugins/riley/retime.py), the clip needs
        # about as much (measured 2.82, then 2.92 at 2.9); once more at that need rounded up it is feasible, and says so
        slow = _retarget(motion, time_scale=float(np.ceil(need * 10) / 10))
        assert slow.rate == pytest.approx(motion.rate / slow.report["time_scale"])
        assert slow.report["time_scale_needed"] <= 1.05 * slow.report["time_scale"]
        if not slow.report["feasible"]:
            slow = _retarget(motion, time_scale=float(np.ceil(slow.report["time_scale_needed"] * 10) / 10))
        assert feasibility.check(ROBOT, _qs(slow), slow.rate, v_lim, e_lim) is None
        assert slow.report["feasible"] is True
        assert slow.report["time_scale_needed"] <= slow.report["time_scale"]


def test_time_scale_needed_matches_a_direct_check_of_the_retimed_torques():
    traj = _retarget(_short("cmu_12_01_walk.bvh", 200))
    qs = _qs(traj)
    need = feasibility.time_scale_needed(ROBOT, qs, traj.rate, 5.0, 9.0)
    tau = feasibility.actuated_torques(ROBOT, qs, traj.rate / need["torque"])
    assert np.abs(tau).max() == pytest.approx(9.0, rel=1e-3) or need["torque"] < 1.0


def test_speed_goes_to_the_extras_not_the_artifact(tmp_path):
    motion = _short("cmu_12_01_walk.bvh", 40)
    traj = RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(show_progress=False,
                                                                                   extras_dir=tmp_path))
    speed = json.loads((tmp_path / "retarget_speed.json").read_text())
    assert speed["frames"] == traj.n_frames and speed["frames_per_s"] > 0
    assert "frames_per_s" not in traj.report


def test_time_scale_is_validated():
    for bad in (0.05, -1.0, float("nan"), 101.0):
        with pytest.raises(ConfigError, match="time_scale"):
            RileyConfig(time_scale=bad)
    assert RileyConfig(time_scale=0.0).time_scale == 0.0  # 0: search a feasible one


def test_floor_height_comes_from_the_stance_feet():
    motion = _short("cmu_12_01_walk.bvh", 240)
    base = _retarget(motion).report["floor_height_m"]
    lifted = dataclasses.replace(motion, markers=motion.markers + np.array([0.0, 0.0, 0.05]))
    report = _retarget(lifted).report
    assert report["floor_height_m"] == pytest.approx(base + 0.05, abs=1e-6)
    assert report["penetration_max_mm"] <= 2.0


def test_report_gives_speed_and_limit_shares(jump):
    report = jump.report
    shares = report["joint_limit_share"]
    at = (jump.joint_pos <= ROBOT.lower + 1e-6) | (jump.joint_pos >= ROBOT.upper - 1e-6)
    for j, name in enumerate(ROBOT.joint_names):
        assert shares.get(name, 0.0) == pytest.approx(float(at[:, j].mean()))
    assert report["frames_at_a_limit_share"] == pytest.approx(float(at.any(axis=1).mean()))
    assert set(report["joint_limit_side"]) == set(shares)
    for name, side in report["joint_limit_side"].items():
        j = ROBOT.joint_names.index(name)
        low, high = bool(np.any(jump.joint_pos[:, j] <= ROBOT.lower[j] + 1e-6)), \
            bool(np.any(jump.joint_pos[:, j] >= ROBOT.upper[j] - 1e-6))
        assert side == {(True, False): "lower", (False, True): "upper", (True, True): "both"}[(low, high)]


def test_a_clip_short_of_the_rms_target_names_the_keypoints_and_why():
    report = _retarget(_short("cmu_135_02_karate_empi.c3d", 600, 1200)).report
    assert report["keypoint_rms_m"] > 0.015  # fast strikes: HOAP-2's joints cannot follow at this speed
    missed = sorted((v, k) for k, v in report["keypoint_rms_by_name_m"].items() if v > 0.015)[::-1][:5]
    named = [n for n in report["notes"] if "is not reached" in n]
    assert [n.split(" ")[0] for n in named] == [k for _, k in missed]
    assert all("velocity bound" in n and "position limit" in n for n in named)


SHARED = {
    "basketball": ("cmu_basketball_dribble_shoot.c3d", 0, None),
    "pig_walk": ("btk_pig_fullbody_walk.c3d", 0, None),
    "bvh_walk": ("cmu_12_01_walk.bvh", 0, None),
    "squat": ("addbiomech_subject4_squats1.trc", 0, None),
    "karate": ("cmu_135_02_karate_empi.c3d", 1200, 600),
    "jumptwist": ("cmu_85_02_jumptwist.c3d", 300, 400),
    "breakdance": ("cmu_85_12_breakdance_sequence.c3d", 600, 600),
}


# the fast clips on a stretch of their fastest motion, to keep the suite short
@pytest.mark.parametrize("name", list(SHARED))
def test_every_shared_clip_passes_the_preflight_at_the_time_scale_it_reports(name):
    """time_scale = 0 retargets again at the reported need until the output passes (a retarget at a new time scale
    is a new output, whose need may differ), then bisects below it and keeps the lowest passing output: the result
    passes the hardware preflight's velocity and torque checks at its own rate, the time scale it reports, and stays
    within the floor and joint limits."""
    from pipeline.bridge.preflight import Limits, preflight

    file, start, frames = SHARED[name]
    motion = ingest(clip(file)) if frames is None else _short(file, frames, start)
    found = _retarget(motion, time_scale=0.0)
    report = found.report
    search = report["time_scale_search"]
    assert search[0]["time_scale"] == 1.0
    # the output kept is the lowest-scale passing try (plugins/riley/retime.py's bisection after the first pass)
    passing = [t["time_scale"] for t in search if t["feasible"] is True]
    assert passing and report["time_scale"] == min(passing) == report["time_scale_bracket"][1]
    first = next(i for i, t in enumerate(search) if t["feasible"] is True)
    assert all(t["feasible"] is False for t in search[:first])
    assert found.rate == pytest.approx(motion.rate / report["time_scale"])
    assert report["time_scale_needed"] <= report["time_scale"] + 1e-9
    limits = Limits(velocity=ROBOT.velocity_limits, effort=ROBOT.effort_limits, check_zmp=False)
    checked = preflight(found, ROBOT, limits)
    assert checked.max_velocity <= ROBOT.description.velocity_limit
    assert checked.max_torque <= ROBOT.description.effort_limit
    assert report["penetration_max_mm"] <= 2.0 and report["joint_limit_violations"] == 0
    if report["time_scale"] > 1.0:  # the same output at the clip's own speed is refused
        with pytest.raises(InputError):
            preflight(dataclasses.replace(found, rate=motion.rate), ROBOT, limits)


def test_the_hardware_preflight_agrees_with_the_shared_definition():
    """The preflight checks through pipeline.robot.feasibility, the definition the retargeter plans to: the same
    torques, and the retargeter's output retimed by its reported time scale accepted (refused at the clip's speed)."""
    from pipeline.bridge.preflight import Limits, actuated_torques, preflight

    traj = _retarget(_short("cmu_basketball_dribble_shoot.c3d", 200))
    ours = feasibility.actuated_torques(ROBOT, _qs(traj), traj.rate)
    assert np.abs(actuated_torques(traj, ROBOT) - ours).max() < 1e-9
    limits = Limits(velocity=ROBOT.description.velocity_limit, effort=ROBOT.description.effort_limit,
                    check_zmp=False)
    slow = dataclasses.replace(traj, rate=traj.rate / (traj.report["time_scale_needed"] * 1.001))
    report = preflight(slow, ROBOT, limits)
    assert report.max_velocity <= limits.velocity and report.max_torque <= limits.effort
    if traj.report["time_scale_needed"] > 1.0:
        with pytest.raises(InputError):
            preflight(traj, ROBOT, limits)


def test_a_pose_too_heavy_to_hold_is_named_and_the_search_stops():
    """Breakdance floor work retargeted without the torque relief (tests/plugins/test_riley_torque.py: with it, the
    stretch is feasible): poses whose static torques (held still on the soles) exceed HOAP-2's limit make every time
    scale infeasible; the report names the frames and the joint, and time_scale = 0 tries once."""
    motion = _short("cmu_85_12_breakdance_sequence.c3d", 150, 2940)
    found = _retarget(motion, time_scale=0.0, torque_relief="off")
    report = found.report
    assert report["time_scale_needed"] == float("inf") and report["feasible"] is False
    assert len(report["time_scale_search"]) == 1
    why = report["time_scale_unreachable"]
    _, still = feasibility.torques(ROBOT, _qs(found), found.rate)
    over = (np.abs(still) > ROBOT.effort_limits).any(axis=1)
    assert why["frames"] == int(over.sum()) > 0 and why["ranges"][0][0] == int(np.argmax(over))
    j = ROBOT.joint_names.index(why["joint"])
    assert why["torque_nm"] == pytest.approx(abs(still[why["worst_frame"], j])) and why["torque_nm"] > why["limit_nm"]
    # the diagnosis: frames over per joint and the support they are in
    per_joint = (np.abs(still) > ROBOT.effort_limits).sum(axis=0)
    assert why["joints"] == {ROBOT.joint_names[k]: int(per_joint[k]) for k in np.flatnonzero(per_joint)}
    assert sum(why["support"].values()) == why["frames"] and set(why["support"]) <= {
        "single (left)", "single (right)", "double", "none"}
    assert "frames over per joint" in why["note"] and "support" in why["note"]
    assert any(n.startswith("no time scale makes the output feasible") for n in report["notes"])
    searched = "time_scale = 0 found no feasible time scale: no time scale helps"
    assert any(n.startswith(searched) for n in report["notes"])


def test_the_quality_audit_reads_its_options_as_typed_values():
    """benchmarks/retarget_quality.py NAME=VALUE arguments: TOML values coerced to riley's option types (before:
    passed on as strings), a bad key or value one ConfigError naming it."""
    from benchmarks.retarget_quality import parse_options

    assert parse_options(["touchdown_time=0.05", "marker_set=cmu41", "lock_stance=false", "iterations=3",
                          "robot_name=g1"]) == {"touchdown_time": 0.05, "marker_set": "cmu41", "lock_stance": False,
                                                "iterations": 3, "robot_name": "g1"}
    with pytest.raises(ConfigError, match="did you mean 'touchdown_time'"):
        parse_options(["touchdwn_time=0.05"])
    with pytest.raises(ConfigError, match="touchdown_time must be float, got str"):
        parse_options(["touchdown_time=fast"])
