"""``c3d`` ingester: C3D marker files from any vendor into a Motion, metres, z up.

The file is parsed here (no third-party C3D reader): header, parameter section and point block, for
Intel, DEC and SGI/MIPS processor types, integer and float data (see ``_layout``, ``_params``,
``_points``). Then:

- units from ``POINT:UNITS`` (mm, cm, m; missing: mm, reported), converted to metres;
- labels: the first ``POINT:USED`` of ``POINT:LABELS``/``LABELS2``..., ``P001``... for unlabelled points,
  subject prefixes stripped (``male:LFHD`` -> ``LFHD``), repeats renamed ``LASI#2`` (``_labels``);
- samples with a negative residual word are invalid, and so (``zeros = "gap"``) are samples exactly at
  (0, 0, 0); invalid samples are NaN and masked, never dropped; a file with no valid sample is refused;
- a file that ends early is read as far as it goes when at most 1% of the promised frames are missing
  (``truncated = "auto"``), always (``"read"``) or never (``"error"``);
- non-marker POINTs (Plug-in Gait angles, forces, moments, powers, model outputs) are filtered out;
- the up axis comes from the config, ``POINT:Y_SCREEN`` or the labelled markers (``_up_axis``); the rule
  that decided is ``source["up_axis_rule"]``;
- every quirk met and repaired is listed in ``motion.repairs["quirks"]``; analog data are ignored.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from pipeline import hookimpl
from pipeline.artifacts import Motion
from pipeline.axes import LENGTH_UNITS
from pipeline.errors import DataError
from pipeline.gaps import GapOptions
from pipeline.stages import Ingester, StageContext
from pipeline.store import file_sha256
from plugins.c3d_ingest._file import C3dFile, read_c3d
from plugins.c3d_ingest._labels import is_labelled, make_unique
from plugins.c3d_ingest._up_axis import decide_up, rotate_to_z_up

UNIT_SCALE = LENGTH_UNITS
NON_MARKER_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")

# Plug-in Gait model outputs stored as POINTs: segment axes (origin/anterior/lateral/proximal), CoM, GRF.
PIG_VIRTUAL = (r"^(HED|TRX|PEL|[LR](CL|FE|FO|HN|HU|RA|TI|TO))[OALP]$", r"^CentreOfMass(Floor)?$",
               r"NormalisedGRF$")

__all__ = ["NON_MARKER_GROUPS", "PIG_VIRTUAL", "UNIT_SCALE", "C3dIngester", "C3dIngesterConfig",
           "synergy_ingesters"]


@dataclass(frozen=True)
class C3dIngesterConfig(GapOptions):
    up_axis: Literal["auto", "x", "y", "z"] = "auto"
    """Vertical axis of the file; "auto": POINT:Y_SCREEN, else the labelled markers (head above feet)."""
    units: Literal["auto", "mm", "cm", "m"] = "auto"
    """Length unit of the file; "auto" reads POINT:UNITS."""
    strip_prefix: bool = True
    """Remove subject prefixes such as "male:" from labels."""
    exclude: tuple[str, ...] = PIG_VIRTUAL
    """Regular expressions of labels that are not physical markers (default: Plug-in Gait outputs)."""
    truncated: Literal["auto", "read", "error"] = "auto"
    """A file ending early: "auto" reads it when at most 1% of the frames are missing, "read" always."""
    zeros: Literal["gap", "valid"] = "gap"
    """Samples exactly at (0, 0, 0): "gap" treats them as dropouts (invalid), "valid" keeps them."""
    plot: bool = False
    """Write markers.png beside the artifact."""


class C3dIngester(Ingester):
    """Read a C3D marker file (any vendor, processor type, mm/cm/m, any up axis) into a Motion in metres, z up."""

    name = "c3d"
    version = "0.2.0"
    suffixes = (".c3d",)
    Config = C3dIngesterConfig
    config: C3dIngesterConfig

    def ingest(self, source: Path, ctx: StageContext) -> Motion:
        cfg = self.config
        f = read_c3d(source, cfg.truncated)
        quirks = list(f.quirks)
        keep = _marker_points(f, cfg.exclude)
        if not keep:
            raise DataError.in_file(source, f"no marker points (all {len(f.labels)} POINTs are model outputs)",
                                    "export the marker trajectories too")
        labels = [f.labels[k] for k in keep]
        if cfg.strip_prefix:
            labels = [re.sub(r"^[^:]*:", "", lab).strip() or lab for lab in labels]
        labels, renamed = make_unique(labels)
        if renamed:
            quirks.append(f"{len(renamed)} repeated labels kept and renamed: "
                          + ", ".join(f"{new} (the repeat of {old})" for new, old in list(renamed.items())[:6])
                          + (" ..." if len(renamed) > 6 else ""))
        units = _units(f, cfg.units, quirks, source)
        whole = keep == list(range(len(f.labels)))
        points = (f.xyz if whole else f.xyz[:, keep]) * UNIT_SCALE[units]
        valid = f.valid.copy() if whole else f.valid[:, keep]
        if cfg.zeros == "gap":
            zero = valid & np.all(points == 0.0, axis=-1)
            if zero.any():
                quirks.append(f"{int(zero.sum())} samples exactly at (0, 0, 0) treated as gaps (dropouts)")
                valid &= ~zero
        if not valid.any():
            raise DataError.in_file(source, f"no usable sample: all {valid.size} samples of the {len(labels)} "
                                    "markers are invalid" + (" or exactly (0, 0, 0)" if cfg.zeros == "gap" else ""),
                                    "re-export the trajectories from the capture software")
        points[~valid] = np.nan
        if cfg.up_axis == "auto":
            up, rule = decide_up(points, valid, labels, [is_labelled(lab) for lab in labels], f.y_screen, quirks)
        else:
            up, rule = cfg.up_axis, "config up_axis"
        motion = Motion(
            markers=rotate_to_z_up(points, up), valid=valid, labels=tuple(labels), rate=f.rate,
            first_frame=f.first_frame,
            source={"file": str(source), "sha256": file_sha256(source), "format": "c3d", "units": units,
                    "units_declared": f.units, "up_axis": up, "up_axis_detected": cfg.up_axis == "auto",
                    "up_axis_rule": rule, "processor": f.processor, "points_in_file": len(f.labels),
                    "non_marker_points_dropped": len(f.labels) - len(keep), "frames_promised": f.promised,
                    "renamed_duplicates": renamed},
            repairs={"quirks": quirks},
        )
        path = ctx.extra_path("markers.png") if cfg.plot else None
        if path is not None:
            from pipeline.plots import plot_markers  # Matplotlib only when plotting

            plot_markers(motion, path)
        return motion


def _marker_points(f: C3dFile, exclude: tuple[str, ...]) -> list[int]:
    excluded = set().union(*(set(f.params.strings(f"POINT:{g}")) for g in NON_MARKER_GROUPS))
    patterns = [re.compile(p) for p in exclude]
    return [k for k, lab in enumerate(f.labels) if lab not in excluded
            and not any(p.search(re.sub(r"^[^:]*:", "", lab)) for p in patterns)]


def _units(f: C3dFile, wanted: str, quirks: list[str], source: Path) -> str:
    if wanted != "auto":
        return wanted
    declared = f.units.strip().lower().rstrip(".")
    if not declared:
        quirks.append("POINT:UNITS missing or blank: millimetres assumed (set [ingest] units otherwise)")
        return "mm"
    for unit, names in (("mm", ("mm", "millimeter", "millimetre", "millimeters", "millimetres")),
                        ("cm", ("cm", "centimeter", "centimetre", "centimeters", "centimetres")),
                        ("m", ("m", "meter", "metre", "meters", "metres"))):
        if declared in names:
            return unit
    raise DataError.in_file(source, f"POINT:UNITS is {f.units!r}", f"set [ingest] units to one of "
                            f"{', '.join(UNIT_SCALE)}", units=f.units)


@hookimpl
def synergy_ingesters() -> list[type[Ingester]]:
    return [C3dIngester]
