"""Riley's per-frame overhead removed without changing a digit (issue #24): each vectorised helper against the
per-frame code it replaced, on a short retarget. (Whole retargets were compared with the code before the change,
bit for bit on every repository clip, when it was made (837c505); a digest of one is not a test: it holds on one
machine's BLAS and compiler only.)"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from pipeline.control.support import sole_corners
from pipeline.robot import feasibility, load_robot
from pipeline.stages import StageContext
from plugins.riley import RileyConfig, RileyRetargeter
from plugins.riley.quality import lowest_corners
from plugins.riley.touchdown import TouchdownBlend

from ..conftest import clip
from .test_riley_retarget import ingest

FRAMES = 240
"""The karate clip's first frames: a short retarget (seconds)."""

@pytest.fixture(scope="module")
def short_karate():
    motion = ingest(clip("cmu_135_02_karate_empi.c3d"))
    motion = dataclasses.replace(motion, markers=motion.markers[:FRAMES], valid=motion.valid[:FRAMES])
    return RileyRetargeter(RileyConfig(plot=False)).retarget(motion, StageContext(robot_name="hoap2"))


def test_lowest_corners_equal_the_per_frame_sole_corners(short_karate):
    robot = load_robot("hoap2")
    feet = [robot.keypoint_frame("left_foot"), robot.keypoint_frame("right_foot")]
    traj = short_karate
    pos, rot = np.empty((2, FRAMES, 3)), np.empty((2, FRAMES, 3, 3))
    for t in range(FRAMES):
        q = robot.q(traj.base_pos[t], traj.base_quat[t], traj.joint_pos[t])
        for s, f in enumerate(feet):
            pos[s, t], rot[s, t] = robot.frame_placement(f, q)
    size = robot.description.feet.sole_size
    old = np.array([[sole_corners(pos[s, t], rot[s, t], size)[:, 2].min() for t in range(FRAMES)] for s in range(2)])
    new = lowest_corners(pos, rot, size)
    assert np.ptp(old) > 1e-3  # the soles move: not a constant compared with itself
    assert np.array_equal(new, old)


def _old_torques(robot, qs, rate):
    """HEAD's :func:`pipeline.robot.feasibility.torques` loop: the sole frames looked up in every frame."""
    model, data = robot.model, robot.model.createData()
    n = len(qs)
    d = np.array([pin.difference(model, qs[k], qs[k + 1]) for k in range(n - 1)]) * rate
    v = np.concatenate([d[:1], (d[:-1] + d[1:]) / 2, d[-1:]])
    acc = np.concatenate([np.zeros((1, robot.nv)), np.diff(d, axis=0) * rate, np.zeros((1, robot.nv))])
    out, still = np.zeros((n, robot.n)), np.zeros((n, robot.n))
    for k, q in enumerate(qs):
        tau = np.array(pin.rnea(model, data, q, v[k], acc[k]))
        grav = np.array(pin.computeGeneralizedGravity(model, data, q))
        held = feasibility.contact_torques(robot, data, q, np.stack((tau, grav), axis=1))
        out[k], still[k] = held[:, 0], held[:, 1]
    return out, still


def test_torques_equal_the_per_frame_lookup(short_karate):
    robot = load_robot("hoap2")
    traj = short_karate
    qs = feasibility.configurations(robot, traj.base_pos, traj.base_quat, traj.joint_pos)
    old, new = _old_torques(robot, qs, traj.rate), feasibility.torques(robot, qs, traj.rate)
    assert np.abs(old[0]).max() > 1.0  # real torques, not zeros
    assert np.array_equal(new[0], old[0]) and np.array_equal(new[1], old[1])


class _OldBlend(TouchdownBlend):
    """HEAD's :meth:`TouchdownBlend.lead`: the onset and the leading soles tested in every frame."""

    def lead(self, t, locked, now):
        if self.onset[t].any():
            pos, rot = now()
            for s in np.flatnonzero(self.onset[t]).tolist():
                self._from[s] = (t, np.array(pos[s], dtype=float), np.array(rot[s], dtype=float))
        if all(f is None for f in self._from):
            return locked
        out_p, out_r = np.array(locked[0], dtype=float), np.array(locked[1], dtype=float)
        for s, start in enumerate(self._from):
            if start is None:
                continue
            t0, p0, r0 = start
            a = (t - t0 + 1) / (self.frames + 1)
            if a >= 1.0 or not self.grounded[t, s]:
                self._from[s] = None
                continue
            a = a * a * (3 - 2 * a)
            out_p[s] = (1 - a) * p0 + a * out_p[s]
            out_r[s] = r0 @ pin.exp3(a * pin.log3(r0.T @ out_r[s]))
        return out_p, out_r


def test_touchdown_lead_equals_the_per_frame_tests():
    rng = np.random.default_rng(24)
    grounded = np.repeat(rng.random((40, 2)) < 0.6, 3, axis=0)  # stance runs of 3+ frames, onsets in both soles
    poses = [(rng.normal(size=(2, 3)), np.array([pin.exp3(rng.normal(size=3)) for _ in range(2)]))
             for _ in range(len(grounded))]
    new, old = TouchdownBlend(grounded, 5), _OldBlend(grounded, 5)
    led = 0
    for t in range(len(grounded)):
        a = new.lead(t, poses[t], lambda t=t: poses[t - 1])
        b = old.lead(t, poses[t], lambda t=t: poses[t - 1])
        assert (a is poses[t]) == (b is poses[t])
        led += a is not poses[t]
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert led > 10
