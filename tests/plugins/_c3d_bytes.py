"""Write C3D bytes with the quirks that real files have and ``c3d.Writer`` cannot produce.

Follows the C3D User Guide layout: a 512-byte header block, the parameter section (4-byte header whose
fourth byte is the processor type, then group and parameter entries), then the frames (per point four
words X, Y, Z and the residual word, then the analog words). Numbers are written for the processor asked
for: Intel (84) little-endian IEEE, DEC (85) little-endian int16 and VAX F-floats, SGI (86) big-endian.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import numpy as np

INTEL, DEC, SGI = 84, 85, 86

STANDING_MM = {  # a person standing, z up, millimetres (x forward, y left)
    "LFHD": (60, 70, 1700), "RFHD": (60, -70, 1700), "LBHD": (-60, 70, 1680), "RBHD": (-60, -70, 1680),
    "C7": (-80, 0, 1450), "LASI": (80, 120, 950), "RASI": (80, -120, 950), "LKNE": (40, 110, 500),
    "RKNE": (40, -110, 500), "LANK": (-20, 100, 80), "RANK": (-20, -100, 80), "LTOE": (120, 100, 40),
    "RTOE": (120, -100, 40), "LHEE": (-60, 100, 50), "RHEE": (-60, -100, 50),
}


def standing_subject(frames: int = 60, rate: float = 100.0, seed: int = 0) -> tuple[list[str], np.ndarray]:
    """Labels and (T, K, 3) mm points of a subject walking forward (x) at 1 m/s, z up, with a little noise."""
    rng = np.random.default_rng(seed)
    labels = list(STANDING_MM)
    base = np.array([STANDING_MM[k] for k in labels], dtype=float)
    t = np.arange(frames) / rate
    offset = np.stack([1000.0 * t, 30.0 * np.sin(2 * np.pi * t), 10.0 * np.sin(4 * np.pi * t)], axis=-1)
    pts = base[None] + offset[:, None] + rng.normal(0.0, 0.5, size=(frames, len(labels), 3))
    return labels, np.round(pts, 3)


def _f32(values: list[float] | np.ndarray, proc: int) -> bytes:
    arr = np.asarray(values, dtype=np.float64).ravel()
    if proc == SGI:
        return arr.astype(">f4").tobytes()
    if proc != DEC:
        return arr.astype("<f4").tobytes()
    ieee = (arr * 4.0).astype("<f4").view("<u4")  # VAX F = IEEE bits of 4x, 16-bit words swapped
    ieee = np.where(arr == 0.0, 0, ieee).astype(np.uint32)
    swapped = ((ieee & 0xFFFF) << 16) | (ieee >> 16)
    return swapped.astype("<u4").tobytes()


def _i16(values: list[int] | np.ndarray, proc: int) -> bytes:
    """16-bit words: negative values as int16, 32768-65535 as their uint16 bit pattern."""
    words = np.asarray(values, dtype=np.int64).ravel() & 0xFFFF
    return words.astype(">u2" if proc == SGI else "<u2").tobytes()


@dataclass
class C3dSpec:
    """What to write. ``points`` are (T, K, 3) in file units; ``residual`` (T, K) negative marks invalid."""

    points: np.ndarray
    labels: list[str] | None
    rate: float = 100.0
    first_frame: int = 1
    proc: int = INTEL
    scale: float = -1.0
    """negative: float data; positive: int16 words times scale"""
    units: str = "mm"
    residual: np.ndarray | None = None
    used: int | None = None
    """POINT:USED (default K)"""
    header_points: int | None = None
    analog_words: int = 0
    """analog words per frame actually written"""
    header_analog: int | None = None
    """header word 3 (default analog_words)"""
    analog_used: int = 0
    analog_rate: float = 0.0
    y_screen: str | None = None
    x_screen: str | None = None
    extra: list[tuple[str, str, object]] = field(default_factory=list)
    """(group, name, value) parameters appended (a repeat of an existing name makes a duplicate)"""
    header_last: int | None = None
    """header word 5 (default first + frames - 1, which must then fit 16 bits)"""
    frames_written: int | None = None
    """frames whose bytes are written (default all); fewer makes a file that ends early"""
    pad: bool = True
    """pad the last block to 512 bytes"""


GROUPS = {"POINT": 1, "ANALOG": 2, "TRIAL": 3, "SUBJECTS": 4}


def _entry(name: str, gid: int, value: object, proc: int) -> bytes:
    if isinstance(value, str):
        ptype, dims, data = -1, [len(value)], value.encode("latin-1")
    elif isinstance(value, list) and all(isinstance(v, str) for v in value):
        width = max([len(v) for v in value] + [1])
        ptype, dims = -1, [width, len(value)]
        data = b"".join(v.ljust(width).encode("latin-1") for v in value)
    elif isinstance(value, list) and all(isinstance(v, int) for v in value):
        ptype, dims, data = 2, [len(value)], _i16(value, proc)
    elif isinstance(value, float):
        ptype, dims, data = 4, [], _f32([value], proc)
    elif isinstance(value, int):
        ptype, dims, data = 2, [], _i16([value], proc)
    else:
        raise TypeError(value)
    body = struct.pack("bB", ptype, len(dims)) + bytes(dims) + data + b"\x00"
    raw = name.encode()
    offset = 2 + len(body)
    return struct.pack("bb", len(raw), gid) + raw + _i16([offset], proc) + body


def _group(name: str, gid: int, proc: int) -> bytes:
    raw = name.encode()
    return struct.pack("bb", len(raw), -gid) + raw + _i16([3], proc) + b"\x00"


def _params(spec: C3dSpec, frames: int, data_start: int) -> list[tuple[str, str, object]]:
    k = spec.points.shape[1]
    items: list[tuple[str, str, object]] = [
        ("POINT", "USED", spec.used if spec.used is not None else k), ("POINT", "SCALE", float(spec.scale)),
        ("POINT", "RATE", float(spec.rate)), ("POINT", "DATA_START", data_start),
        ("POINT", "FRAMES", min(frames, 65535)),
        ("POINT", "UNITS", spec.units),
    ]
    if spec.labels is not None:
        for i in range(0, max(len(spec.labels), 1), 255):
            items.append(("POINT", "LABELS" if i == 0 else f"LABELS{i // 255 + 1}", spec.labels[i:i + 255]))
    if spec.x_screen is not None:
        items.append(("POINT", "X_SCREEN", spec.x_screen))
    if spec.y_screen is not None:
        items.append(("POINT", "Y_SCREEN", spec.y_screen))
    items += [("ANALOG", "USED", spec.analog_used), ("ANALOG", "RATE", float(spec.analog_rate))]
    return items + list(spec.extra)


def c3d_bytes(spec: C3dSpec) -> bytes:
    """The bytes of a C3D file as ``spec`` says."""
    proc = spec.proc
    frames, k, _ = spec.points.shape

    def section(data_start: int) -> bytes:
        return (b"".join(_group(g, gid, proc) for g, gid in GROUPS.items())
                + b"".join(_entry(n, GROUPS[g], v, proc) for g, n, v in _params(spec, frames, data_start))
                + b"\x00" * 4)

    blocks = -(-(4 + len(section(0))) // 512)  # DATA_START is one int16 word: its value leaves the size alone
    data_start = 2 + blocks
    params = (struct.pack("BBBB", 0, 0x50, blocks, proc) + section(data_start)).ljust(blocks * 512, b"\x00")
    header = bytearray(512)
    header[0], header[1] = 2, 0x50
    analog_hdr = spec.header_analog if spec.header_analog is not None else spec.analog_words
    per_frame = spec.analog_words // spec.analog_used if spec.analog_used else 0
    last = spec.header_last if spec.header_last is not None else spec.first_frame + frames - 1
    words = [spec.header_points if spec.header_points is not None else k, analog_hdr, spec.first_frame, last, 0]
    header[2:12] = _i16(words, proc)
    header[12:16] = _f32([spec.scale], proc)
    header[16:20] = _i16([data_start, per_frame], proc)
    header[20:24] = _f32([spec.rate], proc)
    return bytes(header) + bytes(params) + _frames(spec)


def _frames(spec: C3dSpec) -> bytes:
    pts = np.asarray(spec.points, dtype=np.float64)
    frames, k, _ = pts.shape
    res = spec.residual if spec.residual is not None else np.ones((frames, k))
    n = frames if spec.frames_written is None else spec.frames_written
    out = []
    for t in range(n):
        if spec.scale < 0:
            words = np.concatenate([pts[t], res[t][:, None]], axis=1)
            out.append(_f32(words, spec.proc) + _f32(np.zeros(spec.analog_words), spec.proc))
        else:
            ints = np.concatenate([np.rint(pts[t] / spec.scale), res[t][:, None]], axis=1)
            out.append(_i16(ints, spec.proc) + _i16(np.zeros(spec.analog_words, int), spec.proc))
    raw = b"".join(out)
    if spec.pad and len(raw) % 512:
        raw += b"\x00" * (512 - len(raw) % 512)
    return raw
