"""A walk regenerated from footsteps: timing, flat-sole foot trajectories and the reference ZMP.

Interpretations, each a choice made here:

* Time: the demonstration's footstep times are scaled by ``time_scale`` and shifted by ``lead_in`` [s]; the
  plan lasts ``lead_in + time_scale · T_demo + lead_in``. A sole's first footstep reaches back to the plan's
  start and its last one forward to its end (a foot in the air when the clip starts stands at its first
  footstep before it; one in the air at the end at its last).
* Double support: between one sole's touch-down and the other's next lift-off (touch-down order) at least
  ``min_double_support`` [s]; a shorter one (or a flight phase, which a retargeted walk can have) is widened
  symmetrically about its midpoint, the time taken from the swings on either side.
* Swing: from the lift-off footstep to the next one of the same sole; horizontal position and yaw follow a
  quintic ``10s³ − 15s⁴ + 6s⁵`` of the swing phase ``s`` (zero velocity and acceleration at both ends), the
  height ``clearance · 64 s³ (1 − s)³`` (peak ``clearance`` mid-swing, touching down with zero velocity and
  acceleration); the sole stays flat (roll = pitch = 0), except with ``toe_off`` > 0 [rad]: once the
  reference ZMP is ``TOE_MARGIN`` ahead of a stance sole's toe edge (the heel carries no load), that sole
  turns about its toe edge until lift-off (heel up, pitch rising by the same quintic to ``toe_off``, or
  less where that would turn it faster than ``TOE_RATE``), and
  its swing starts from that pose, its height and pitch blended back to the bump and to flat by the quintic.
* Reference ZMP: in single support at the stance sole's centre; in double support linear in time from the
  ZMP at the end of the preceding single support to that at the start of the next; for the first and the
  last ``rest`` [s] of the plan at the midpoint of the two soles (the CoM starts and ends at rest there).
"""

from __future__ import annotations

import dataclasses
import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from pipeline.errors import InputError
from pipeline.planning.footsteps import Footstep

Vec = NDArray[np.float64]

TOE_MARGIN = 0.01  # [m] the reference ZMP this far ahead of the toe edge lets the heel rise
TOE_RATE = 6.0  # [rad/s] the heel rises no faster (a short toe-off turns the sole less than toe_off)


@dataclass(frozen=True)
class Gait:
    time: Vec
    """(T,) [s] plan sample times."""
    sole_pos: Vec
    """(T, 2, 3) [m] left and right sole positions."""
    sole_yaw: Vec
    """(T, 2) [rad] sole headings."""
    sole_pitch: Vec
    """(T, 2) [rad] sole pitch (heel up > 0; only in toe-off and the swing after it)."""
    contacts: NDArray[np.bool_]
    """(T, 2) sole on the ground (in stance)."""
    zmp: Vec
    """(T, 2) [m] reference ZMP."""
    footsteps: tuple[Footstep, ...]
    """The retimed footsteps (plan time)."""


def retime(steps: list[Footstep], time_scale: float, lead_in: float, duration: float,
           min_double_support: float) -> list[Footstep]:
    """``steps`` in plan time (see the module docstring); ``duration`` [s] is the demonstration's length."""
    out = [dataclasses.replace(f, start=lead_in + time_scale * f.start, end=lead_in + time_scale * f.end)
           for f in steps]
    total = 2 * lead_in + time_scale * duration
    for side in (0, 1):
        idx = [k for k, f in enumerate(out) if f.side == side]
        out[idx[0]] = dataclasses.replace(out[idx[0]], start=0.0)
        out[idx[-1]] = dataclasses.replace(out[idx[-1]], end=total)
    order = sorted(range(len(out)), key=lambda k: out[k].start)
    for a, b in itertools.pairwise(order):
        prev, new = out[a], out[b]
        if prev.side == new.side or new.start == 0.0:
            continue
        if prev.end - new.start < min_double_support:
            mid = (prev.end + new.start) / 2
            out[a] = dataclasses.replace(prev, end=mid + min_double_support / 2)
            out[b] = dataclasses.replace(new, start=mid - min_double_support / 2)
    for side in (0, 1):
        own = [out[k] for k in range(len(out)) if out[k].side == side]
        for f, g in itertools.pairwise(own):
            if g.start - f.end < 2 * min_double_support:
                raise InputError(f"footstep plan: the {'left' if side == 0 else 'right'} sole's swing from "
                                 f"{f.end:.3f} s to {g.start:.3f} s is shorter than twice min_double_support "
                                 f"({min_double_support} s) after widening the double supports; lower "
                                 "[execute.footsteps] min_double_support or raise time_scale", side=side,
                                 lift_off=f.end, touch_down=g.start)
    return sorted(out, key=lambda f: (f.start, f.side))


def _quintic(s: Vec) -> Vec:
    return np.asarray(s**3 * (10 - 15 * s + 6 * s**2))


def _toe_pivot(f: Footstep, pitch: Vec, half_length: float) -> Vec:
    """(len(pitch), 3) sole centre of footstep ``f`` turned by ``pitch`` about its toe edge."""
    c, s = np.cos(f.yaw), np.sin(f.yaw)
    forward = half_length * (1 - np.cos(pitch))  # the centre moves forward and up as the heel rises
    return np.stack([f.x + c * forward, f.y + s * forward, half_length * np.sin(pitch)], axis=1)


def build_gait(steps: list[Footstep], rate: float, clearance: float, rest: float, toe_off: float = 0.0,
               half_length: float = 0.0) -> Gait:
    """Foot trajectories, contacts and reference ZMP sampled at ``rate`` [Hz] from retimed ``steps``;
    ``half_length`` [m] is half the sole's length (the toe edge's distance from the sole centre)."""
    total = max(f.end for f in steps)
    time = np.arange(int(np.floor(total * rate + 1e-6)) + 1) / rate  # not past the end (a retimed walk's end
    # need not be on the frame grid; rounding up left a last frame after every sole's last footstep)
    n = len(time)
    pos = np.zeros((n, 2, 3))
    yaw = np.zeros((n, 2))
    pitch = np.zeros((n, 2))
    contacts = np.zeros((n, 2), bool)
    for side in (0, 1):
        for f in (f for f in steps if f.side == side):
            on = (time >= f.start - 1e-9) & (time <= f.end + 1e-9)
            pos[on, side] = [f.x, f.y, 0.0]
            yaw[on, side] = f.yaw
            contacts[on, side] = True
    zmp = reference_zmp(time, pos, contacts, rest)
    for side in (0, 1):
        own = [f for f in steps if f.side == side]
        for f, g in itertools.pairwise(own):
            start = np.array([f.x, f.y, 0.0])
            lift_pitch = 0.0
            if toe_off > 0:
                forward = np.array([np.cos(f.yaw), np.sin(f.yaw)])
                stance = (time >= f.start - 1e-9) & (time <= f.end + 1e-9)
                ahead = stance & ((zmp - [f.x, f.y]) @ forward > half_length + TOE_MARGIN)
                if ahead.any():
                    t0 = float(time[np.flatnonzero(ahead)[0]])
                    lift_pitch = min(toe_off, TOE_RATE / 1.875 * (f.end - t0))  # quintic peak rate 1.875 θ / T
                    toe = (time > t0) & (time <= f.end + 1e-9)
                    pitch[toe, side] = lift_pitch * _quintic((time[toe] - t0) / max(f.end - t0, 1e-9))
                    pos[toe, side] = _toe_pivot(f, pitch[toe, side], half_length)
                    start = _toe_pivot(f, np.array([lift_pitch]), half_length)[0]
            swing = (time > f.end + 1e-9) & (time < g.start - 1e-9)
            s = (time[swing] - f.end) / (g.start - f.end)
            blend = _quintic(s)
            pos[swing, side, 0] = start[0] + (g.x - start[0]) * blend
            pos[swing, side, 1] = start[1] + (g.y - start[1]) * blend
            pos[swing, side, 2] = start[2] * (1 - blend) + clearance * 64 * s**3 * (1 - s) ** 3
            yaw[swing, side] = f.yaw + (g.yaw - f.yaw) * blend
            pitch[swing, side] = lift_pitch * (1 - blend)
    if not contacts.any(axis=1).all():
        t = int(np.flatnonzero(~contacts.any(axis=1))[0])
        raise InputError(f"footstep plan: no sole on the ground at {time[t]:.3f} s after retiming", time=time[t])
    return Gait(time=time, sole_pos=pos, sole_yaw=yaw, sole_pitch=pitch, contacts=contacts,
                zmp=zmp, footsteps=tuple(steps))


def reference_zmp(time: Vec, sole_pos: Vec, contacts: NDArray[np.bool_], rest: float) -> Vec:
    """(T, 2) the reference ZMP of the module docstring from sole positions (T, 2, 3), contacts (T, 2) and the
    ``rest`` [s] at either end."""
    knots_t = [float(time[0]), float(time[0]) + rest]
    knots_p = [sole_pos[0, :, :2].mean(axis=0)] * 2
    single = contacts.sum(axis=1) == 1
    t = 0
    while t < len(time):
        if not single[t]:
            t += 1
            continue
        end = t
        side = int(np.argmax(contacts[t]))
        while end < len(time) and single[end] and contacts[end, side]:
            end += 1
        for k in (t, end - 1):
            knots_t.append(float(time[k]))
            knots_p.append(sole_pos[k, side, :2])
        t = end
    knots_t += [float(time[-1]) - rest, float(time[-1])]
    knots_p += [sole_pos[-1, :, :2].mean(axis=0)] * 2
    if np.any(np.diff(knots_t) < 0):
        raise InputError(f"footstep plan: a rest of {rest} s at either end overlaps the first or last single "
                         f"support (at {knots_t[2]:.3f} s and {knots_t[-3]:.3f} s); lower it or raise lead_in",
                         rest=rest)
    kt, kp = np.array(knots_t), np.array(knots_p)
    return np.stack([np.interp(time, kt, kp[:, i]) for i in (0, 1)], axis=1)
