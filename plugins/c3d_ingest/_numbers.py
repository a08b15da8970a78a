"""Numbers in the three C3D processor formats (C3D User Guide, "processor type" of the parameter section).

- Intel (84): little-endian int16 and IEEE float32;
- DEC (85): little-endian int16, floats in VAX F-float (two little-endian 16-bit words, high word first,
  exponent bias 128 with the hidden bit at 0.5): swapped into IEEE bits and divided by 4, exponent 0 is 0;
- SGI/MIPS (86): big-endian int16 and IEEE float32.
"""

from __future__ import annotations

import numpy as np

INTEL, DEC, SGI = 84, 85, 86
PROCESSORS = {INTEL: "Intel", DEC: "DEC", SGI: "SGI/MIPS"}


def int16(raw: bytes | np.ndarray, proc: int) -> np.ndarray:
    """Signed 16-bit words of ``raw`` (bytes or a uint8 array whose length is even)."""
    return np.frombuffer(_bytes(raw), dtype=">i2" if proc == SGI else "<i2").astype(np.int64)


def uint16(raw: bytes | np.ndarray, proc: int) -> np.ndarray:
    """Unsigned 16-bit words of ``raw``."""
    return np.frombuffer(_bytes(raw), dtype=">u2" if proc == SGI else "<u2").astype(np.int64)


def float32(raw: bytes | np.ndarray, proc: int) -> np.ndarray:
    """32-bit floats of ``raw`` as float64 (DEC F-floats converted exactly, exponent 0 read as 0)."""
    return native_float32(raw, proc).astype(np.float64)


def native_float32(raw: bytes | np.ndarray, proc: int) -> np.ndarray:
    """32-bit floats of ``raw`` as a native float32 array (a view where the byte order allows)."""
    data = _bytes(raw)
    if proc == SGI:
        return np.frombuffer(data, dtype=">f4").astype(np.float32)
    if proc != DEC:
        return np.frombuffer(data, dtype="<f4")
    words = np.frombuffer(data, dtype="<u2").reshape(-1, 2).astype(np.uint32)
    bits = (words[:, 0] << 16) | words[:, 1]
    value = (bits.view(np.float32).astype(np.float64) / 4.0).astype(np.float32)  # exact: a shift of exponent
    value[(bits & 0x7F800000) == 0] = 0.0
    return value


def _bytes(raw: bytes | np.ndarray) -> bytes | np.ndarray:
    if isinstance(raw, np.ndarray):
        return np.ascontiguousarray(raw, dtype=np.uint8)
    return raw
