"""Which keypoint targets the robot cannot reach, frame by frame, and the keypoint RMS over the rest.

Every keypoint of :data:`plugins.riley.scaling.TREE` has a *chain*: its limb root (the first keypoint below a
branch of the tree on the way from the pelvis: ``left_shoulder`` for the left elbow and hand, ``left_hip`` for the
left knee and ankle; a limb root, the chest and the head are their own root), the robot's lengths of the segments
from the root to it (at the stand pose), and the robot joints that move it relative to the pelvis (Pinocchio's
joint supports of its frame, less those whose axis passes through it, e.g. a shoulder's own joints). The chain's
reach from its root is the shell between ``max(0, 2 max(L) - sum(L))`` and ``sum(L)`` (a single segment: exactly
its length). In a frame the target of a keypoint is

- **out of reach** when its distance from where the robot's root actually is lies outside that shell by more than
  the RMS target (then no joint angles bring it within the target), or
- **at a limit** when a joint of its chain sits at a position limit (the demonstrated pose is outside the robot's
  range; any direction, as at e6ca2b4), or, for the keypoints with no segment of their own (the pelvis, which no
  joint moves, and the hips, the chest, the head, the shoulders, which ride on it), when a *supporting* leg has a
  joint at a position limit that blocks the keypoint the way its error points, measured in that frame
  (:func:`blocked_by_support`): with that leg's sole held, the joint moving past its bound would move the keypoint
  by ``m``; blocked where the error (target minus reached), less what the keypoint's free trunk joints can make (the
  waist for the chest; none for the pelvis and the hips, rigid on it), has more than :data:`BLOCK_TOL` along ``m``
  less the same. A leg supports while its foot is in stance (``support_stance``) or, not in stance, while its sole
  is on the floor (``on_floor``: its lowest corner within :data:`FLOOR_TOL` of it, where riley's hard floor rows
  hold it: a breakdance's footwork; ``support_floor``); the floor only pushes up, so there the keypoint must also
  be above its target and ``m`` lower it. (Until this rule, 50e93be-9536e0c counted every frame of such a keypoint
  with a supporting leg's joint at a limit, whatever the error's direction.) Or
- **beyond the trunk**, for those keypoints (:mod:`.trunk`), when even the robot's trunk fitted freely to the
  human's (its pelvis placed anywhere, its trunk joints anywhere in range) leaves the keypoint more than the RMS
  target off: the human's trunk twists or leans in a way the robot's trunk joints cannot (HOAP-2 has no trunk yaw);
  fitted on every report given a trunk model, in the frames where a trunk keypoint is off by more than the target
  and not out of reach or at a limit of its own chain (riley gives one for an output that passes the feasibility
  checks at its time scale), or
- **too fast** when a joint of its chain moves at the IK's velocity bound (retiming, ``time_scale``, helps), or
- **carried off**, for a limb root (no segments of its own), when the keypoint it hangs from (``upstream``: the
  chest for a shoulder, the pelvis for the chest and the hips) is itself off by more than the RMS target.

:func:`reach_report` gives, per keypoint, the share of frames in each class (and of the frames missing the RMS
target, the share explained by each), the frame ranges out of reach, and the RMS over the *reachable* frames
(neither out of reach, nor at a position limit, nor beyond the trunk) next to the RMS over all, beside it
``reachable_rms_m_e6ca2b4`` (the classes of e6ca2b4 only: out of reach, a joint of its own chain at a limit, the
pelvis with a stance leg's joint at a limit in any direction), ``reachable_rms_m_without`` (the RMS with one of the
later classes, ``support_stance``, ``support_floor`` or ``beyond_trunk``, left in) and ``class_frames`` (the
keypoint-frames each of those leaves out that the chain classes do not), so a reader sees what each removes; and
``reachable_error``: how much of the reachable frames' squared error lies in frames with a joint at the velocity
bound and in flight (no foot on the ground: none in stance, no sole on the floor), and the RMS over the reachable
frames that are neither (a note says so where the reachable RMS misses the target), and how much lies in flight with
a joint at a position limit (a jump's flip: no sole holds the pelvis, and the IK's best fit for the limbs at their
limits carries the trunk off).
``trunk`` gives the trunk fit's frames and the human's twist beside the robot's range. Any clip, any robot: the
chains come from the robot's [frames] and its kinematic tree.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from plugins.riley.dropouts import ranges
from plugins.riley.scaling import TREE, robot_lengths, segment_key
from plugins.riley.trunk import TWIST_KEYS, TrunkModel, trunk_fit, twist_angle

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

FEET = ("left_foot", "right_foot")
"""The robot's sole keypoints (robot.toml [frames]), left then right, the order of a ``stance`` array."""
LIMIT_TOL = 1e-6
"""[rad] a joint this close to a position limit is at it."""
BLOCK_TOL = 1e-4
"""[m] a joint at a limit blocks a keypoint when its error has more than this along the blocked motion (what lies
within it is rounding, not a direction)."""
FLOOR_TOL = 1e-4
"""[m] a sole whose lowest corner is this close to the floor (z = 0) is on it (riley's floor rows are hard: a corner
they hold sits at the floor to the solver's precision)."""


@dataclass(frozen=True)
class Chain:
    """A keypoint's chain: its limb ``root`` keypoint, ``length`` [m] from the root to it (0 for a root) and the
    indices of the robot joints (into the joint vector) that move it relative to the pelvis."""

    root: str
    segments: tuple[float, ...]
    joints: tuple[int, ...]
    upstream: str | None = None
    """The keypoint the root hangs from (its parent in the tree), None for the pelvis."""
    support: tuple[tuple[int, ...], ...] = ()
    """A keypoint with no segments of its own (the pelvis, the hips, the chest, the head, the shoulders): the joints
    of the left and the right leg, which place the pelvis, and with it this keypoint, while that foot stands."""

    @property
    def length(self) -> float:
        """[m] the farthest the chain reaches from its root."""
        return float(sum(self.segments))

    @property
    def shortest(self) -> float:
        """[m] the nearest to its root the chain can fold."""
        return max(0.0, 2 * max(self.segments, default=0.0) - self.length)


def _parents() -> dict[str, str]:
    return {child: parent for parent, child in TREE}


def limb_root(keypoint: str) -> str:
    """The first keypoint below a branch of :data:`TREE` on the path from the pelvis to ``keypoint``."""
    parents = _parents()
    children: dict[str, int] = {}
    for parent, _ in TREE:
        children[parent] = children.get(parent, 0) + 1
    node = keypoint
    while node in parents and children.get(parents[node], 0) < 2:
        node = parents[node]
    return node


def _joints_to(robot: Robot, frame: str) -> tuple[int, ...]:
    """Indices (into the joint vector) of every joint between the floating base and ``frame``."""
    model = robot.model
    joint = model.frames[robot.frame_id(frame)].parentJoint
    return tuple(sorted(int(j) - 2 for j in model.supports[joint] if int(j) >= 2))


def chains(robot: Robot, keypoints: Sequence[str]) -> dict[str, Chain]:
    """The chain of every keypoint of ``keypoints`` that the robot has a frame for."""
    lengths = robot_lengths(robot, robot.pose_q("stand"))
    parents = _parents()
    model = robot.model
    rng = np.random.default_rng(0)
    stand = robot.pose_q("stand")
    low, high = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)  # unlimited joints: one turn
    samples = [np.r_[stand[:7], rng.uniform(low, high)] for _ in range(3)]  # a joint moving the point in none of
    # these configurations never moves it (its axis passes through the point)
    out = {}
    for kp in keypoints:
        if kp not in robot.description.frames:
            continue
        root = limb_root(kp)
        segments, node = [], kp
        while node != root:
            segments.append(lengths.get(segment_key(parents[node], node), 0.0))
            node = parents[node]
        frame = robot.keypoint_frame(kp)
        joint = model.frames[robot.frame_id(frame)].parentJoint
        motion = np.max([np.linalg.norm(robot.frame_jacobian(frame, q)[:3, 6:], axis=0) for q in samples], axis=0)
        moving = tuple(sorted(int(j) - 2 for j in model.supports[joint] if int(j) >= 2 and motion[int(j) - 2] > 1e-6))
        support: tuple[tuple[int, ...], ...] = ()
        if not segments and all(f in robot.description.frames for f in FEET):
            support = tuple(_joints_to(robot, robot.keypoint_frame(f)) for f in FEET)
        out[kp] = Chain(root=root, segments=tuple(segments), joints=moving, upstream=parents.get(root),
                        support=support)
    return out


@dataclass(frozen=True)
class Kinematics:
    """The output's configurations ``qs`` (T, nq) on ``robot``: the support rule measures in each frame which way a
    supporting leg's joint at its limit blocks the keypoints riding on the pelvis (:func:`blocked_by_support`)."""

    robot: Robot
    qs: np.ndarray

    def jacobians(self, frames: np.ndarray, keypoints: Sequence[str]) -> dict[str, np.ndarray]:
        """In each frame of ``frames`` (F,): ``foot_v`` / ``foot_w`` (F, 2, 3, n) the linear and angular velocity of
        each sole frame (:data:`FEET`) per unit of each joint with the pelvis fixed (world axes, at the sole frame's
        origin), ``foot_p`` (F, 2, 3) its origin, ``point_j`` (F, P, 3, n) each keypoint's velocity per joint with
        the pelvis fixed (Pinocchio, ``LOCAL_WORLD_ALIGNED``)."""
        import pinocchio as pin  # on first use: plugin discovery loads no Pinocchio

        robot = self.robot
        model, data = robot.model, robot.data
        feet = [robot.frame_id(robot.keypoint_frame(f)) for f in FEET]
        points = [robot.frame_id(robot.keypoint_frame(k)) for k in keypoints]
        n = model.nv - 6
        out = {"foot_v": np.zeros((len(frames), 2, 3, n)), "foot_w": np.zeros((len(frames), 2, 3, n)),
               "foot_p": np.zeros((len(frames), 2, 3)), "point_j": np.zeros((len(frames), len(points), 3, n))}
        for row, t in enumerate(frames):
            pin.computeJointJacobians(model, data, np.asarray(self.qs[t], dtype=float))
            pin.updateFramePlacements(model, data)
            for side, fid in enumerate(feet):
                jac = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
                out["foot_v"][row, side], out["foot_w"][row, side] = jac[:3, 6:], jac[3:, 6:]
                out["foot_p"][row, side] = data.oMf[fid].translation
            for col, fid in enumerate(points):
                out["point_j"][row, col] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, 6:]
        return out


def blocked_by_support(error: np.ndarray, point: np.ndarray, at: np.ndarray, sign: np.ndarray, foot_v: np.ndarray,
                       foot_w: np.ndarray, foot_p: np.ndarray, free: np.ndarray, floor_only: np.ndarray) -> np.ndarray:
    """(F,) in each of F frames, whether a supporting leg's joint at its position limit blocks a keypoint riding on
    the pelvis the way its ``error`` (F, 3) (target minus reached) points. Over the leg's L joints: ``at`` (F, L) the
    joints at a limit, ``sign`` (F, L) +1 at the upper limit, -1 at the lower (the way the joint would have to go
    past it); ``foot_v`` / ``foot_w`` (F, 3, L) and ``foot_p`` (F, 3) the sole frame's Jacobian columns and origin
    (:meth:`Kinematics.jacobians`): with the sole fixed, a joint moving by +1 moves the keypoint at ``point`` (F, 3)
    by ``m_j = -(v_j + w_j x (point - foot_p))``; ``free`` (F, 3, k) the motions of the keypoint by the trunk joints
    of its chain, zero where one is at a limit (k = 0 for the pelvis and the hips, rigid on it). Blocked when, with
    the part the free trunk joints can make taken out of both, the error has a component of more than
    :data:`BLOCK_TOL` along some ``sign_j m_j`` of a joint at its limit (moving it past its bound would reduce the
    error). ``floor_only`` (F,) (the sole on the floor, not in stance: the floor holds it only from below): besides,
    the keypoint is above its target (error z < 0) and that ``sign_j m_j`` lowers it."""
    arm = (point - foot_p)[:, :, None]  # (F, 3, 1)
    motion = -(foot_v + np.cross(foot_w, arm, axis=1)) * sign[:, None, :]  # (F, 3, L)
    e, m = np.asarray(error, dtype=float), motion
    if free.shape[2]:
        proj = np.matmul(free, np.linalg.pinv(free, rcond=1e-9))  # (F, 3, 3) onto what the free joints make
        e = e - np.einsum("fij,fj->fi", proj, e)
        m = m - np.matmul(proj, m)
    size = np.linalg.norm(m, axis=1)  # (F, L)
    along = at & (size > 1e-9) & (np.einsum("fi,fil->fl", e, m) > BLOCK_TOL * np.maximum(size, 1e-12))
    down = (error[:, 2] < 0)[:, None] & (motion[:, 2] < 0)
    along &= ~floor_only[:, None] | down
    return np.asarray(along.any(axis=1))


def reach_report(keypoints: Sequence[str], chain: dict[str, Chain], targets: np.ndarray, reached: np.ndarray,
                 errors: np.ndarray, joint_pos: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                 at_velocity: np.ndarray, target_rms: float, names: Sequence[str],
                 stance: np.ndarray | None = None, trunk: TrunkModel | None = None,
                 on_floor: np.ndarray | None = None, kinematics: Kinematics | None = None) -> dict[str, Any]:
    """``targets`` / ``reached`` (T, P, 3) [m] the keypoint targets and where the robot put them, ``errors`` (T, P),
    ``joint_pos`` (T, n), ``at_velocity`` (T, n) joints at the velocity bound, ``stance`` (2, T) the feet in stance
    (left, right), ``on_floor`` (2, T) the robot's soles on the floor (:data:`FLOOR_TOL`), ``kinematics`` the
    output's configurations (the support rule's measured cause: without it no keypoint is at a limit by a
    supporting leg), ``trunk`` the robot's trunk (:mod:`.trunk`: the ``beyond_trunk`` class, fitted on every report
    given one). Returns ``reachable_rms_m`` (over every keypoint's reachable frames), ``reachable_share``,
    ``by_keypoint``, ``trunk``, ``reachable_rms_m_e6ca2b4`` (the RMS with the classes of e6ca2b4 only: out of reach,
    a joint of the keypoint's own chain at a limit, the pelvis with a stance leg's joint at a limit in any direction),
    ``reachable_rms_m_without`` (the RMS with one class of the rule's left in: ``support_stance``, ``support_floor``,
    ``beyond_trunk``) and ``class_frames`` (keypoint-frames each of those classes leaves out, whatever else does)
    (see the module docstring)."""
    at_pos = (joint_pos <= lower + LIMIT_TOL) | (joint_pos >= upper - LIMIT_TOL)
    index = {k: i for i, k in enumerate(keypoints)}
    n = len(errors)
    stood = np.zeros((2, n), bool) if stance is None else np.asarray(stance, bool)
    floor = np.zeros((2, n), bool) if on_floor is None else np.asarray(on_floor, bool) & ~stood
    supported = stood | floor
    reachable = np.ones(errors.shape, bool)
    old = np.ones(errors.shape, bool)  # the classes as of e6ca2b4
    by_support = {"support_stance": np.zeros(errors.shape, bool), "support_floor": np.zeros(errors.shape, bool)}
    blocked = _support_blocks(keypoints, chain, targets, reached, joint_pos, upper, at_pos, stood, floor, kinematics)
    classes: dict[str, dict[str, Any]] = {}
    for i, kp in enumerate(keypoints):
        c = chain.get(kp)
        if c is None:
            continue
        joints = list(c.joints)
        own = at_pos[:, joints].any(axis=1) if joints else np.zeros(n, bool)
        limited = own.copy()
        fast = at_velocity[:, joints].any(axis=1) if joints else np.zeros(n, bool)
        old_limited = own.copy()
        for side, leg in enumerate(c.support):
            leg_at = at_pos[:, list(leg)].any(axis=1)
            if kp == "pelvis":
                old_limited |= stood[side] & leg_at
            by_support["support_stance"][:, i] |= blocked[side, :, i] & stood[side]
            by_support["support_floor"][:, i] |= blocked[side, :, i] & floor[side]
            fast = fast | (supported[side] & at_velocity[:, list(leg)].any(axis=1))
            joints = sorted(set(joints) | set(leg))
        limited |= by_support["support_stance"][:, i] | by_support["support_floor"][:, i]
        excess = np.zeros(n)
        if c.segments and c.root in index:
            dist = np.linalg.norm(targets[:, i] - reached[:, index[c.root]], axis=-1)
            excess = np.maximum(dist - c.length, c.shortest - dist)
        far = excess > target_rms
        reachable[:, i] = ~(far | limited)
        old[:, i] = ~(far | old_limited)
        carried = np.zeros(n, bool)
        if not c.segments and c.upstream in index:
            carried = errors[:, index[c.upstream]] > target_rms
        classes[kp] = {"joints": joints, "limited": limited, "fast": fast, "excess": excess, "far": far,
                       "carried": carried, "trunk": np.zeros(n, bool), "fit": None, "own": own}
    far_or_own = np.ones(errors.shape, bool)  # reachable by the chain classes (out of reach, own joint at a limit)
    for i, kp in enumerate(keypoints):
        if kp in classes:
            far_or_own[:, i] = ~(classes[kp]["far"] | classes[kp]["own"])
    trunk_entry = None
    if trunk is not None:
        trunk_entry = _trunk_class(trunk, keypoints, targets, errors, far_or_own, target_rms, classes)
        trunk_entry["joints"] = [names[j] for j in trunk.joints]
    beyond = np.zeros(errors.shape, bool)
    by_kp: dict[str, Any] = {}
    for i, kp in enumerate(keypoints):
        if kp not in classes:
            continue
        c, k = chain[kp], classes[kp]
        joints, limited, fast, far, carried, out = (k["joints"], k["limited"], k["fast"], k["far"], k["carried"],
                                                    k["trunk"])
        beyond[:, i] = out
        reachable[:, i] &= ~out
        off = errors[:, i] > target_rms
        n_off = max(int(off.sum()), 1)
        share = np.zeros(at_pos.shape[1])
        if limited.any():
            share[joints] = at_pos[limited][:, joints].mean(axis=0)
        rest = off & ~far & ~limited & ~out
        by_kp[kp] = {
            "root": c.root, "chain_length_m": c.length, "rms_m": float(np.sqrt(np.mean(errors[:, i] ** 2))),
            "reachable_rms_m": _rms(errors[:, i], reachable[:, i]),
            "out_of_reach_share": float(far.mean()), "out_of_reach_ranges": ranges(np.flatnonzero(far), 10),
            "out_of_reach_max_m": float(k["excess"].max()) if far.any() else 0.0, "chain_shortest_m": c.shortest,
            "at_position_limit_share": float(limited.mean()),
            "support_limit_share": {name: float(v[:, i].mean()) for name, v in by_support.items()},
            "limit_joints": {names[j]: float(share[j]) for j in np.argsort(-share)[:3] if share[j] > 0},
            "beyond_trunk_share": float(out.mean()), "trunk_fit_rms_m": k["fit"],
            "too_fast_share": float(fast.mean()),
            "off_frames": int(off.sum()),
            "off_explained": {"out_of_reach": float((off & far).sum() / n_off),
                              "at_position_limit": float((off & ~far & limited).sum() / n_off),
                              "beyond_trunk": float((off & ~far & ~limited & out).sum() / n_off),
                              "too_fast": float((rest & fast).sum() / n_off),
                              "carried": float((rest & ~fast & carried).sum() / n_off),
                              "none": float((rest & ~fast & ~carried).sum() / n_off)},
            "upstream": c.upstream,
        }
    rule = {**by_support, "beyond_trunk": beyond}
    without = {name: _rms(errors, far_or_own & ~np.logical_or.reduce([v for m, v in rule.items() if m != name]))
               for name in rule}
    return {"reachable_rms_m": _rms(errors, reachable),
            "reachable_share": float(reachable.mean()), "by_keypoint": by_kp, "trunk": trunk_entry,
            "reachable_rms_m_e6ca2b4": _rms(errors, old), "reachable_rms_m_without": without,
            "class_frames": {name: int((v & far_or_own).sum()) for name, v in rule.items()},
            "reachable_error": _error_split(errors, reachable, np.any(at_velocity, axis=1),
                                            None if stance is None and on_floor is None else supported,
                                            at_pos.any(axis=1))}


def _rms(errors: np.ndarray, keep: np.ndarray) -> float | None:
    """The RMS of ``errors`` where ``keep`` is set, None where it is nowhere set."""
    return float(np.sqrt(np.mean(errors[keep] ** 2))) if keep.any() else None


def _support_blocks(keypoints: Sequence[str], chain: dict[str, Chain], targets: np.ndarray, reached: np.ndarray,
                    joint_pos: np.ndarray, upper: np.ndarray, at_pos: np.ndarray, stood: np.ndarray,
                    floor: np.ndarray, kinematics: Kinematics | None) -> np.ndarray:
    """(2, T, P) where the left / right leg, supporting (``stood`` or ``floor``, (2, T)) with a joint at a position
    limit, blocks keypoint p (:func:`blocked_by_support`); all False without ``kinematics``."""
    n, p = targets.shape[:2]
    out = np.zeros((2, n, p), bool)
    riding = [i for i, k in enumerate(keypoints) if k in chain and chain[k].support]
    if kinematics is None or not riding:
        return out
    legs = chain[keypoints[riding[0]]].support
    need = np.zeros(n, bool)
    for side, leg in enumerate(legs):
        need |= (stood[side] | floor[side]) & at_pos[:, list(leg)].any(axis=1)
    frames = np.flatnonzero(need)
    if not len(frames):
        return out
    jac = kinematics.jacobians(frames, [keypoints[i] for i in riding])
    for side, leg in enumerate(legs):
        cols = list(leg)
        active = stood[side, frames] | floor[side, frames]
        at = at_pos[frames][:, cols]
        sign = np.where(joint_pos[frames][:, cols] >= upper[cols] - LIMIT_TOL, 1.0, -1.0)
        for col, i in enumerate(riding):
            own = list(chain[keypoints[i]].joints)
            free = jac["point_j"][:, col][:, :, own] * ~at_pos[frames][:, None, own]
            hit = blocked_by_support(targets[frames, i] - reached[frames, i], reached[frames, i], at, sign,
                                     jac["foot_v"][:, side][:, :, cols], jac["foot_w"][:, side][:, :, cols],
                                     jac["foot_p"][:, side], free, ~stood[side, frames])
            out[side, frames, i] = active & hit
    return out


def _trunk_class(trunk: TrunkModel, keypoints: Sequence[str], targets: np.ndarray, errors: np.ndarray,
                 reachable: np.ndarray, target_rms: float, classes: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Fit the robot's trunk to the human's (:func:`plugins.riley.trunk.trunk_fit`) in the frames where a trunk
    keypoint is reachable by its chain but off by more than ``target_rms``; set each trunk keypoint's ``trunk``
    class (its residual in the fit over ``target_rms`` by more than the grid's resolution) and ``fit`` (the RMS of
    its residual over the fitted frames) in ``classes``; return the report's ``trunk`` entry."""
    group = [k for k in trunk.keypoints if k in classes]
    cols = [keypoints.index(k) for k in group]
    rows = [trunk.keypoints.index(k) for k in group]
    fitted = np.any(reachable[:, cols] & (errors[:, cols] > target_rms), axis=1)
    residual = np.full((len(errors), len(trunk.keypoints)), np.nan)
    if len(group) == len(trunk.keypoints) and fitted.any():
        residual = trunk_fit(trunk, targets[:, cols], fitted)
    out = np.nan_to_num(residual - trunk.resolution, nan=0.0) > target_rms
    for k, r in zip(group, rows, strict=True):
        classes[k]["trunk"] = out[:, r]
        classes[k]["fit"] = float(np.sqrt(np.mean(residual[fitted, r] ** 2))) if fitted.any() else None
    entry: dict[str, Any] = {"keypoints": list(trunk.keypoints), "joints": list(trunk.joints),
                             "fitted_frames": int(fitted.sum()), "frames_beyond": int(out.any(axis=1).sum()),
                             "robot_twist_range_deg": trunk.twist_range_deg, "human_twist_deg": None}
    if trunk.twist_range_deg is not None and all(k in group for k in TWIST_KEYS):
        twist = np.abs(np.degrees(twist_angle(targets[:, cols], group)))
        beyond = out.any(axis=1)
        entry["human_twist_deg"] = {"median": float(np.median(twist)), "p90": float(np.percentile(twist, 90)),
                                    "median_beyond": float(np.median(twist[beyond])) if beyond.any() else None}
    return entry


def _error_split(errors: np.ndarray, reachable: np.ndarray, too_fast: Any,
                 stance: np.ndarray | None, at_limit: Any = None) -> dict[str, Any]:
    """Where the reachable frames' squared error lies: the share in frames with a joint at the velocity bound
    (``too_fast``, (T,)), in flight (no foot in ``stance``, which holds the soles on the floor too), in flight
    with a joint at a position limit (``at_limit``, (T,)), and the RMS over the reachable frames that are neither
    too fast nor in flight. A keypoint counts as reachable while the joints that move it are free, but the IK trades
    every keypoint against the others: where the whole body is at its velocity bound, or in flight (no sole holds
    the pelvis: it goes where the whole body's best fit puts it) with limbs at their limits (a jump's flip), the
    limb roots (pelvis, hips, shoulders), which no chain joint explains, are off with it.
    """
    too_fast = np.asarray(too_fast, dtype=bool)
    flight = np.zeros(len(errors), bool) if stance is None else ~np.asarray(stance, bool).any(axis=0)
    limit = np.zeros(len(errors), bool) if at_limit is None else np.asarray(at_limit, dtype=bool)
    sq = np.where(reachable, errors**2, 0.0)
    total = float(sq.sum())
    rest = reachable & ~(too_fast | flight)[:, None]
    return {"too_fast_frames": int(too_fast.sum()), "flight_frames": int(flight.sum()),
            "flight_at_limit_frames": int((flight & limit).sum()),
            "too_fast_share": float(sq[too_fast].sum() / total) if total > 0 else 0.0,
            "flight_share": float(sq[flight].sum() / total) if total > 0 else 0.0,
            "flight_at_limit_share": float(sq[flight & limit].sum() / total) if total > 0 else 0.0,
            "rms_m_neither": float(np.sqrt(np.mean(errors[rest] ** 2))) if rest.any() else None}


def _beside(report: dict[str, Any]) -> str:
    """The RMS with only e6ca2b4's classes and with each later class left in, in words."""
    def cm(value: float | None) -> str:
        return "none" if value is None else f"{value * 100:.2f} cm"

    without = report.get("reachable_rms_m_without", {})
    return (f"{cm(report.get('reachable_rms_m_e6ca2b4'))} with the classes of e6ca2b4 only; with one class left in: "
            + ", ".join(f"{name} {cm(value)}" for name, value in without.items()))


def reach_notes(report: dict[str, Any], target_rms: float, most: int = 5) -> list[str]:
    """One line per keypoint whose RMS misses ``target_rms`` (the ``most`` worst): how many of its frames are out
    of the robot's reach or at a position limit (and which joints), its RMS over the reachable rest, and what
    explains its frames off by more than the target."""
    rows = sorted(report["by_keypoint"].items(), key=lambda kv: -kv[1]["rms_m"])
    notes = []
    split = report.get("reachable_error")
    if split and (report["reachable_rms_m"] or 0.0) > target_rms:
        neither = split["rms_m_neither"]
        notes.append(
            f"the RMS over the reachable frames ({report['reachable_rms_m'] * 100:.2f} cm; "
            + _beside(report) + ") misses the target: "
            f"{split['too_fast_share']:.0%} of its squared error is in the {split['too_fast_frames']} frames with a "
            f"joint at the velocity bound (too fast: see time_scale_needed) and {split['flight_share']:.0%} in the "
            f"{split['flight_frames']} frames with no foot on the ground "
            f"({split.get('flight_at_limit_share', 0.0):.0%} in the {split.get('flight_at_limit_frames', 0)} of "
            "those with a joint at a position limit: no sole holds "
            "the pelvis, which goes where the whole body's best fit puts it); over the reachable frames that are "
            "neither: " + ("none" if neither is None else f"{neither * 100:.2f} cm"))
    trunk = report.get("trunk")
    if trunk:
        twist = trunk.get("human_twist_deg")
        span = trunk.get("robot_twist_range_deg")
        told = "" if not twist or span is None else (
            f"; the human's shoulders twist {twist['median']:.0f}° (median, 90th percentile {twist['p90']:.0f}°) "
            f"against the hips, the robot's trunk {span[0]:.0f}° to {span[1]:.0f}°")
        notes.append(
            f"the robot's trunk ({', '.join(trunk['joints']) or 'no joints'}) fitted to the human's in the "
            f"{trunk['fitted_frames']} frames where a trunk keypoint is off: its best fit leaves one more than "
            f"{target_rms * 100:.1f} cm off in {trunk['frames_beyond']} of them (beyond the trunk: out of reach)"
            + told)
    for kp, e in rows[:most]:
        if e["rms_m"] <= target_rms:
            break
        joints = ", ".join(e["limit_joints"]) or "none"
        reach_rms = "no reachable frame" if e["reachable_rms_m"] is None else \
            f"{e['reachable_rms_m'] * 100:.1f} cm over its reachable frames"
        x = e["off_explained"]
        carried = f"{x['carried']:.0%} carried off with {e['upstream']} (off itself), " if x["carried"] else ""
        fit = e.get("trunk_fit_rms_m")
        trunk_part = "" if fit is None else (
            f"{x['beyond_trunk']:.0%} beyond the trunk (the robot's trunk, its pelvis placed freely, leaves it "
            f"{fit * 100:.1f} cm off (RMS) in the frames it was fitted"
            + (": within the target, so the rest of its miss is where the retarget puts the pelvis, not a joint the "
               "robot lacks), " if fit <= target_rms else "), "))
        reach = (f"its target is out of reach (more than {target_rms * 100:.1f} cm outside "
                 f"{e['chain_shortest_m'] * 100:.1f}-{e['chain_length_m'] * 100:.1f} cm from the robot's {e['root']}) "
                 f"in {e['out_of_reach_share']:.0%} of frames and ") if e["chain_length_m"] > 0 else ""
        notes.append(
            f"{kp} is not reached (RMS {e['rms_m'] * 100:.1f} cm, {reach_rms}): {reach}a joint moving it is at a "
            f"position limit in {e['at_position_limit_share']:.0%} of frames (most: {joints}); of its "
            f"{e['off_frames']} frames off by more "
            f"than {target_rms * 100:.1f} cm, {x['out_of_reach']:.0%} out of reach, {x['at_position_limit']:.0%} "
            f"at a position limit, {trunk_part}{x['too_fast']:.0%} at the velocity bound (too fast: see "
            f"time_scale_needed), {carried}{x['none']:.0%} none of these (the scaled pose does not fit the robot's "
            "proportions, or the IK trades it for others)")
    return notes
