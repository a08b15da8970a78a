"""``trc`` ingester: OpenSim TRC marker files into a Motion, metres, z up.

Layout (tab separated)::

    PathFileType  4  (X/Y/Z)  <name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    <values of the keys above>
    Frame#  Time  <marker 1>  ""  ""  <marker 2> ...
    ""  ""  X1  Y1  Z1  X2 ...
    (optional blank line)
    <frame>  <time [s]>  x y z per marker ...

- rate = DataRate [Hz]; ``first_frame`` = the first Frame# value; Frame# must count up by one;
- units from the header's Units (mm, cm, m; or the config) converted to metres;
- an empty or NaN cell makes that marker's sample invalid (NaN, ``valid`` False), never dropped;
- the up axis is taken from the config or detected (the axis of largest body extent) and reported.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import Motion
from pipeline.axes import LENGTH_UNITS, detect_up_axis, to_z_up
from pipeline.errors import DataError
from pipeline.gaps import GapOptions
from pipeline.stages import Ingester, StageContext
from pipeline.store import file_sha256

UNIT_SCALE = LENGTH_UNITS
UNIT_NAMES = {"millimeters": "mm", "millimetres": "mm", "centimeters": "cm", "centimetres": "cm",
              "meters": "m", "metres": "m", "meter": "m", "metre": "m"}
REQUIRED_KEYS = ("DataRate", "NumFrames", "NumMarkers", "Units")


@dataclass(frozen=True)
class TrcIngesterConfig(GapOptions):
    up_axis: Literal["auto", "x", "y", "z"] = "auto"
    """Vertical axis of the file; "auto" detects it from the marker cloud's largest extent."""
    units: Literal["auto", "mm", "cm", "m"] = "auto"
    """Length unit of the file; "auto" reads the header's Units."""
    plot: bool = False
    """Write markers.png beside the artifact."""


_fail = DataError.in_file


def _header(source: Path, lines: list[str]) -> dict[str, str]:
    """The key/value header (lines 2 and 3) after checking line 1 is a TRC PathFileType line."""
    if not lines or not "".join(lines).strip():
        raise _fail(source, "the file is empty", "re-export or re-copy it")
    if not lines[0].startswith("PathFileType"):
        raise _fail(source, f"line 1 reads {lines[0].strip()[:40]!r}, not 'PathFileType ...'",
                    "is this really an OpenSim TRC file? Re-export it", line=1)
    if len(lines) < 5:
        raise _fail(source, f"truncated: only {len(lines)} lines, the TRC header needs 5",
                    "re-export or re-copy the file", line=len(lines))
    keys = [k.strip() for k in lines[1].split("\t")]
    values = [v.strip() for v in lines[2].split("\t")]
    header = dict(zip(keys, values, strict=False))
    missing = [k for k in REQUIRED_KEYS if not header.get(k)]
    if missing:
        raise _fail(source, f"header lines 2-3 lack {', '.join(missing)}", "write the standard TRC header "
                    f"({' '.join(REQUIRED_KEYS)} ...)", line=2, missing=missing)
    return header


def _number(source: Path, header: dict[str, str], key: str, kind: type[int] | type[float]) -> float:
    try:
        value = kind(header[key])
    except ValueError:
        raise _fail(source, f"line 3: {key} is {header[key]!r}", f"write a number ({kind.__name__})",
                    line=3, key=key) from None
    if not value > 0 and key != "NumFrames":
        raise _fail(source, f"line 3: {key} is {value}", "write a positive number", line=3, key=key)
    return float(value)


class TrcIngester(Ingester):
    """Read an OpenSim TRC marker file (mm/cm/m, any up axis) into a Motion in metres, z up."""

    name = "trc"
    version = "0.1.0"
    suffixes = (".trc",)
    Config = TrcIngesterConfig
    config: TrcIngesterConfig

    def ingest(self, source: Path, ctx: StageContext) -> Motion:
        cfg = self.config
        lines = self.text_lines(source)
        header = _header(source, lines)
        rate = _number(source, header, "DataRate", float)
        n_frames = int(_number(source, header, "NumFrames", int))
        n_markers = int(_number(source, header, "NumMarkers", int))
        name_cells = lines[3].split("\t")
        if [c.strip() for c in name_cells[:2]] != ["Frame#", "Time"]:
            raise _fail(source, f"line 4 starts {lines[3][:30]!r}, not 'Frame#<tab>Time'",
                        "write the marker-name row of a TRC file", line=4)
        labels = [c.strip() for c in name_cells[2:] if c.strip()]
        if len(labels) != n_markers:
            raise _fail(source, f"NumMarkers is {n_markers} but line 4 names {len(labels)} markers",
                        "correct NumMarkers or the marker-name row", line=4, names=len(labels))
        dupes = sorted({lab for lab in labels if labels.count(lab) > 1})
        if dupes:
            raise _fail(source, f"line 4 names markers {dupes} more than once", "rename them", line=4)
        width = 2 + 3 * n_markers
        rows = [(n, s.rstrip("\r\n").split("\t")) for n, s in enumerate(lines[5:], 6) if s.strip()]
        for f, (n, row) in enumerate(rows):
            extra = row[width:]
            if len(row) < width or any(c.strip() for c in extra):
                last = f == len(rows) - 1 and len(row) < width
                hint = "the file is truncated: re-export or re-copy it" if last else "fix or remove that row"
                raise _fail(source, f"frame row {f} (line {n}) has {len(row)} columns, expected {width} "
                            f"(Frame#, Time and x y z for {n_markers} markers)", hint, frame=f, line=n)
        if len(rows) != n_frames or not rows:
            what = "truncated: " if len(rows) < n_frames else ""
            raise _fail(source, f"{what}header says NumFrames {n_frames} but the file holds {len(rows)} frame "
                        "rows", "re-export or re-copy the file, or correct NumFrames (at least one frame)",
                        frames=len(rows))
        cells = np.char.strip(np.array([row[:width] for _, row in rows], dtype=str))
        cells[cells == ""] = "nan"
        try:
            data = cells.astype(float)
        except ValueError:
            f, c = next((int(f), int(c)) for f, c in np.argwhere(cells != "nan") if not _is_float(cells[f, c]))
            column = ("Frame#", "Time")[c] if c < 2 else f"{labels[(c - 2) // 3]} {'XYZ'[(c - 2) % 3]}"
            raise _fail(source, f"frame row {f} (line {rows[f][0]}) has non-numeric value {str(cells[f, c])!r} in "
                        f"column {column}", "fix the value (leave a missing marker's cells empty)",
                        frame=f, line=rows[f][0]) from None
        frame_no = data[:, 0]
        steps = np.diff(frame_no)
        if not np.all(np.isfinite(frame_no)) or np.any(frame_no != np.round(frame_no)) or np.any(steps != 1):
            f = int(np.argmax(~np.isfinite(frame_no) | (frame_no != np.round(frame_no)) | np.r_[False, steps != 1]))
            raise _fail(source, f"Frame# at line {rows[f][0]} is {str(cells[f, 0])!r}, not the previous Frame# + 1",
                        "Motion frames must be evenly spaced: resample the file or fill the missing frames",
                        frame=f, line=rows[f][0])
        declared = header["Units"].strip().lower()
        units = UNIT_NAMES.get(declared, declared) if cfg.units == "auto" else cfg.units
        if units not in UNIT_SCALE:
            raise _fail(source, f"line 3: Units is {header['Units']!r}", f"set [ingest] units to one of "
                        f"{', '.join(UNIT_SCALE)}", line=3, units=declared)
        points = data[:, 2:].reshape(len(rows), n_markers, 3) * UNIT_SCALE[units]
        valid = np.all(np.isfinite(points), axis=-1)
        points[~valid] = np.nan
        up = detect_up_axis(points, valid) if cfg.up_axis == "auto" else cfg.up_axis
        motion = Motion(
            markers=to_z_up(points, up), valid=valid, labels=tuple(labels), rate=rate,
            first_frame=int(frame_no[0]),
            source={"file": str(source), "sha256": file_sha256(source), "format": "trc", "units": units,
                    "units_declared": header["Units"], "scale_to_m": UNIT_SCALE[units], "up_axis": up,
                    "up_axis_detected": cfg.up_axis == "auto", "time_start_s": float(data[0, 1]),
                    "header": {k: v for k, v in header.items() if k}},
        )
        path = ctx.extra_path("markers.png") if cfg.plot else None
        if path is not None:
            from pipeline.plots import plot_markers  # Matplotlib only when plotting

            plot_markers(motion, path)
        return motion


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


@hookimpl
def synergy_ingesters() -> list[type[Ingester]]:
    return [TrcIngester]
