"""A C3D file read whole: points in file units, validity, labels, rate, frames and the quirks met.

Refusals are one-line DataErrors naming the file and the fix: not C3D, no points, no frames, truncated
beyond the ``truncated`` policy. Any other failure while parsing damaged bytes is turned into the same
"not a readable C3D file" error, never another exception.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.errors import DataError
from plugins.c3d_ingest._labels import point_labels
from plugins.c3d_ingest._layout import read_layout
from plugins.c3d_ingest._numbers import PROCESSORS
from plugins.c3d_ingest._params import Parameters
from plugins.c3d_ingest._points import decode_points

AUTO_MISSING_FRACTION = 0.01
"""``truncated = "auto"`` reads a file missing at most this fraction of its promised frames (at least 1)."""


@dataclass(frozen=True)
class C3dFile:
    """What the ingester needs from a C3D file."""

    xyz: np.ndarray
    """(T, K, 3) coordinates in file units"""
    valid: np.ndarray
    """(T, K) False where the residual word marks the sample invalid or a coordinate is not finite"""
    labels: list[str]
    rate: float
    first_frame: int
    promised: int
    units: str
    y_screen: str | None
    processor: str
    params: Parameters
    quirks: list[str]


def read_c3d(source: Path, truncated: str = "auto") -> C3dFile:
    """Read ``source``; ``truncated`` is "auto", "read" or "error" (see :data:`AUTO_MISSING_FRACTION`)."""
    try:
        data = source.read_bytes()
    except OSError as exc:
        raise DataError.in_file(source, f"cannot read the file ({exc.strerror or exc})", "check the path") from None
    try:
        return _read(data, source, truncated)
    except DataError:
        raise
    except Exception as exc:  # damaged bytes can break any assumption of the layout
        raise DataError.in_file(source, f"not a readable C3D file ({type(exc).__name__}: {exc})",
                                "check that the file is complete and really C3D") from None


def _read(data: bytes, source: Path, truncated: str) -> C3dFile:
    layout = read_layout(data, source)
    quirks = list(layout.quirks)
    block = layout.block
    if block.points == 0:
        raise DataError.in_file(source, "no points (POINT:USED is 0: the file holds no marker trajectories)",
                                "export the file with its 3D points")
    if not np.isfinite(layout.rate) or layout.rate <= 0:
        raise DataError.in_file(source, "no frame rate (header and POINT:RATE are 0)",
                                "re-export the file with its point rate")
    count = min(layout.promised, layout.available)
    if count <= 0:
        raise DataError.in_file(source, "the C3D file holds no point frames", "re-export the file with its frames",
                                frames=0)
    if count < layout.promised:
        missing = layout.promised - count
        allowed = {"read": layout.promised, "error": 0}.get(
            truncated, max(1, int(AUTO_MISSING_FRACTION * layout.promised)))
        if missing > allowed:
            raise DataError(f"{source}: truncated: header promises {layout.promised} frames, file holds {count}; "
                            "re-export or re-copy the file, or set [ingest] truncated = \"read\" to read the "
                            f"{count} frames there", path=str(source), frames=count)
        quirks.append(f"the file ends {missing} frame{'s' if missing > 1 else ''} early: read the {count} of "
                      f"{layout.promised} promised frames it holds")
    xyz, valid = decode_points(data[block.data_start:], block, count)
    labels = point_labels(layout.params, block.points, quirks)
    units = layout.params.get("POINT:UNITS")
    screen = layout.params.get("POINT:Y_SCREEN")
    return C3dFile(xyz=xyz, valid=valid, labels=labels, rate=layout.rate, first_frame=layout.first_frame,
                   promised=layout.promised, units=units.text() if units is not None else "",
                   y_screen=screen.text() if screen is not None and screen.type == -1 else None,
                   processor=PROCESSORS[layout.proc], params=layout.params, quirks=quirks)
