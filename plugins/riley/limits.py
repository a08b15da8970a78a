"""The human's angle of each robot joint, to tell a real joint limit from an artefact of the retarget.

A joint that sits at its position limit is either *real* (the demonstrator bends further than the robot can: the
scaled human pose is beyond the robot's range) or an *artefact* (the human's pose is inside the range and
something else, the scaling, a marker-set offset or the keypoint weights, pulls the joint there).
:func:`human_joint_angles` measures the human's angle in the robot's own joint coordinate, frame by frame:

- the joint's *downstream* keypoints are those whose chain (:func:`plugins.riley.reach.chains`) it moves, and of
  these the ones the fewest joints move (the elbow's: the hand; a shoulder's: the elbow, or the hand where the
  joint's axis runs through the elbow, e.g. a shoulder yaw; the waist's: the chest and shoulders);
- its *anchor* is the keypoint it does not move nearest to the joint at the stand pose (the elbow's: the elbow
  keypoint; a hip's: the hip), and the anchor's *parent segment* the tree segment ending at it (the upper arm, the
  pelvis-hip segment; the pelvis, the tree's root, uses the line between its first two children, the hips), of
  keypoints the joint does not move either (else the next nearest anchor);
- the human's downstream vectors from the anchor (the scaled targets, :mod:`.scaling`, which keeps every
  segment's direction) are turned by the smallest rotation that takes the human's parent segment onto the robot's,
  put at the robot's anchor, and compared with the robot's (the solved pose) about the joint's axis: the rotation
  about that axis that best aligns the robot's downstream keypoints with the human's (least squares over the
  projections on the plane normal to the axis) added to the joint's angle is the human's angle.

Riley passes the soles (robot.toml ``left_foot`` / ``right_foot``) with the keypoints, their targets a flat foot
turned to the human's heading (:func:`plugins.riley.feet.sole_targets`): the ankles' angles are the human shank's
tilt over a flat foot (exact in stance, where the foot is flat; in swing the human's foot may not be).

A frame where the projections are short (less than :data:`MIN_PROJECTION` of the vectors: the points lie near the
axis) has no human angle (NaN). The human's parent segment sets the orientation up to a twist about it, so the
measure is first order; it is exact for a hinge whose parent segment and axis are normal (an elbow, a knee).
:func:`limit_breakdown` gives, per joint at a limit, the share of frames at it, the share of those where the human
is beyond the limit (within :data:`HUMAN_TOL`: real), the share where the human is inside the range (an artefact)
and the share of all frames where the human is beyond the robot's range.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from plugins.riley.reach import LIMIT_TOL, Chain
from plugins.riley.scaling import TREE

if TYPE_CHECKING:
    from pipeline.robot.model import Robot

MIN_PROJECTION = 0.25
"""A frame's downstream vectors projected on the plane normal to the axis must keep this share of their length."""
HUMAN_TOL = 0.05
"""[rad] (about 3°) a human angle this close to a limit counts as beyond it (the markers' noise)."""


def _anchor_parent(anchor: str) -> tuple[str, str] | None:
    """The tree segment (start, end) giving the anchor's orientation: the one ending at it, for the root the line
    between its first two children."""
    for parent, child in TREE:
        if child == anchor:
            return parent, anchor
    kids = [c for p, c in TREE if p == anchor]
    return (kids[0], kids[1]) if len(kids) >= 2 else None


def _plan(robot: Robot, keypoints: Sequence[str], chains: dict[str, Chain], j: int
          ) -> tuple[list[int], int, tuple[int, int]] | None:
    """(downstream keypoint indices, anchor index, parent segment indices) of joint ``j``, None where it has none."""
    index = {k: i for i, k in enumerate(keypoints)}
    down = [k for k in keypoints if k in chains and j in chains[k].joints]
    if not down:
        return None
    fewest = min(len(chains[k].joints) for k in down)
    near = [index[k] for k in down if len(chains[k].joints) == fewest]
    stand = robot.pose_q("stand")
    robot.forward(stand)
    origin = np.array(robot.data.oMi[j + 2].translation)
    best: tuple[float, int, tuple[int, int]] | None = None
    for k in keypoints:
        if k in down or k not in chains:
            continue
        seg = _anchor_parent(k)
        if seg is None or any(s not in index or s in down for s in seg):  # the segment must not move with j
            continue
        dist = float(np.linalg.norm(robot.frame_placement(robot.keypoint_frame(k), stand)[0] - origin))
        if best is None or dist < best[0]:
            best = (dist, index[k], (index[seg[0]], index[seg[1]]))
    return None if best is None else (near, best[1], best[2])


def _align(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(T, 3, 3) the smallest rotations taking the directions ``src`` (T, 3) onto ``dst`` (T, 3)."""
    a = src / np.maximum(np.linalg.norm(src, axis=-1, keepdims=True), 1e-12)
    b = dst / np.maximum(np.linalg.norm(dst, axis=-1, keepdims=True), 1e-12)
    v = np.cross(a, b)
    c = np.einsum("ti,ti->t", a, b)
    k = np.zeros((len(a), 3, 3))
    k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    scale = 1.0 / np.maximum(1.0 + c, 1e-9)
    return np.eye(3)[None] + k + np.matmul(k, k) * scale[:, None, None]


def human_joint_angles(robot: Robot, qs: np.ndarray, keypoints: Sequence[str], targets: np.ndarray,
                       reached: np.ndarray, chains: dict[str, Chain], joints: Sequence[int], align: bool = True
                       ) -> np.ndarray:
    """(T, len(joints)) [rad] the human's angle of each joint of ``joints`` (indices into the joint vector) in
    every frame of ``qs`` (T, nq), NaN where it has none; ``targets`` / ``reached`` (T, P, 3) the scaled keypoint
    targets and the robot's keypoints of ``keypoints``. ``align=False`` leaves out the turn onto the robot's parent
    segment: the angle that puts the downstream keypoints where the human's are from where the robot's upstream
    joints put the limb (the *world* angle; the aligned one is the human's own, relative to the human's parent)."""
    return human_and_world_angles(robot, qs, keypoints, targets, reached, chains, joints, (align,))[0]


def human_and_world_angles(robot: Robot, qs: np.ndarray, keypoints: Sequence[str], targets: np.ndarray,
                           reached: np.ndarray, chains: dict[str, Chain], joints: Sequence[int],
                           aligns: Sequence[bool] = (True, False)) -> list[np.ndarray]:
    """:func:`human_joint_angles` for each ``align`` of ``aligns`` (default: the human's own angles, then the world
    ones), from one pass of forward kinematics (the same numbers)."""
    n = len(qs)
    outs = [np.full((n, len(joints)), np.nan) for _ in aligns]
    plans = {j: _plan(robot, keypoints, chains, j) for j in joints}
    if n == 0 or all(p is None for p in plans.values()):
        return outs
    import pinocchio as pin  # on first use: plugin discovery (the batch's main process, `synergy plugins`) needs none

    origin, axis = _joint_axes(robot, qs, [j + 2 for j in joints], pin)
    identity = np.repeat(np.eye(3)[None], n, axis=0)
    turns: dict[tuple[int, int], np.ndarray] = {}  # the parent segment's turn, once per segment (joints share it)
    for c, j in enumerate(joints):
        plan = plans[j]
        if plan is None:
            continue
        down, anchor, (p0, p1) = plan
        w = axis[:, c] / np.linalg.norm(axis[:, c], axis=-1, keepdims=True)
        for out, align in zip(outs, aligns, strict=True):
            if align and (p0, p1) not in turns:
                turns[p0, p1] = _align(targets[:, p1] - targets[:, p0], reached[:, p1] - reached[:, p0])
            turn = turns[p0, p1] if align else identity
            cross = np.zeros(n)
            dot = np.zeros(n)
            full = np.zeros(n)
            for k in down:
                r = reached[:, k] - origin[:, c]
                h = np.einsum("tij,tj->ti", turn, targets[:, k] - targets[:, anchor]) + reached[:, anchor] \
                    - origin[:, c]
                u = r - np.einsum("ti,ti->t", r, w)[:, None] * w
                v = h - np.einsum("ti,ti->t", h, w)[:, None] * w
                cross += np.einsum("ti,ti->t", w, np.cross(u, v))
                dot += np.einsum("ti,ti->t", u, v)
                full += np.linalg.norm(r, axis=-1) * np.linalg.norm(h, axis=-1)
            ok = np.hypot(cross, dot) >= MIN_PROJECTION**2 * full
            out[ok, c] = qs[ok, 7 + j] + np.arctan2(cross[ok], dot[ok])
    return outs


_AXIS_COLUMN = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
"""A revolute joint about its own x, y or z axis: its world axis is that column of its world rotation (what
Pinocchio's joint Jacobian holds: ``oMi.act(S)`` of the unit twist, exactly)."""


def _joint_axes(robot: Robot, qs: np.ndarray, ids: Sequence[int], pin: Any) -> tuple[np.ndarray, np.ndarray]:
    """(T, J, 3) world origins and (T, J, 3) world axes of the joints ``ids`` (Pinocchio joint indices) in every
    frame of ``qs``. Where every joint is a plain revolute one (:data:`_AXIS_COLUMN`) and has a joint frame, one
    forward-kinematics pass per frame and two gathers from the frames' strided tables
    (:meth:`pipeline.robot.ik.tasks.Kinematics.frame_translations`): the same numbers as the joint Jacobians'
    columns (a joint frame sits at its joint, placed by the identity), without a Python call per joint and frame;
    otherwise the joint Jacobians, frame by frame."""
    from pipeline.robot.ik.tasks import Kinematics

    model = robot.model
    n = len(qs)
    origin = np.empty((n, len(ids), 3))
    axis = np.empty((n, len(ids), 3))
    columns = [_AXIS_COLUMN.get(model.joints[i].shortname()) for i in ids]
    frames = [next((f for f, frame in enumerate(model.frames) if frame.parentJoint == i
                    and frame.type == pin.FrameType.JOINT and frame.placement.isIdentity()), None) for i in ids]
    kin = Kinematics(robot)
    table_t, table_r = kin.frame_translations(), kin.frame_rotations()
    if table_t is not None and table_r is not None and None not in columns and None not in frames:
        fids, cols, rows = np.array(frames, dtype=np.intp), np.array(columns, dtype=np.intp), np.arange(len(ids))
        for t in range(n):
            pin.framesForwardKinematics(model, kin.data, qs[t])
            origin[t] = table_t[fids]
            axis[t] = table_r[fids][rows, :, cols]
        return origin, axis
    data = kin.data
    cols_v = [model.joints[i].idx_v for i in ids]
    for t in range(n):
        pin.computeJointJacobians(model, data, qs[t])
        origin[t] = [data.oMi[i].translation for i in ids]
        axis[t] = data.J[3:, cols_v].T
    return origin, axis


def limit_breakdown(joint_pos: np.ndarray, lower: np.ndarray, upper: np.ndarray, human: np.ndarray,
                    joints: Sequence[int], names: Sequence[str], world: np.ndarray | None = None
                    ) -> dict[str, dict[str, Any]]:
    """Per joint of ``joints`` (with ``human`` (T, len(joints)) from :func:`human_joint_angles`): ``at_limit``
    (share of frames at a position limit), ``human_beyond`` (share of those where the human's angle is past that
    limit, within :data:`HUMAN_TOL`: a real limit), ``upstream_beyond`` (share of them where the human's own angle
    is inside but the *world* one, ``world`` from ``align=False``, is past the limit: the robot's upstream joints,
    e.g. a trunk that cannot lean sideways, leave the limb where only this joint past its limit reaches the human's
    hand: a limit of the robot too), ``human_inside`` (share of them inside the range both ways: an artefact of the
    retarget), ``unknown`` (no human angle), ``human_beyond_range`` (share of all frames where the human is
    beyond either limit), ``artefact_frames`` (frames at a limit with the human inside) and ``artefact_depth_rad``
    (the median over those of how far inside the range the human's angle is: a few degrees is a pose near the
    limit, tens of degrees a pull the human does not make)."""
    out: dict[str, dict[str, Any]] = {}
    for c, j in enumerate(joints):
        q, h = joint_pos[:, j], human[:, c]
        low, high = q <= lower[j] + LIMIT_TOL, q >= upper[j] - LIMIT_TOL
        at = low | high
        known = ~np.isnan(h)
        hs = np.where(known, h, 0.0)
        beyond = known & ((low & (hs <= lower[j] + HUMAN_TOL)) | (high & (hs >= upper[j] - HUMAN_TOL)))
        upstream = np.zeros(len(q), bool)
        if world is not None:
            ws = np.where(np.isnan(world[:, c]), np.nan, world[:, c])
            with np.errstate(invalid="ignore"):
                upstream = ~beyond & at & ((low & (ws <= lower[j] + HUMAN_TOL)) | (high & (ws >= upper[j] - HUMAN_TOL)))
        inside = at & known & ~beyond & ~upstream
        n_at = max(int(at.sum()), 1)
        out[names[j]] = {
            "at_limit": float(at.mean()) if len(q) else 0.0,
            "human_beyond": float(beyond.sum() / n_at), "upstream_beyond": float(upstream.sum() / n_at),
            "human_inside": float(inside.sum() / n_at),
            "unknown": float((at & ~known & ~upstream).sum() / n_at),
            "human_beyond_range": float((known & ((hs <= lower[j] + HUMAN_TOL) | (hs >= upper[j] - HUMAN_TOL))).mean())
            if len(q) else 0.0,
            "artefact_frames": int(inside.sum()),
            "artefact_depth_rad": float(np.median(np.where(low, hs - lower[j], upper[j] - hs)[inside]))
            if inside.any() else 0.0,
        }
    return out


NOTE_SHARE = 0.10
"""A joint at a position limit in more of the frames than this gets a note (:func:`limit_notes`)."""


def limit_notes(breakdown: dict[str, dict[str, Any]]) -> list[str]:
    """One line per joint of ``breakdown`` (:func:`limit_breakdown`) at a limit in more than :data:`NOTE_SHARE`
    of the frames: real (the human beyond the robot's range) or not."""
    notes = []
    for name, e in sorted(breakdown.items(), key=lambda kv: -kv[1]["at_limit"]):
        if e["at_limit"] <= NOTE_SHARE:
            continue
        notes.append(f"joint {name}: at a position limit in {e['at_limit']:.0%} of frames; the human is beyond the "
                     f"robot's range in {e['human_beyond_range']:.0%} of frames (of the frames at the limit: "
                     f"{e['human_beyond']:.0%} human beyond it, a real limit; {e.get('upstream_beyond', 0.0):.0%} "
                     "beyond it from where the robot's upstream joints leave the limb, a limit of those; "
                     f"{e['human_inside']:.0%} human inside "
                     f"the range, an artefact of the retarget, by {np.degrees(e['artefact_depth_rad']):.0f}° (median); "
                     f"{e['unknown']:.0%} no human angle)")
    return notes
