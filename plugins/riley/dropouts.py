"""Marker dropouts: a missing marker of a rigid cluster is rebuilt from the cluster's visible markers.

A cluster is a group of markers on one segment that keep their distances (the markers of a marker set's rigid
``[frames.*]`` segment frames, :meth:`~plugins.riley.markerset.MarkerSet.rigid_frames`, every keypoint averaged
from three or more markers, and any ``clusters`` the set lists). In a frame where some of a cluster's markers are
missing but at least three are visible, the rigid motion (Kabsch: rotation and translation, least squares) that
takes the visible markers from a frame in which the whole cluster was seen to this frame is applied to the missing
ones; that frame is, of the :data:`CANDIDATES` whose visible markers are most alike in their distances (the same
deformation of the soft tissue, not just the nearest in time), the one the rigid motion fits best.

A marker that no such cluster rebuilds (a lone knee or wrist marker, or one whose cluster lost too many markers at
once) gets a cluster learned from the clip (:func:`companions`): the other markers whose distance to it varies least
over the frames where both are seen (at most :data:`COMPANION_STD` of standard deviation, nearer ones first), so a
knee marker is rebuilt from the thigh and shank markers in a frame of the same knee flexion. Both run again while
they rebuild more (at most :data:`PASSES` times: two markers of a cluster lost together). What is still missing
after both, in a gap of at most :data:`MAX_GAP_S` between two measured samples, is interpolated (linearly). Markers
that cannot be rebuilt stay invalid (the keypoints that need them get zero weight in those frames).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from pipeline.artifacts import Motion
from plugins.riley.markerset import MarkerSet

COMPANION_STD = 0.012
"""[m] the largest standard deviation of a companion's distance to a lost marker (soft tissue moves 2-7 mm)."""
COMPANIONS = 4
"""The most companions of a learned cluster (three visible ones rebuild the marker)."""
CANDIDATES = 15
"""Reference frames tried per rebuilt frame (the most alike in their distances; the best rigid fit is kept)."""
PASSES = 3
"""Rebuild passes at most: two markers of one cluster lost together (a belt's two left markers) need two."""
MAX_GAP_S = 0.2
"""[s] the longest gap that is interpolated when no cluster rebuilds it."""


def kabsch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation R (3, 3) and translation t (3,) minimising Σ‖R src_i + t − dst_i‖² (no reflection)."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    u, _, vt = np.linalg.svd((src - cs).T @ (dst - cd))
    d = np.sign(np.linalg.det(vt.T @ u.T))
    rot = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    return rot, cd - rot @ cs


def clusters_of(ms: MarkerSet, labels: Sequence[str]) -> list[list[int]]:
    """Column indices of each rigid cluster of ``ms`` whose markers are all in ``labels``."""
    index = {lab: k for k, lab in enumerate(labels)}
    groups: list[list[str]] = []
    for frame in ms.rigid_frames():
        groups.append([m for m in ms.frame_names(frame) if m not in ms.keypoints])
    for spec in ms.keypoints.values():
        raw = [m for m in spec["markers"] if m not in ms.keypoints]
        if len(set(raw)) >= 3:
            groups.append(raw)
    groups += [list(g) for g in ms.clusters]
    out = []
    for g in groups:
        cols = sorted({index[m] for m in g if m in index})
        if len(cols) >= 4 and cols not in out:  # three to fit the motion, one or more to rebuild
            out.append(cols)
    return out


def fill_dropouts(motion: Motion, ms: MarkerSet) -> tuple[Motion, dict[str, dict[str, object]]]:
    """``motion`` with rebuilt markers marked valid, and per dropped marker: frames missing, frames rebuilt (of
    them ``frames_interpolated`` across a short gap; the rest from a rigid cluster), and the missing frame ranges
    ``[first, last]`` (frame indices of ``motion``)."""
    markers, valid = np.array(motion.markers), np.array(motion.valid)
    missing_before = ~valid
    for _ in range(PASSES):  # a marker rebuilt in one pass can help rebuild another in the next
        seen = int(valid.sum())
        for cols in clusters_of(ms, motion.labels):
            _rebuild(markers, valid, cols, cols)
        for k in np.flatnonzero(~valid.all(axis=0)):  # what the marker set's clusters left: a cluster from the clip
            cols = companions(markers, valid, int(k))
            if cols:
                _rebuild(markers, valid, sorted([int(k), *cols]), [int(k)])
        if int(valid.sum()) == seen:
            break
    rigid = valid.copy()
    _interpolate(markers, valid, max(1, round(MAX_GAP_S * motion.rate)))
    report: dict[str, dict[str, object]] = {}
    for k in np.flatnonzero(missing_before.any(axis=0)):
        lost = np.flatnonzero(missing_before[:, k])
        report[motion.labels[k]] = {"frames_missing": int(lost.size), "frames_rebuilt": int(valid[lost, k].sum()),
                                    "frames_interpolated": int((valid[lost, k] & ~rigid[lost, k]).sum()),
                                    "ranges": ranges(lost)}
    return dataclasses.replace(motion, markers=markers, valid=valid), report


def _rebuild(markers: np.ndarray, valid: np.ndarray, cols: list[int], targets: Sequence[int]) -> None:
    """In place: the markers of ``targets`` (columns of cluster ``cols``) missing in a frame where at least three
    others of the cluster are seen, moved rigidly from a frame that saw the whole cluster: of the
    :data:`CANDIDATES` most alike, the one whose seen markers the rigid motion fits best."""
    ok = valid[:, cols]
    full = np.flatnonzero(ok.all(axis=1))
    wanted = np.isin(cols, targets)
    todo = np.flatnonzero((~ok & wanted).any(axis=1) & (ok.sum(axis=1) >= 3))
    if not full.size or not todo.size:
        return
    for pattern in np.unique(ok[todo], axis=0):  # one visibility pattern at a time
        frames = todo[(ok[todo] == pattern).all(axis=1)]
        c_seen, c_lost = np.asarray(cols)[pattern], np.asarray(cols)[~pattern & wanted]
        refs = full[_most_alike(markers[full][:, c_seen], markers[frames][:, c_seen])]  # (F, C)
        src = markers[refs][:, :, c_seen]  # (F, C, V, 3)
        dst = np.broadcast_to(markers[frames][:, None, c_seen], src.shape)
        rot, shift = kabsch_batch(src, dst)  # (F, C, 3, 3), (F, C, 3)
        fit = np.linalg.norm(src @ np.swapaxes(rot, -1, -2) + shift[..., None, :] - dst, axis=-1).sum(axis=-1)
        best = np.argmin(fit, axis=1)
        pick = np.arange(len(frames))
        r, rot_b, shift_b = refs[pick, best], rot[pick, best], shift[pick, best]
        markers[frames[:, None], c_lost[None, :]] = markers[r][:, c_lost] @ np.swapaxes(rot_b, -1, -2) \
            + shift_b[:, None, :]
        valid[frames[:, None], c_lost[None, :]] = True


def kabsch_batch(src: np.ndarray, dst: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`kabsch` over the leading axes of ``src`` and ``dst`` (..., V, 3): rotations (..., 3, 3) and
    translations (..., 3)."""
    cs, cd = src.mean(axis=-2), dst.mean(axis=-2)
    h = np.swapaxes(src - cs[..., None, :], -1, -2) @ (dst - cd[..., None, :])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.swapaxes(vt, -1, -2) @ np.swapaxes(u, -1, -2)))
    fix = np.ones((*d.shape, 3))
    fix[..., 2] = np.where(d == 0, 1.0, d)
    rot = np.swapaxes(vt, -1, -2) @ (fix[..., :, None] * np.swapaxes(u, -1, -2))
    return rot, cd - (rot @ cs[..., None])[..., 0]


def companions(markers: np.ndarray, valid: np.ndarray, k: int) -> list[int]:
    """Columns of the markers that keep their distance to marker ``k``: a standard deviation of at most
    :data:`COMPANION_STD` over at least half of the frames where ``k`` is seen, seen in some frame where ``k`` is
    not; the :data:`COMPANIONS` best (deviation plus 2 % of the mean distance: the nearer of two alike), or none
    when fewer than three qualify."""
    both = valid & valid[:, k:k + 1]
    count = both.sum(axis=0)
    dist = np.where(both, np.linalg.norm(np.nan_to_num(markers - markers[:, k:k + 1]), axis=-1), 0.0)
    mean = dist.sum(axis=0) / np.maximum(count, 1)
    std = np.sqrt(np.maximum((dist**2).sum(axis=0) / np.maximum(count, 1) - mean**2, 0.0))
    seen_without = (valid & ~valid[:, k:k + 1]).any(axis=0)
    useful = (count >= max(10, valid[:, k].sum() / 2)) & seen_without & (std <= COMPANION_STD)
    useful[k] = False
    cols = np.flatnonzero(useful)
    best = cols[np.argsort(std[cols] + 0.02 * mean[cols], kind="stable")][:COMPANIONS]
    return [int(c) for c in best] if best.size >= 3 else []


def _interpolate(markers: np.ndarray, valid: np.ndarray, longest: int) -> None:
    """In place: every run of at most ``longest`` missing frames between two measured ones, linearly."""
    for k in np.flatnonzero(~valid.all(axis=0)):
        seen = np.flatnonzero(valid[:, k])
        if seen.size < 2:
            continue
        gap = np.diff(seen) - 1
        for i in np.flatnonzero((gap > 0) & (gap <= longest)):
            a, b = seen[i], seen[i + 1]
            w = (np.arange(a + 1, b) - a)[:, None] / (b - a)
            markers[a + 1:b, k] = (1 - w) * markers[a, k] + w * markers[b, k]
            valid[a + 1:b, k] = True


def _most_alike(reference: np.ndarray, query: np.ndarray) -> np.ndarray:
    """For each query frame (Q, V, 3), the indices (Q, C) of the :data:`CANDIDATES` reference frames (F, V, 3)
    whose visible markers have the most similar pairwise distances (the same deformation of the cluster, e.g.
    the same hip flexion), most alike first."""
    i, j = np.triu_indices(reference.shape[1], k=1)
    d_ref = np.linalg.norm(reference[:, i] - reference[:, j], axis=-1)  # (F, pairs)
    d_q = np.linalg.norm(query[:, i] - query[:, j], axis=-1)  # (Q, pairs)
    count = min(CANDIDATES, len(d_ref))
    out = np.empty((len(d_q), count), dtype=int)
    for a in range(0, len(d_q), 64):  # in chunks: (64, F, pairs) at a time
        cost = ((d_q[a:a + 64, None, :] - d_ref[None, :, :]) ** 2).sum(axis=-1)
        near = np.argpartition(cost, count - 1, axis=1)[:, :count]
        order = np.argsort(np.take_along_axis(cost, near, axis=1), axis=1, kind="stable")
        out[a:a + 64] = np.take_along_axis(near, order, axis=1)
    return out


def ranges(frames: np.ndarray, limit: int = 20) -> list[list[int]]:
    """Consecutive runs ``[first, last]`` of sorted frame indices (the first ``limit``)."""
    if not frames.size:
        return []
    breaks = np.flatnonzero(np.diff(frames) > 1)
    starts = np.r_[frames[0], frames[breaks + 1]]
    ends = np.r_[frames[breaks], frames[-1]]
    return [[int(a), int(b)] for a, b in zip(starts[:limit], ends[:limit], strict=True)]
