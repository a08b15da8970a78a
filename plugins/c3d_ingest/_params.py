"""The C3D parameter section, parsed directly (C3D User Guide, "The parameter section").

Layout: a 4-byte header (byte 3 is the processor type) then entries, each ``int8 name length`` (negative:
locked), ``int8 group id`` (negative: a group, positive: a parameter of group ``-id``), the name, an
``int16`` offset to the next entry counted from that word (0: the last entry), then for a group a
description, for a parameter ``int8 type`` (-1 char, 1 byte, 2 int16, 4 float), ``uint8`` dimension count,
the dimensions, the data and a description. A name length of 0 ends the section.

Quirks are kept, not fatal: a parameter that appears twice in a group keeps its FIRST value (the C3D
parsers of Vicon and BTK do the same) and is reported; groups may come after their parameters; an entry
whose offset leaves the section ends the parse there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plugins.c3d_ingest._numbers import float32, int16, uint16


@dataclass(frozen=True)
class Param:
    """One parameter: C3D type code, dimensions and raw bytes in the file's processor format."""

    type: int
    dims: tuple[int, ...]
    data: bytes
    proc: int

    def numbers(self) -> np.ndarray:
        """All elements as float64 (bytes as uint8, int16 words signed, floats converted)."""
        if self.type == 4:
            return float32(self.data[: len(self.data) // 4 * 4], self.proc)
        if self.type == 2:
            return int16(self.data[: len(self.data) // 2 * 2], self.proc).astype(np.float64)
        return np.frombuffer(self.data, dtype=np.uint8).astype(np.float64)

    def unsigned(self) -> np.ndarray:
        """Elements as unsigned integers (int16 words read as uint16, the C3D rule for counts)."""
        if self.type == 2:
            return uint16(self.data[: len(self.data) // 2 * 2], self.proc)
        return np.rint(self.numbers()).astype(np.int64)

    def first(self) -> float | None:
        """The first element as a number, None when the parameter is empty or text."""
        values = self.numbers() if self.type != -1 else np.array([])
        return float(values[0]) if values.size else None

    def count(self) -> int | None:
        """The first element as a count (int16 read unsigned, float rounded), None when empty."""
        if self.type == -1:
            return None
        values = self.unsigned() if self.type == 2 else self.numbers()
        if not values.size or not np.isfinite(values[0]):
            return None
        return int(values[0])

    def strings(self) -> list[str]:
        """A character parameter as its strings (first dimension is the length), trailing blanks removed."""
        if self.type != -1:
            return []
        text = self.data.decode("latin-1")
        if len(self.dims) == 0:
            return [text.rstrip(" \x00")]
        width = self.dims[0]
        if width == 0:
            return []
        n = len(text) // width
        return [text[i * width:(i + 1) * width].rstrip(" \x00").strip() for i in range(n)]

    def text(self) -> str:
        """A character parameter as one string."""
        return " ".join(self.strings()).strip()


@dataclass
class Parameters:
    """Parameters by ``GROUP:NAME`` (upper case) and the quirks met while parsing them."""

    items: dict[str, Param] = field(default_factory=dict)
    quirks: list[str] = field(default_factory=list)

    def get(self, key: str) -> Param | None:
        return self.items.get(key.upper())

    def number(self, key: str) -> float | None:
        p = self.get(key)
        return p.first() if p is not None else None

    def count(self, key: str) -> int | None:
        p = self.get(key)
        return p.count() if p is not None else None

    def strings(self, key: str) -> list[str]:
        p = self.get(key)
        return p.strings() if p is not None else []

    def groups(self) -> set[str]:
        return {k.split(":", 1)[0] for k in self.items}


def parse_parameters(section: bytes, proc: int) -> Parameters:
    """Parse the parameter section ``section`` (starting at its 4-byte header) in processor format ``proc``."""
    groups: dict[int, str] = {}
    raw: list[tuple[int, str, Param]] = []
    quirks: list[str] = []
    pos = 4
    end = len(section)
    while pos + 2 <= end:
        nlen = abs(_s8(section[pos]))
        gid = _s8(section[pos + 1])
        if nlen == 0 or gid == 0:
            break
        name_end = pos + 2 + nlen
        if name_end + 2 > end:
            break
        name = section[pos + 2:name_end].decode("latin-1").strip().upper()
        offset = int(int16(section[name_end:name_end + 2], proc)[0])
        body = name_end + 2
        if gid < 0:
            groups.setdefault(-gid, name)
        else:
            param = _param(section, body, end, proc)
            if param is not None:
                raw.append((gid, name, param))
        if offset <= 0:
            break
        nxt = name_end + offset
        if nxt <= pos or nxt > end:
            quirks.append(f"parameter section: the entry after {name} points outside the section; parsing "
                          "stopped there")
            break
        pos = nxt
    out = Parameters(quirks=quirks)
    seen: dict[str, int] = {}
    for gid, name, param in raw:
        key = f"{groups.get(gid, f'GROUP{gid}')}:{name}"
        seen[key] = seen.get(key, 0) + 1
        out.items.setdefault(key, param)
    for key, n in seen.items():
        if n > 1:
            out.quirks.append(f"parameter {key} appears {n} times; the first is kept")
    return out


def _param(section: bytes, body: int, end: int, proc: int) -> Param | None:
    if body + 2 > end:
        return None
    ptype = _s8(section[body])
    ndim = section[body + 1]
    dims = tuple(section[body + 2:body + 2 + ndim])
    if len(dims) != ndim or ptype not in (-1, 1, 2, 4):
        return None
    size = abs(ptype) * int(np.prod(dims, dtype=np.int64)) if ndim else abs(ptype)
    start = body + 2 + ndim
    if start + size > end:
        return None
    return Param(type=ptype, dims=dims, data=bytes(section[start:start + size]), proc=proc)


def _s8(byte: int) -> int:
    return byte - 256 if byte > 127 else byte
