"""Vectorised read of the C3D point block: one numpy pass over all frames, any processor type.

Each frame holds ``points`` groups of four words (X, Y, Z, residual/camera word) followed by the analog
words, which are skipped. Float files (negative POINT:SCALE) store 32-bit floats, integer files int16
words multiplied by |scale|. A sample is invalid when its fourth word is negative (C3D User Guide: the
residual -1 marks an invalid point) or a coordinate is not finite.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, BinaryIO

import numpy as np

from plugins.c3d_ingest._numbers import DEC, INTEL, SGI, int16, native_float32


@dataclass(frozen=True)
class PointBlock:
    """Where and how the point data are stored."""

    data_start: int
    """byte offset of the first frame"""
    points: int
    is_float: bool
    scale: float
    analog_words: int
    """analog words per frame (skipped)"""
    proc: int

    @property
    def word(self) -> int:
        return 4 if self.is_float else 2

    @property
    def stride(self) -> int:
        """Bytes per frame."""
        return (4 * self.points + self.analog_words) * self.word


def decode_points(raw: bytes | np.ndarray, block: PointBlock, frames: int) -> tuple[np.ndarray, np.ndarray]:
    """Coordinates (T, K, 3) in file units and validity (T, K) of the first ``frames`` frames in ``raw``."""
    k = block.points
    data = np.frombuffer(raw, dtype=np.uint8, count=frames * block.stride).reshape(frames, block.stride)
    point_bytes = data[:, : 4 * k * block.word] if block.analog_words else data
    point_bytes = point_bytes.reshape(-1)
    if block.is_float:
        words = native_float32(point_bytes, block.proc).reshape(frames, k, 4)
        xyz = words[..., :3].astype(np.float64)
        last = words[..., 3]
        with np.errstate(invalid="ignore"):
            invalid = ~np.isfinite(last) | (last <= -1.0)
    else:
        words_i = int16(point_bytes, block.proc).reshape(frames, k, 4)
        # scaled in double precision, then rounded to float32 as C3D readers store them (c3d, ezc3d, BTK)
        xyz = (words_i[..., :3] * abs(block.scale)).astype(np.float32).astype(np.float64)
        invalid = words_i[..., 3] < 0
    invalid = invalid | ~np.all(np.isfinite(xyz), axis=-1)
    return xyz, ~invalid


def read_block(handle: BinaryIO, block: PointBlock, promised: int) -> tuple[np.ndarray, np.ndarray]:
    """Read up to ``promised`` complete frames from ``handle`` (fewer when the file ends early)."""
    handle.seek(block.data_start)
    raw = handle.read(max(promised, 0) * block.stride)
    frames = min(promised, len(raw) // block.stride) if block.stride else 0
    return decode_points(raw, block, frames)


def read_points(reader: Any, handle: BinaryIO) -> tuple[np.ndarray, np.ndarray, int]:
    """The same read driven by a ``c3d.Reader`` (kept for cross-checks against that package).

    Returns coordinates (T, K, 3) in file units, validity (T, K) and the frame count the header promises.
    """
    promised = int(reader.last_frame) - int(reader.first_frame) + 1
    dtypes = reader._dtypes
    proc = DEC if dtypes.is_dec else SGI if dtypes.is_mips else INTEL
    block = PointBlock(data_start=(int(reader.header.data_block) - 1) * 512, points=int(reader.point_used),
                       is_float=float(reader.point_scale) < 0, scale=float(reader.point_scale),
                       analog_words=int(reader.analog_used) * int(reader.analog_per_frame), proc=proc)
    xyz, ok = read_block(handle, block, promised)
    return xyz, ok, promised
