"""The footstep plan's toe-out (issue #25): the soles' yaw about the walking direction, kept or turned along the walk.

The shared PiG walk retargeted to G1 puts the soles 18-26 degrees out from the walking direction (the BVH walk: 7-8).
G1's sole is 6 cm wide, so the plan's multibody ZMP, which swings 10 cm fore and aft in single support (the swing
leg's momentum), leaves the sole across its narrow side, and the swing ankle roll meets its limit; with the soles
along the walk the same plan's ZMP stays inside (models/g1/README.md, "Footstep walking").
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.errors import InputError
from pipeline.planning.footstep_auto import FEASIBLE, plan_walk, zmp_inside
from pipeline.planning.footstep_plan import plan_footsteps, turn_steps
from pipeline.planning.footsteps import Footstep
from pipeline.robot import load_robot
from pipeline.stages import StageContext
from plugins.c3d_ingest import C3dIngester
from plugins.riley import RileyConfig, RileyRetargeter

from ..conftest import clip


def _steps(heading: float, toe: float, turns: int = 0) -> list[Footstep]:
    """Four footsteps walking along ``heading``, the left sole ``toe`` out to the left, the right to the right."""
    d, n = np.array([np.cos(heading), np.sin(heading)]), np.array([-np.sin(heading), np.cos(heading)])
    out = []
    for k in range(4):
        side = k % 2
        p = 0.2 * k * d + (0.1 if side == 0 else -0.1) * n
        yaw = heading + (toe if side == 0 else -toe) + 2 * np.pi * turns
        out.append(Footstep(side=side, x=float(p[0]), y=float(p[1]), yaw=float(yaw), start=k * 0.5, end=k * 0.5 + 0.4))
    return out


@pytest.mark.parametrize("heading", [0.0, 1.2, -2.9])
def test_turn_steps_scales_each_sole_s_yaw_about_the_walking_direction(heading):
    steps = _steps(heading, 0.3, turns=1)  # unwrapped yaws a full turn away: the toe-out is still 0.3
    assert turn_steps(steps, 1.0) == steps
    for scale in (0.0, 0.5):
        turned = turn_steps(steps, scale)
        toe = [np.angle(np.exp(1j * (f.yaw - heading))) for f in turned]
        assert toe == pytest.approx([0.3 * scale, -0.3 * scale, 0.3 * scale, -0.3 * scale])
        assert [(f.x, f.y, f.start, f.end, f.side) for f in turned] == [(f.x, f.y, f.start, f.end, f.side)
                                                                        for f in steps]
        assert [f.yaw - g.yaw for f, g in zip(turned, steps, strict=True)] == pytest.approx(
            [-0.3 * (1 - scale), 0.3 * (1 - scale)] * 2)  # turned from its own (unwrapped) yaw, no turn added


@pytest.fixture(scope="module")
def pig():
    motion = C3dIngester(C3dIngester.Config(plot=False)).read(clip("btk_pig_fullbody_walk.c3d"), StageContext())
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="g1", show_progress=False))


def test_g1_s_pig_walk_plan_keeps_its_zmp_on_the_sole_with_the_soles_along_the_walk(pig):
    g1 = load_robot("g1")
    kept, straight = (plan_footsteps(g1, pig, None, step_scale=0.5, upper_body="hold", toe_out=t) for t in (1.0, 0.0))
    shares = [zmp_inside(g1, p) for p in (kept, straight)]
    print(f"\nG1 PiG walk, step_scale 0.5, upper body held: multibody ZMP inside the stance sole in {shares[0]:.2f} of "
          f"the single-support frames with the demonstration's toe-out, {shares[1]:.2f} with the soles along the walk; "
          f"frames at a leg limit {kept.stats['ik_frames_at_leg_limit']} / {straight.stats['ik_frames_at_leg_limit']}")
    assert shares[0] < 0.6 and shares[1] > 0.8  # measured 0.49 and 0.87
    assert kept.stats["ik_frames_at_leg_limit"] > 10 and straight.stats["ik_frames_at_leg_limit"] == 0  # 33 and 0
    assert straight.stats["ik_com_error_max_m"] < 1e-4 < kept.stats["ik_com_error_max_m"]  # measured 13.5 mm
    assert kept.stats["toe_out"] == 1.0 and straight.stats["toe_out"] == 0.0


def test_auto_turns_the_soles_along_the_walk_only_when_no_plan_with_the_toe_out_passes(pig):
    """Turned along the walk at the step scale the first search chose (0.3, share 0.77 with the toe-out), the plan
    is inside throughout; the step scale is not raised (up to 0.45 passes the check, but G1 walks there on a knife
    edge: pipeline/planning/footstep_auto.py)."""
    g1 = load_robot("g1")
    plan = plan_walk(g1, pig, None, lead_in=0.5)
    s = plan.stats
    assert all(t[2] < FEASIBLE for t in s["auto_tried"])  # the demonstration's toe-out: none passes (0.14 ... 0.77)
    assert s["toe_out"] == 0.0 and s["plan_zmp_inside_fraction"] >= FEASIBLE  # along the walk: measured 1.00
    assert s["upper_body_scale"] == 0.0 and s["step_scale"] == 0.3
    assert [t[:2] for t in s["auto_tried_toe_out_0"]] == [[b, 0.3] for b in (1.0, 0.75, 0.5, 0.25, 0.0)]
    fixed = plan_walk(g1, pig, None, lead_in=0.5, step_scale=0.3, upper_body="hold", toe_out=1.0)
    assert fixed.stats["toe_out"] == 1.0 and "auto_tried_toe_out_0" not in fixed.stats
    with pytest.raises(InputError, match=r"toe_out = 1\.5 must be in \[0, 1\]"):
        plan_footsteps(g1, pig, None, toe_out=1.5)
