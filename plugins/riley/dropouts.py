"""Marker dropouts: a missing marker of a rigid cluster is rebuilt from the cluster's visible markers.

A cluster is a group of markers on one segment that keep their distances (the markers of a marker set's rigid
``[frames.*]`` segment frames, :meth:`~plugins.riley.markerset.MarkerSet.rigid_frames`, every keypoint averaged
from three or more markers, and any ``clusters`` the set lists). In a frame where some of a cluster's markers are
missing but at least three are visible, the rigid motion (Kabsch: rotation and translation, least squares) that
takes the visible markers from a frame in which the whole cluster was seen to this frame is applied to the missing
ones; that frame is the one whose visible markers are most alike in their distances (the same deformation of the
soft tissue, not just the nearest in time). Markers that
cannot be rebuilt stay invalid (the keypoints that need them get zero weight in those frames).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from pipeline.artifacts import Motion
from plugins.riley.markerset import MarkerSet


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
    """``motion`` with rebuilt markers marked valid, and per dropped marker: frames missing, frames rebuilt,
    and the missing frame ranges ``[first, last]`` (frame indices of ``motion``)."""
    markers, valid = np.array(motion.markers), np.array(motion.valid)
    missing_before = ~valid
    for cols in clusters_of(ms, motion.labels):
        ok = valid[:, cols]
        full = np.flatnonzero(ok.all(axis=1))
        todo = np.flatnonzero(~ok.all(axis=1) & (ok.sum(axis=1) >= 3))
        if not full.size or not todo.size:
            continue
        for pattern in np.unique(ok[todo], axis=0):  # one visibility pattern at a time
            frames = todo[(ok[todo] == pattern).all(axis=1)]
            c_seen, c_lost = np.asarray(cols)[pattern], np.asarray(cols)[~pattern]
            ref = full[_most_alike(markers[full][:, c_seen], markers[frames][:, c_seen])]
            for t, r in zip(frames, ref, strict=True):
                rot, shift = kabsch(markers[r, c_seen], markers[t, c_seen])
                markers[t, c_lost] = markers[r, c_lost] @ rot.T + shift
                valid[t, c_lost] = True
    report: dict[str, dict[str, object]] = {}
    for k in np.flatnonzero(missing_before.any(axis=0)):
        lost = np.flatnonzero(missing_before[:, k])
        report[motion.labels[k]] = {"frames_missing": int(lost.size), "frames_rebuilt": int(valid[lost, k].sum()),
                                    "ranges": ranges(lost)}
    return dataclasses.replace(motion, markers=markers, valid=valid), report


def _most_alike(reference: np.ndarray, query: np.ndarray) -> np.ndarray:
    """For each query frame (Q, V, 3), the index of the reference frame (F, V, 3) whose visible markers have
    the most similar pairwise distances (the same deformation of the cluster, e.g. the same hip flexion)."""
    i, j = np.triu_indices(reference.shape[1], k=1)
    d_ref = np.linalg.norm(reference[:, i] - reference[:, j], axis=-1)  # (F, pairs)
    d_q = np.linalg.norm(query[:, i] - query[:, j], axis=-1)  # (Q, pairs)
    out = np.empty(len(d_q), dtype=int)
    for a in range(0, len(d_q), 64):  # in chunks: (64, F, pairs) at a time
        cost = ((d_q[a:a + 64, None, :] - d_ref[None, :, :]) ** 2).sum(axis=-1)
        out[a:a + 64] = np.argmin(cost, axis=1)
    return out


def ranges(frames: np.ndarray, limit: int = 20) -> list[list[int]]:
    """Consecutive runs ``[first, last]`` of sorted frame indices (the first ``limit``)."""
    if not frames.size:
        return []
    breaks = np.flatnonzero(np.diff(frames) > 1)
    starts = np.r_[frames[0], frames[breaks + 1]]
    ends = np.r_[frames[breaks], frames[-1]]
    return [[int(a), int(b)] for a, b in zip(starts[:limit], ends[:limit], strict=True)]
