"""Header, parameters and the point-block layout of a C3D file, reconciled (C3D User Guide, "The header").

Header words (16-bit, 1-based): 1 parameter block and key 0x50, 2 points per frame, 3 analog words per
frame, 4 first frame, 5 last frame, 7-8 scale (float), 9 first data block, 10 analog samples per frame,
11-12 frame rate (float). The processor type is byte 4 of the parameter section.

Where the header and the parameters disagree (point count, scale, analog words, data start), every
combination is a candidate layout: those that put the data inside the file are kept, and of those the
one whose points move least from frame to frame wins. What was decided is returned as quirks.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import DataError
from plugins.c3d_ingest._numbers import DEC, INTEL, PROCESSORS, SGI, float32, uint16
from plugins.c3d_ingest._params import Parameters, parse_parameters
from plugins.c3d_ingest._points import PointBlock, decode_points

_SCORE_FRAMES = 240


@dataclass
class Layout:
    """Everything needed to read the points, and the frame count the file promises."""

    proc: int
    params: Parameters
    block: PointBlock
    first_frame: int
    promised: int
    available: int
    rate: float
    quirks: list[str] = field(default_factory=list)


def read_layout(data: bytes, source: object) -> Layout:
    """The layout of the C3D bytes ``data``; DataError naming ``source`` when it is not a C3D file."""
    if len(data) < 512 or data[1] != 0x50 or data[0] < 2:
        raise DataError.in_file(source, "not a readable C3D file (no C3D header: byte 2 is not 0x50)",
                                "check that the file is complete and really C3D")
    param_start = (data[0] - 1) * 512
    if param_start + 4 > len(data):
        raise DataError.in_file(source, "not a readable C3D file (the parameter section is missing)",
                                "check that the file is complete and really C3D")
    quirks: list[str] = []
    proc = _processor(data, param_start, quirks)
    words = uint16(data[:24], proc)
    hdr_points, hdr_analog, hdr_first, hdr_last, _, _, _, hdr_start, _ = (int(w) for w in words[1:10])
    hdr_scale, hdr_rate = (float(v) for v in float32(data[12:16] + data[20:24], proc))
    blocks = max(int(data[param_start + 2]), 1)
    section_end = max(param_start + blocks * 512, (hdr_start - 1) * 512 if hdr_start > data[0] else 0)
    params = parse_parameters(data[param_start:min(section_end, len(data))], proc)
    quirks += params.quirks
    rate = _rate(hdr_rate, params, quirks)
    candidates = _candidates(params, hdr_points, hdr_analog, hdr_scale, hdr_start, rate, proc, data[0] + blocks,
                             quirks)
    header_count = hdr_last - hdr_first + 1 if hdr_last >= hdr_first else hdr_last + 65536 - hdr_first + 1
    chosen = _choose(data, candidates, header_count)
    if len(set(candidates)) > 1:
        quirks.append(_describe(chosen, candidates))
    available = (len(data) - chosen.data_start) // chosen.stride if chosen.stride else 0
    per_block = 512 // chosen.stride + 1 if chosen.stride else 0
    first, promised = _frames(params, hdr_first, header_count, available, per_block, quirks)
    return Layout(proc=proc, params=params, block=chosen, first_frame=first, promised=promised,
                  available=max(available, 0), rate=rate, quirks=quirks)


def _processor(data: bytes, param_start: int, quirks: list[str]) -> int:
    proc = data[param_start + 3]
    if proc in PROCESSORS:
        if proc != INTEL:
            quirks.append(f"processor type {PROCESSORS[proc]} ({proc}): numbers converted")
        return int(proc)
    # no valid processor byte: the byte order that gives a sane first/last frame and data block wins
    little, big = uint16(data[:20], INTEL), uint16(data[:20], SGI)
    guess = SGI if _sane(big) and not _sane(little) else INTEL
    if guess == INTEL and not -1e6 < float(float32(data[12:16], INTEL)[0]) < 1e6:
        guess = DEC
    quirks.append(f"processor type byte is {proc} (not 84-86); read as {PROCESSORS[guess]}")
    return guess


def _sane(words: np.ndarray) -> bool:
    return bool(1 <= words[3] <= words[4] and words[8] >= 2 and words[1] < 32768)


def _rate(hdr_rate: float, params: Parameters, quirks: list[str]) -> float:
    par = params.number("POINT:RATE")
    if np.isfinite(hdr_rate) and hdr_rate > 0:
        if par is not None and np.isfinite(par) and par > 0 and not np.isclose(par, hdr_rate, rtol=1e-4):
            quirks.append(f"header frame rate {hdr_rate:g} Hz differs from POINT:RATE {par:g} Hz; the header's "
                          "is used")
        return float(hdr_rate)
    if par is not None and np.isfinite(par) and par > 0:
        quirks.append(f"header frame rate is {hdr_rate:g}; POINT:RATE {par:g} Hz is used")
        return float(par)
    return float("nan")


def _candidates(params: Parameters, hdr_points: int, hdr_analog: int, hdr_scale: float, hdr_start: int,
                rate: float, proc: int, min_block: int, quirks: list[str]) -> list[PointBlock]:
    points = {hdr_points}
    used = params.count("POINT:USED")
    if used is not None:
        points = {used} | ({hdr_points} if hdr_points != used else set())
    scales = [s for s in (params.number("POINT:SCALE"), hdr_scale) if s is not None and np.isfinite(s) and s != 0]
    formats = {(True, -1.0) if s < 0 else (False, s) for s in scales[:1]}
    formats |= {(True, -1.0) if s < 0 else (False, s) for s in scales[1:] if (s < 0) != (scales[0] < 0)}
    if not formats:
        formats = {(True, -1.0)}
        quirks.append("no usable point scale (header and POINT:SCALE are 0); read as float")
    analog = {hdr_analog}
    a_used, a_rate = params.count("ANALOG:USED"), params.number("ANALOG:RATE")
    if a_used is not None and a_rate is not None and np.isfinite(a_rate) and np.isfinite(rate) and rate > 0:
        analog.add(a_used * max(round(a_rate / rate), 0) if a_used else 0)
    starts = {hdr_start}
    par_start = params.count("POINT:DATA_START")
    if par_start is not None and par_start >= min_block:
        starts.add(par_start)
    if len(starts) > 1 and any(s >= min_block for s in starts):
        starts = {s for s in starts if s >= min_block}
    return [PointBlock(data_start=max(s - 1, 0) * 512, points=k, is_float=is_float, scale=scale, analog_words=a,
                       proc=proc)
            for k, (is_float, scale), a, s in itertools.product(sorted(points), sorted(formats), sorted(analog),
                                                                sorted(starts))]


def _choose(data: bytes, candidates: list[PointBlock], promised: int) -> PointBlock:
    if len(candidates) == 1:
        return candidates[0]
    fits = [c for c in candidates if c.points > 0 and c.data_start < len(data)
            and (len(data) - c.data_start) // c.stride >= max(promised, 1)]
    pool = fits or [c for c in candidates if c.points > 0 and c.data_start < len(data)] or candidates
    return min(pool, key=lambda c: _roughness(data, c))


def _roughness(data: bytes, block: PointBlock) -> float:
    """Median frame-to-frame step of valid coordinates over their median magnitude (misreads are rough)."""
    if block.stride == 0:
        return float("inf")
    frames = min(_SCORE_FRAMES, (len(data) - block.data_start) // block.stride)
    if frames < 2:
        return float("inf")
    xyz, ok = decode_points(data[block.data_start:], block, frames)
    both = ok[1:] & ok[:-1]
    if both.sum() < 3:
        return float("inf")
    step = np.abs(np.diff(xyz, axis=0))[both]
    size = np.abs(xyz[1:][both])
    return float(np.median(step) / (np.median(size) + 1e-9)) + (1.0 - float(ok.mean()))


def _describe(chosen: PointBlock, candidates: list[PointBlock]) -> str:
    parts = []
    for what, attr in (("points per frame", "points"), ("analog words per frame", "analog_words"),
                       ("data start byte", "data_start"), ("float format", "is_float")):
        values = sorted({getattr(c, attr) for c in candidates})
        if len(values) > 1:
            parts.append(f"{what} {' or '.join(str(v) for v in values)}: {getattr(chosen, attr)} used")
    return ("header and parameters disagree (" + "; ".join(parts) + ", the layout whose points are continuous); "
            "the analog data are not read")


def _frames(params: Parameters, hdr_first: int, header_count: int, available: int, per_block: int,
            quirks: list[str]) -> tuple[int, int]:
    """(first frame, promised frames). The header's 16-bit count is replaced by a parameter's
    (TRIAL:ACTUAL_START/END_FIELD, POINT:LONG_FRAMES, POINT:FRAMES) only where the file bears it out: the
    header count is capped (last frame 65535) and the file holds the parameter's frames, or the file ends
    within one block of the parameter's count."""
    first = hdr_first
    start, end = _pair(params, "TRIAL:ACTUAL_START_FIELD"), _pair(params, "TRIAL:ACTUAL_END_FIELD")
    others: list[tuple[int, str, int]] = []
    if start is not None and end is not None and end >= start:
        others.append((end - start + 1, "TRIAL:ACTUAL_START/END_FIELD", start))
    for key in ("POINT:LONG_FRAMES", "POINT:FRAMES"):
        n = params.count(key)
        if n is not None and n > 0:
            others.append((n, key, first))
    capped = hdr_first + header_count - 1 >= 65535
    for n, key, start_frame in sorted(others, reverse=True):
        if n == header_count or n > available:
            continue
        ends_there = available - n <= per_block
        if (capped and n > header_count) or (ends_there and (header_count > available or n > header_count)):
            quirks.append(f"{key} gives {n} frames, the header {header_count}; the file holds {n}: {key} used")
            return start_frame, n
    return first, header_count


def _pair(params: Parameters, key: str) -> int | None:
    p = params.get(key)
    if p is None or p.type != 2 or len(p.data) < 4:
        return None
    lo, hi = (int(w) for w in p.unsigned()[:2])
    return lo + hi * 65536
